"""Per-step cost of ``PowerValve.filter``, against the Pinocchio floor measured in the same run.

The floor is crba + computeCoriolisMatrix + computeGeneralizedGravity at the same state:
what any valve built on the partitioned M and C must at least compute. Each figure is the
median over ``repeats`` blocks of ``number`` calls, after a warm-up.
"""

from __future__ import annotations

import json
import platform
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import PowerValveError
from ..extras import available
from ..model.system import UnderactuatedSystem
from ..resources import bundled_urdf
from ..sim.files import write_atomically
from ..valve import MODES, PowerValve
from .bench_runs import (
    PlanningRow,
    RunStepsRow,
    bench_planning,
    bench_replan,
    bench_run_steps,
    bench_simulation,
    median_us,
)


@dataclass(frozen=True)
class BenchRow:
    robot: str
    nv: int
    n_u: int
    mode: str
    step: str
    """"inactive" (E_u far below the limit) or "active" (the reference would exceed it)."""
    median_us: float
    floor_us: float
    ratio: float
    active: bool
    """Whether the valve was in fact active at that step (a check of the setup)."""


def bench_system(
    name: str, system: UnderactuatedSystem, number: int = 300, repeats: int = 7, seed: int = 0
) -> list[BenchRow]:
    """Rows for every mode that applies to ``system``, inactive and active steps."""
    rng = np.random.default_rng(seed)
    m, d = system.model, system.data
    q = pin.integrate(m, system.neutral(), rng.uniform(-0.3, 0.3, m.nv))
    v = rng.uniform(-0.5, 0.5, m.nv)

    def floor() -> None:
        pin.crba(m, d, q)
        pin.computeCoriolisMatrix(m, d, q, v)
        pin.computeGeneralizedGravity(m, d, q)

    floor_us = median_us(floor, number, repeats)
    v, dyn = _with_positive_energy(system, q, v)
    rows = []
    for mode in MODES:
        if mode == "paper" and system.n_u != system.n_a:
            continue
        for step in ("inactive", "active"):
            limit, a_ref = _step_setup(dyn, step, dt=0.005)
            try:
                valve = PowerValve(system, energy_limit=limit, dt=0.005, mode=mode)
            except PowerValveError:
                continue
            out = valve.filter(q, v, a_ref)

            def one_step(valve: PowerValve = valve, a_ref: np.ndarray = a_ref) -> object:
                return valve.filter(q, v, a_ref)

            t = median_us(one_step, number, repeats)
            rows.append(
                BenchRow(
                    name,
                    system.nv,
                    system.n_u,
                    mode,
                    step,
                    t,
                    floor_us,
                    t / floor_us,
                    bool(out.active),
                )
            )
    return rows


def _with_positive_energy(
    system: UnderactuatedSystem, q: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, Any]:
    """E_u can be negative (U below its rest value): speed the unactuated joints up until
    E_u > 0, so that a limit just above it is positive."""
    dyn = system.dynamics(q, v)
    if dyn.energy <= 1e-6:
        kinetic = 0.5 * float(v[system.idx_u] @ dyn.M_uu @ v[system.idx_u])
        scale = np.sqrt((abs(dyn.energy) + kinetic + 1e-3) / max(kinetic, 1e-12))
        v = v.copy()
        v[system.idx_u] *= scale
        dyn = system.dynamics(q, v)
    return v, dyn


def _step_setup(dyn: Any, step: str, dt: float) -> tuple[float, np.ndarray]:
    """(E_umax, a_ref): far above E_u for an inactive step; just above it, with a reference
    that pumps energy in, for an active one."""
    E, w = dyn.energy, dyn.w
    wn = float(np.linalg.norm(w)) or 1.0
    if step == "inactive":
        return 1e3 * (abs(E) + 1.0), 0.1 * w / wn
    headroom = 1e-3 * (abs(E) + 1e-3)
    limit = E + headroom if E + headroom > 0 else headroom
    return limit, w / wn * max(1.0, 10 * (headroom / dt + abs(dyn.b)) / wn)


