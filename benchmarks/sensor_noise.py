"""Robust plans and identified replanning under sensor noise, with the default certificate
tolerance and with one a few times the noise (``certify_tolerance``).

The paper's planned scenario for plants within the box mass [0.5, 1.5] kg × rope ×[0.8, 1.2]
(``examples/tower_crane_robust_plan.toml``, and ``tower_crane_robust_mpc.toml`` with
replanning), on two plants of the box, with Gaussian noise on the measured q and v
(:class:`powervalve.sim.plants.Sensors`, seed 1). Columns: the peak E_u on the plant over
E_umax, each move's settle time (2 % band of its travel), E_u 5 s after each move's start
(in E_umax), plans followed and replans failed, and CANNOT_HOLD samples.

    python benchmarks/sensor_noise.py [--json benchmarks/results/sensor_noise.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
from pathlib import Path

import powervalve as pv
from powervalve.model.uncertainty import perturbed_system
from powervalve.sim import metrics
from powervalve.sim.plants import ModelPlant, Sensors

ROOT = Path(__file__).resolve().parents[1]
PLANTS = {
    "rope +20 %": {"payload": {"com_scale": 1.2}},
    "0.7 kg, rope x 0.9": {"payload": {"mass": 0.7, "com_scale": 0.9}},
}
#: (noise on q [m or rad], noise on v [m/s or rad/s]) per sample
NOISE = [(1e-5, 1e-4), (1e-4, 1e-3)]
EXAMPLES = {"robust plan": "tower_crane_robust_plan.toml",
            "robust, then MPC identified": "tower_crane_robust_mpc.toml"}  # fmt: skip


def run(example: str, plant_name: str, noise: tuple[float, float], tolerance: float | None) -> dict:  # type: ignore[type-arg]
    sc = pv.load_scenario(ROOT / "examples" / EXAMPLES[example])
    sc = dataclasses.replace(sc, certify_tolerance=tolerance)
    system = sc.system()
    q0 = sc.initial_configuration(system)
    ref = sc.reference(system)
    sensors = Sensors(position_noise=noise[0], velocity_noise=noise[1], seed=1)
    plant = ModelPlant(perturbed_system(system, PLANTS[plant_name]), sc.substeps, sensors)
    tr = pv.rollout(sc.valve(system), ref, q0, duration=sc.duration, plant=plant)
    E = tr.energy / sc.energy_limit
    after = [float(E[int(round((t + 5.0) / sc.dt))]) for t, _ in sc.targets]
    return {
        "example": example, "plant": plant_name, "noise": list(noise), "certify_tolerance": tolerance,
        "peak_ratio": float(tr.peak_ratio), "settle_s": metrics.settle_times(tr, sc.targets, {"slew": 0.0, "trolley": 0.1}),
        "energy_5s_after": after, "plans": len(ref.plans), "failed_replans": len(ref.failed_replans),
        "cannot_hold_steps": int(tr.cannot_hold_steps),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the rows as JSON here")
    args = parser.parse_args()
    print(f"{'example':28s} {'plant':19s} {'noise q / v':>13s} {'tolerance':>9s} {'peak':>6s} "
          f"{'settle [s]':>13s} {'E 5 s after':>17s} {'plans':>5s} {'failed':>6s} {'CH':>4s}")  # fmt: skip
    rows = []
    for example in EXAMPLES:
        for plant_name in PLANTS:
            for noise in NOISE:
                for tolerance in (None, 5.0 * noise[1]):
                    r = run(example, plant_name, noise, tolerance)
                    rows.append(r)
                    settle = " / ".join(f"{s:.2f}" for s in r["settle_s"])
                    after = " / ".join(f"{e:.1e}" for e in r["energy_5s_after"])
                    print(f"{example:28s} {plant_name:19s} {noise[0]:5.0e} / {noise[1]:5.0e} "
                          f"{tolerance or 1e-6:9.0e} {r['peak_ratio']:6.3f} {settle:>13s} {after:>17s} "
                          f"{r['plans']:5d} {r['failed_replans']:6d} {r['cannot_hold_steps']:4d}", flush=True)  # fmt: skip
    if args.json:
        doc = {"machine": {"python": platform.python_version(), "processor": platform.processor()},
               "rows": rows}  # fmt: skip
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
