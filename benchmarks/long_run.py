"""One hour of simulated time on the bundled crane with the default valve: the paper's work
cycle (25 deg / 0.5 m out, back) repeated every 14 s. Prints the peak ratio, whether every
value stayed finite, wall time, and memory (peak RSS, and the Python heap before and after
the run (the result arrays are allocated up front, so growth would be a leak).

    python benchmarks/long_run.py [--hours 1.0] [--leak-check]
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from pathlib import Path

import numpy as np

import powervalve as pv

ROOT = Path(__file__).resolve().parents[1]


def leak_check(system, valve, ref, q0, runs: int = 8) -> None:
    """RSS after repeated 6-minute runs whose results are dropped: flat means no leak."""
    import gc

    out = []
    for _ in range(runs):
        tr = pv.rollout(valve, ref, q0, duration=360.0)
        del tr
        gc.collect()
        with open("/proc/self/statm") as fh:
            out.append(int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE"))
    print(
        f"RSS after each of {runs} runs of 6 simulated minutes, results dropped [MB]: "
        + ", ".join(f"{r / 1e6:.1f}" for r in out)
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--leak-check", action="store_true", help="also run the repeated-run RSS check")
    args = ap.parse_args()
    duration = 3600.0 * args.hours
    system = pv.UnderactuatedSystem.from_urdf(
        ROOT / "urdf" / "tower_crane.urdf", ["swing_radial", "swing_tangential"]
    )
    valve = pv.PowerValve(system, energy_limit=0.025, dt=0.005)
    targets = []
    for k in range(int(duration // 14) + 1):
        targets.append((14.0 * k, {"slew": np.deg2rad(25), "trolley": 0.5}))
        targets.append((14.0 * k + 7.0, {"slew": 0.0, "trolley": 0.1}))
    ref = pv.PDReference(system, targets, kp=2.0, kd=2.5)
    q0 = system.configuration({"trolley": 0.1})
    rss = []

    def progress(k: int, n: int) -> None:
        if k % 72000 == 0:  # every 6 simulated minutes: resident memory [bytes]
            with open("/proc/self/statm") as fh:
                rss.append(int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE"))

    t0 = time.perf_counter()
    tr = pv.rollout(valve, ref, q0, duration=duration, progress=progress)
    wall = time.perf_counter() - t0
    finite = all(
        np.all(np.isfinite(x))
        for x in (tr.q, tr.v, tr.a, tr.energy, tr.energy_peak, tr.power, tr.beta)
    )
    print(f"simulated {duration:.0f} s ({tr.a.shape[0]} samples) in {wall:.1f} s wall")
    print(
        f"peak E_u / E_umax on the fine grid: {tr.peak_ratio:.6f}; all finite: {finite}; "
        f"CANNOT_HOLD samples: {tr.cannot_hold_steps}; valve active {tr.active_time:.1f} s"
    )
    print(
        "resident memory every 6 simulated minutes [MB] (the result arrays are allocated at the start): "
        + ", ".join(f"{r / 1e6:.1f}" for r in rss)
    )
    print(f"peak RSS: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    if args.leak_check:
        del tr
        leak_check(system, valve, ref, q0)


if __name__ == "__main__":
    main()