def default_systems() -> list[tuple[str, UnderactuatedSystem]]:
    """The crane, ur5 (wrist unactuated), solo12 / talos / tiago_dual (free-flyer unactuated)."""
    from ..model import robots

    crane = UnderactuatedSystem.from_urdf(
        bundled_urdf(),
        ["swing_radial", "swing_tangential"],
    )
    out = [("tower crane", crane)]
    try:
        out.append(
            (
                "ur5 (wrist passive)",
                robots.load("ur5", ["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]),
            )
        )
        for name in ("solo12", "talos", "tiago_dual"):
            out.append((f"{name} (free-flyer)", robots.load(name, ["root_joint"], free_flyer=True)))
    except PowerValveError as exc:  # example-robot-data missing: still bench the crane
        print(f"(skipping example-robot-data robots: {exc})")
    return out


@dataclass(frozen=True)
class UncertaintyRow:
    """The default valve on the crane with an uncertainty box of ``ranges`` ranges, so
    ``models`` = 2^ranges vertex models (:mod:`powervalve.valve.robust_kernel`)."""

    ranges: int
    models: int
    step: str
    median_us: float
    ratio: float
    """median_us over the same step without uncertainty, in the same run."""


#: Boxes of 0, 1, 2, 3 and 4 ranges on the crane.
_BOXES: list[dict[str, dict[str, tuple[float, float]]]] = [
    {},
    {"payload": {"mass": (0.5, 1.5)}},
    {"payload": {"mass": (0.5, 1.5), "com_scale": (0.8, 1.2)}},
    {"payload": {"mass": (0.5, 1.5), "com_scale": (0.8, 1.2), "inertia_scale": (0.5, 2.0)}},
    {"payload": {"mass": (0.5, 1.5), "com_scale": (0.8, 1.2), "inertia_scale": (0.5, 2.0)},
     "trolley_link": {"mass": (6.0, 8.0)}},
]  # fmt: skip


def bench_uncertainty(number: int = 300, repeats: int = 7, seed: int = 0) -> list[UncertaintyRow]:
    """How the default valve's step grows with the number of vertex models, on the crane."""
    system = UnderactuatedSystem.from_urdf(bundled_urdf(), ["swing_radial", "swing_tangential"])
    rng = np.random.default_rng(seed)
    q = pin.integrate(system.model, system.neutral(), rng.uniform(-0.3, 0.3, system.nv))
    v, dyn = _with_positive_energy(system, q, rng.uniform(-0.5, 0.5, system.nv))
    rows: list[UncertaintyRow] = []
    base: dict[str, float] = {}
    for box in _BOXES:
        k = sum(len(t) for t in box.values())
        for step in ("inactive", "active"):
            limit, a_ref = _step_setup(dyn, step, dt=0.005)
            valve = PowerValve(system, limit, 0.005, uncertainty=box or None)

            def one_step(valve: PowerValve = valve, a_ref: np.ndarray = a_ref) -> object:
                return valve.filter(q, v, a_ref)

            t = median_us(one_step, number, repeats)
            base.setdefault(step, t)
            rows.append(UncertaintyRow(k, 2**k if k else 1, step, t, t / base[step]))
    return rows


def run_bench(json_path: str | None = None, quick: bool = False) -> int:
    """Print the per-step cost table (``powervalve bench``)."""
    number, repeats = (30, 3) if quick else (300, 7)
    rows: list[BenchRow] = []
    for name, system in default_systems():
        rows.extend(bench_system(name, system, number, repeats))
    _print_steps(rows, number, repeats)
    runs = bench_run_steps(default_systems(), duration=0.3 if quick else 2.0,
                           repeats=1 if quick else 3)  # fmt: skip
    _print_runs(runs)
    uncertain = bench_uncertainty(number, repeats)
    _print_uncertainty(uncertain)
    sim = bench_simulation(1, duration=1.0) if quick else bench_simulation()
    print(
        f"pv.simulate, paper's scenario ({sim.samples} samples, {sim.substeps} RK4 substeps): "
        f"{sim.simulate_s:.3f} s; {sim.aba_calls} pin.aba calls: {sim.aba_s:.3f} s; ratio {sim.ratio:.2f}"
    )
    full = sim if not quick else bench_simulation(1)  # the ratio is to the whole 20 s scenario
    planning: list[PlanningRow] = []
    if available("plan"):
        planning = bench_planning(full.simulate_s, repeats=1 if quick else 3, warm_up=not quick)
        planning.append(bench_replan(full.simulate_s, repeats=1 if quick else 5))
        _print_planning(planning, full.simulate_s)
    else:
        print("planning: skipped (the planner needs the [plan] extra)")
    if json_path:
        doc = {
            "machine": {"python": platform.python_version(), "platform": platform.platform(),
                        "processor": platform.processor() or platform.machine(), "pinocchio": pin.__version__},
            "rows": [asdict(r) for r in rows],
            "run_steps": [asdict(run) for run in runs],
            "uncertainty": [asdict(u) for u in uncertain],
            "simulation": asdict(sim),
            "planning": [asdict(r) for r in planning],
        }  # fmt: skip
        write_atomically(json_path, lambda fh: fh.write(json.dumps(doc, indent=2)), mode="w")
        print(f"wrote {json_path}")
    return 0


def _print_steps(rows: list[BenchRow], number: int, repeats: int) -> None:
    print(
        f"{'robot':<24}{'nv':>4}{'n_u':>4}  {'mode':<11}{'step':<9}{'filter [µs]':>12}{'floor [µs]':>12}{'ratio':>8}"
    )
    for r in rows:
        flag = (
            "" if r.active == (r.step == "active") or r.mode == "none" else "  (setup check failed)"
        )
        print(
            f"{r.robot:<24}{r.nv:>4}{r.n_u:>4}  {r.mode:<11}{r.step:<9}{r.median_us:>12.2f}"
            f"{r.floor_us:>12.2f}{r.ratio:>8.2f}{flag}"
        )
    print("floor = crba + computeCoriolisMatrix + computeGeneralizedGravity at the same state; medians of "
          f"{repeats} x {number} calls")  # fmt: skip


def _print_runs(runs: list[RunStepsRow]) -> None:
    print(f"\n{'steps of a run':<32}{'steps':>6}{'active':>7}{'median':>8}{'p90':>8}{'p99':>8}{'max':>8}"
          f"{'[ms]':>5}{'floor [µs]':>11}{'÷ floor':>9}{'peak/limit':>11}  rollouts per step")  # fmt: skip
    for r in runs:
        hist = " ".join(f"{k}:{n}" for k, n in r.rollouts.items())
        robot = r.robot + (" +limits" if r.limits else "")
        print(f"{robot:<32}{r.steps:>6}{r.active:>7}{r.median_ms:>8.3f}{r.p90_ms:>8.3f}{r.p99_ms:>8.3f}"
              f"{r.max_ms:>8.3f}{'':>5}{r.floor_us:>11.2f}{r.median_ms * 1e3 / r.floor_us:>9.0f}"
              f"{r.peak_ratio:>11.4f}  {hist}")  # fmt: skip
    print("(the default valve on a PD move, E_umax a fifth of the unfiltered peak; active: the valve changed the "
          "reference or E_u was above 0.9 E_umax; +limits: acceleration limits of 3x the unfiltered run's largest "
          "|a_ref,j|; floor: one pin.rnea + pin.crba pair on that robot; ÷ floor: "
          "the median over it; rollouts per step: active steps by the braking lookahead's rollouts; figures: "
          "medians over interleaved runs)")  # fmt: skip


def _print_uncertainty(rows: list[UncertaintyRow]) -> None:
    print(
        f"\n{'uncertainty (crane)':<24}{'ranges':>7}{'models':>8}  {'step':<9}{'filter [µs]':>12}{'÷ nominal':>11}"
    )
    for u in rows:
        print(
            f"{'default valve':<24}{u.ranges:>7}{u.models:>8}  {u.step:<9}{u.median_us:>12.2f}{u.ratio:>11.2f}"
        )
    print("(models: the box's vertices, each judging every candidate; ÷ nominal: over the same step "
          "without a box)\n")  # fmt: skip


def _print_planning(planning: list[PlanningRow], simulate_s: float) -> None:
    print(
        f"\n{'planning (paper crane)':<24}{'objective':<16}{'median [s]':>11}{'move [s]':>10}{'iterations':>12}"
        f"{'status':>11}{'÷ simulate':>12}"
    )
    for p in planning:
        print(
            f"{'move ' + str(p.move):<24}{p.objective:<16}{p.median_s:>11.3f}{p.duration_s:>10.2f}"
            f"{p.iterations:>12d}{p.status:>11}{p.ratio:>12.2f}"
        )
    print(f"(÷ simulate: over one pv.simulate of the 20 s scenario, {simulate_s:.3f} s in this run)")  # fmt: skip
