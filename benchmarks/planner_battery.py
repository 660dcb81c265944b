"""The move planner on every chain of the battery, beside the causal valves.

For each chain: ``examples/battery/planned/<chain>.toml`` (each move planned in minimum
time, limits the unfiltered PD's own peaks, under the default valve) against the PD
scenario ``examples/battery/<chain>.toml`` through the default valve, the valve with
shed_time = 0.5 s, and the paper's valve. Columns: peak E_u on the fine grid over E_umax,
each move's settle time (2 % band, as in peers.py), E_u at the end, and planning time.

    python benchmarks/planner_battery.py [--json benchmarks/results/planner_battery.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

import powervalve as pv
from powervalve.sim import metrics

ROOT = Path(__file__).resolve().parents[1]
CHAINS = ["tower_crane_brisk", "overhead_crane_3d", "double_pendulum_crane", "passive_elbow_arm",
          "cart_pendulum", "pendubot"]  # fmt: skip


def start_of(scenario: pv.Scenario, system: pv.UnderactuatedSystem) -> dict[str, float]:
    q0 = scenario.initial_configuration(system)
    return {
        j: float(q0[system.model.joints[system.model.getJointId(j)].idx_q]) for j in system.actuated
    }


def rest_energy(scenario: pv.Scenario, system: pv.UnderactuatedSystem) -> float:
    """E_u of the rest posture at the last target (the stable equilibrium there)."""
    from powervalve.model.joint_values import resolve_targets
    from powervalve.plan.goal import rest_posture

    q_last = resolve_targets(system, scenario.targets, scenario.initial_configuration(system))[-1][
        1
    ]
    goal, _ = rest_posture(system, q_last)
    return system.energy(goal, np.zeros(system.nv))


def row(label: str, scenario: pv.Scenario, build) -> dict:  # type: ignore[no-untyped-def]
    system = scenario.system()
    t0 = time.perf_counter()
    try:
        tr = build()
    except (pv.PlanError, pv.NonFiniteError, pv.ValveModeError) as exc:
        return {"method": label, "note": f"{type(exc).__name__}: {exc}"}
    return {
        "method": label, "peak_ratio": tr.peak_ratio, "residual_J": float(tr.energy[-1]),
        "above_rest_J": float(tr.energy[-1]) - rest_energy(scenario, system),
        "settle_s": metrics.settle_times(tr, scenario.targets, start_of(scenario, system)),
        "plan_s": tr.plan_time if tr.planned else None, "plan_status": tr.plan_status,
        "wall_s": time.perf_counter() - t0, "cannot_hold_steps": tr.cannot_hold_steps,
    }  # fmt: skip


def chain(name: str) -> dict:
    pd = pv.load_scenario(ROOT / "examples" / "battery" / f"{name}.toml")
    planned = pv.load_scenario(ROOT / "examples" / "battery" / "planned" / f"{name}.toml")
    system = pd.system()
    rows = [row("planner, minimum time, + default valve", planned, lambda: pv.simulate(planned))]
    for label, mode, shed in (("default valve", None, "auto"), ("default valve, shed_time = 0.5 s", None, 0.5),
                              ("paper valve", "paper", None)):  # fmt: skip

        def run(mode=mode, shed=shed):  # type: ignore[no-untyped-def]
            valve = pv.PowerValve(system, pd.energy_limit, pd.dt, mode=mode, shed_time=shed)
            return pv.rollout(
                valve,
                pd.reference(system),
                pd.initial_configuration(system),
                duration=pd.duration,
            )

        rows.append(row(label, pd, run))
    return {"chain": name, "energy_limit": pd.energy_limit, "rows": rows}


def fmt(r: dict, moves: int) -> str:
    if "note" in r:
        return f"| {r['method']} | {r['note'][:70]} |" + " |" * (moves + 3)
    settle = " | ".join("not settled" if s == float("inf") else f"{s:.2f}" for s in r["settle_s"])
    plan = "—" if r["plan_s"] is None else f"{r['plan_s']:.2f}"
    return (
        f"| {r['method']} | {r['peak_ratio']:.4f} | {settle} | {r['residual_J']:.3g} | "
        f"{r['above_rest_J'] / r['limit']:.2g} | {plan} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "results" / "planner_battery.json"))
    ap.add_argument("chains", nargs="*", default=CHAINS)
    args = ap.parse_args()
    results = []
    for name in args.chains:
        res = chain(name)
        results.append(res)
        for r in res["rows"]:
            r["limit"] = res["energy_limit"]
        moves = max(len(r.get("settle_s", [])) for r in res["rows"])
        print(f"\n## {name} (E_umax = {res['energy_limit']:g} J)")
        print(
            "| method | peak ÷ limit | "
            + " | ".join(f"settle {i + 1} [s]" for i in range(moves))
            + " | E_u at end [J] | above rest ÷ limit | planning [s] |"
        )
        print("|" + "---|" * (moves + 5))
        for r in res["rows"]:
            print(fmt(r, moves), flush=True)
    doc = {
        "machine": {"platform": platform.platform(), "python": platform.python_version()},
        "results": results,
    }
    Path(args.json).write_text(json.dumps(doc, indent=2, default=float))
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
