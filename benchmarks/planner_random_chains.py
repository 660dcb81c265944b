"""The minimum-time planner on random serial chains from the two generators of
``random_chains.py`` (which the tests do not use).

For each chain, as there: E_umax is the unfiltered PD run's peak E_u over the chain's
random ratio, and the acceleration limits are 3× the PD's largest |a_ref,j|. Then its first
move (from the neutral posture to its first target) is planned in minimum time. Per chain:
the status (a plan, ``INFEASIBLE``, or the one-line error of a request that cannot be
planned, such as an unstable rest posture at the target), the fine-grid peak over E_umax
and the swing left (in E_umax) of a plan, its duration, the longest horizon the search
failed at, and the planning time.

    python benchmarks/planner_random_chains.py [--seeds 100:120] [--workers 2] [--json benchmarks/results/planner_random_chains.json]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from random_chains import generator_a, generator_b  # noqa: E402


def run(job: tuple[str, int]) -> dict[str, Any]:
    import powervalve as pv

    generator, seed = job
    chain = (generator_a if generator == "a" else generator_b)(np.random.default_rng(seed))
    row: dict[str, Any] = {"generator": generator, "seed": seed}
    try:
        system = pv.UnderactuatedSystem(pv.urdf.build_model(chain.urdf), chain.unactuated,
                                        gravity=chain.gravity)  # fmt: skip
        q0 = system.neutral()
        pd = pv.PDReference(system, chain.targets, chain.kp, chain.kd, start=q0)
        free = pv.rollout(pv.PowerValve(system, 1.0, chain.dt, mode="none"), pd, q0,
                          duration=chain.duration)  # fmt: skip
    except pv.PowerValveError as exc:
        return row | {"outcome": "unusable", "error": str(exc)[:120]}
    peak0 = float(np.max(free.energy_peak))
    if not (math.isfinite(peak0) and peak0 > 1e-9):
        return row | {"outcome": "unusable", "error": "no unactuated energy"}
    limit = peak0 / chain.ratio
    accel = 3.0 * np.max(np.abs(free.a_ref), axis=0)
    accel = np.maximum(accel, 1e-3 * max(float(np.max(accel)), 1e-6))
    row |= {"nv": system.nv, "n_u": system.n_u, "dt": chain.dt, "ratio": chain.ratio}
    t0 = time.perf_counter()
    try:
        plan = pv.plan_move(system, q0, None, chain.targets[0][1], energy_limit=limit,
                            acceleration_limit=accel, sample_dt=chain.dt)  # fmt: skip
    except pv.PowerValveError as exc:
        return row | {"outcome": "refused", "error": f"{type(exc).__name__}: {str(exc)[:100]}"}
    row["plan_s"] = time.perf_counter() - t0
    if not plan.feasible:
        return row | {"outcome": plan.status.value}
    tr = plan.resimulated
    return row | {
        "outcome": "planned", "duration": plan.duration, "longest_failed": plan.longest_failed,
        "node_dt": plan.node_dt, "peak_ratio": tr.peak_ratio,
        "residual": plan.residual_energy / limit,
        "nodes_above_failure": round((plan.duration - plan.longest_failed) / plan.node_dt),
    }  # fmt: skip


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    planned = [r for r in rows if r["outcome"] == "planned"]
    out: dict[str, Any] = {"chains": len(rows)}
    for outcome in ("planned", "infeasible", "refused", "unusable"):
        out[outcome] = sum(r["outcome"] == outcome for r in rows)
    if planned:
        out["peak_ratio_max"] = max(r["peak_ratio"] for r in planned)
        out["residual_max"] = max(r["residual"] for r in planned)
        out["within_one_node"] = sum(r["nodes_above_failure"] <= 1 for r in planned)
        out["plan_s_median"] = float(np.median([r["plan_s"] for r in planned]))
        out["plan_s_max"] = max(r["plan_s"] for r in rows if "plan_s" in r)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="100:120")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    lo, hi = (int(x) for x in args.seeds.split(":"))
    jobs = [(g, s) for s in range(lo, hi) for g in ("a", "b")]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run, jobs))
    print("| gen | seed | nv | n_u | outcome | duration [s] | failed at [s] | peak ÷ limit | swing left ÷ limit | planning [s] |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        plan = (f"{r['duration']:.3f} | {r['longest_failed']:.3f} | {r['peak_ratio']:.4f} | "
                f"{r['residual']:.1e}" if r["outcome"] == "planned" else " | | | ")  # fmt: skip
        what = r["outcome"] + (f" ({r['error']})" if "error" in r else "")
        print(f"| {r['generator']} | {r['seed']} | {r.get('nv', '')} | {r.get('n_u', '')} | {what} | "
              f"{plan} | {r.get('plan_s', float('nan')):.2f} |")  # fmt: skip
    summaries = {g: summary([r for r in rows if r["generator"] == g]) for g in ("a", "b")}
    for g, s in summaries.items():
        print(f"generator {g}: {s}")
    if args.json:
        machine = {"processor": platform.processor() or platform.machine(),
                   "python": platform.python_version()}  # fmt: skip
        args.json.write_text(json.dumps({"machine": machine, "summary": summaries, "rows": rows},
                                        indent=1) + "\n")  # fmt: skip
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
