"""A UR5 from example-robot-data whose three wrist joints are passive (unactuated): the
valve limits the energy the arm pumps into its free-swinging wrist while the shoulder and
elbow move. Writes an HTML animation with the robot's meshes, and prints a summary.

    python examples/ur5_passive_wrist.py [--out ur5.html] [--limit 0.05]
"""

from __future__ import annotations

import argparse

import numpy as np

import powervalve as pv
from powervalve.apps import viz
from powervalve.model import robots


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="ur5.html")
    ap.add_argument("--limit", type=float, default=0.05, help="E_umax [J]")
    ap.add_argument("--duration", type=float, default=6.0)
    args = ap.parse_args()

    system = robots.load("ur5", ["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"])
    q0 = system.configuration({"shoulder_lift_joint": -1.2, "elbow_joint": 1.0})
    targets = [
        (0.0, {"shoulder_pan_joint": 1.2, "shoulder_lift_joint": -0.6, "elbow_joint": 0.4}),
        (3.0, {"shoulder_pan_joint": -0.4, "shoulder_lift_joint": -1.4, "elbow_joint": 1.3}),
    ]
    ref = pv.PDReference(system, targets, kp=8.0, kd=5.0, start=q0)
    runs = {}
    for mode in ("none", None):
        valve = pv.PowerValve(system, energy_limit=args.limit, dt=0.005, mode=mode)
        runs[mode or pv.DEFAULT_MODE] = pv.rollout(valve, ref, q0, duration=args.duration)
    for name, tr in runs.items():
        print(
            f"{name:>11}: peak E_u = {tr.peak_energy:.4f} J ({tr.peak_ratio:.2f} x limit), "
            f"valve active {tr.active_time:.2f} s, final q_a error "
            f"{np.abs(tr.q[-1][system.iq_a] - ref.target(args.duration)[system.iq_a]).max():.1e}"
        )
    viz.animation_html(system, runs[pv.DEFAULT_MODE], args.out, original=runs["none"],
                       package_dirs=robots.package_dirs("ur5"))  # fmt: skip
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
