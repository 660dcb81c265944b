"""The paper's planned scenario on plants that are not the planner's model: no replanning,
whole replans (``replan`` alone) and model-predictive replanning (``replan`` with
``iterations``), each under the default valve on the plant.

The model stays the nominal crane; the plants are the rope 20 % longer and the payload 50 %
heavier; the valve is the robust default valve over the box BOX (payload mass and rope length),
and the planner plans on the nominal model. Columns: the peak E_u on the plant's fine grid over E_umax, each move's settle
time (2 % band of its travel), E_u on the plant before the second move (t = 7 s), 5 s after
each move's start and at the end (in E_umax), the number of plans followed and of replans
that failed, and the planning time per replan (median and largest, each move's first plan
left out).

    python benchmarks/replanning.py [--json benchmarks/results/replanning.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

import powervalve as pv
from powervalve.model.uncertainty import perturbed_system
from powervalve.sim import metrics
from powervalve.sim.plants import ModelPlant

ROOT = Path(__file__).resolve().parents[1]
PLANTS = {
    "rope +20 %": {"payload": {"com_scale": 1.2}},
    "payload +50 %": {"payload": {"mass": 1.5}},
}
RUNS = {
    "plan, no replanning": {},
    "robust plan over the box": {"uncertainty": "box"},
    "whole replans every 0.5 s": {"replan": 0.5},
    "MPC 0.2 s, 3 iterations": {"replan": 0.2, "iterations": 3},
    "MPC 0.1 s, 2 iterations": {"replan": 0.1, "iterations": 2},
    "MPC 0.2 s, 3 it., identified": {"replan": 0.2, "iterations": 3, "identify": "box"},
    "robust, then MPC identified": {
        "replan": 0.2,
        "iterations": 3,
        "identify": "box",
        "uncertainty": "box",
    },
}
DURATION = 14.0
#: The box the valve holds the bound over (the issue's): the plants above are two of its points.
BOX = {"payload": {"mass": (0.5, 1.5), "com_scale": (0.8, 1.2)}}


def run(plant_name: str, run_name: str) -> dict:  # type: ignore[type-arg]
    sc = pv.load_scenario(ROOT / "examples" / "tower_crane_planned.toml")
    model = sc.system()
    q0 = sc.initial_configuration(model)
    ref = pv.PlannedReference(model, sc.targets, energy_limit=sc.energy_limit,
                              acceleration_limit=sc.acceleration_limit, dt=sc.dt, start=q0,
                              **{k: BOX if x == "box" else x for k, x in RUNS[run_name].items()})  # fmt: skip
    plant = ModelPlant(perturbed_system(model, PLANTS[plant_name]), sc.substeps)
    valve = pv.PowerValve(model, sc.energy_limit, sc.dt, uncertainty=BOX)
    t0 = time.perf_counter()
    tr = pv.rollout(valve, ref, q0, duration=DURATION, plant=plant)
    wall = time.perf_counter() - t0
    firsts = {id(p) for p in ref.move_plans}
    replans = [p.solve_time for p in ref.plans + ref.failed_replans if id(p) not in firsts]
    start = {
        j: float(q0[model.model.joints[model.model.getJointId(j)].idx_q]) for j in model.actuated
    }
    E = tr.energy / sc.energy_limit
    at = {t: float(E[int(round(t / sc.dt))]) for t in (5.0, 7.0, 12.0)}
    return {
        "plant": plant_name, "run": run_name, "peak_ratio": float(tr.peak_ratio),
        "settle_s": [float(x) for x in metrics.settle_times(tr, sc.targets, start)],
        "energy_before_move_2": at[7.0], "energy_5s_after": [at[5.0], at[12.0]],
        "energy_end": float(E[-1]), "plans": len(ref.plans), "failed_replans": len(ref.failed_replans),
        "replan_median_ms": 1e3 * float(np.median(replans)) if replans else None,
        "replan_max_ms": 1e3 * float(np.max(replans)) if replans else None,
        "cannot_hold_steps": int(tr.cannot_hold_steps),
        "recovering_steps": int(np.sum(tr.status == pv.ValveStatus.RECOVERING)), "wall_s": wall,
    }  # fmt: skip


def fmt(r: dict) -> str:  # type: ignore[type-arg]
    ms = (
        f"{r['replan_median_ms']:6.0f} {r['replan_max_ms']:6.0f}"
        if r["replan_median_ms"] is not None
        else f"{'-':>6} {'-':>6}"
    )
    settle = " / ".join(f"{s:.2f}" for s in r["settle_s"])
    return (f"{r['plant']:14s} {r['run']:27s} {r['peak_ratio']:7.4f} {settle:>13s} "
            f"{r['energy_before_move_2']:9.1e} {r['energy_5s_after'][0]:9.1e} {r['energy_5s_after'][1]:9.1e} "
            f"{r['energy_end']:9.1e} {r['plans']:5d} {r['failed_replans']:6d} {ms}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the rows as JSON here")
    parser.add_argument("--run", help="one run only (a name of RUNS)")
    args = parser.parse_args()
    print(f"{'plant':14s} {'run':27s} {'peak':>7s} {'settle [s]':>13s} {'E(7 s)':>9s} "
          f"{'E(5 s)':>9s} {'E(12 s)':>9s} {'E(end)':>9s} {'plans':>5s} {'failed':>6s} "
          f"{'median':>6s} {'max':>6s} [ms]")  # fmt: skip
    rows = []
    only = args.run
    for plant_name in PLANTS:
        for run_name in [r for r in RUNS if only is None or r == only]:
            rows.append(run(plant_name, run_name))
            print(fmt(rows[-1]), flush=True)
    print(
        "(E_u on the plant in E_umax; the planner's model is the nominal crane; under the robust "
        "default valve over BOX)"
    )
    if args.json:
        doc = {"machine": {"python": platform.python_version(), "processor": platform.processor()},
               "duration_s": DURATION, "rows": rows}  # fmt: skip
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
