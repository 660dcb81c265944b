"""Per-step cost of ``PowerValve.filter``, against the Pinocchio floor measured in the same run.

The floor is crba + computeCoriolisMatrix + computeGeneralizedGravity at the same state:
what any valve built on the partitioned M and C must at least compute. Each figure is the
median over ``repeats`` blocks of ``number`` calls, after a warm-up.
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

from .exceptions import PowerValveError
from .io import write_atomically
from .resources import bundled_scenario, bundled_urdf
from .system import UnderactuatedSystem
from .valve import MODES, PowerValve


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


def median_us(fn: Callable[[], object], number: int, repeats: int) -> float:
    """Median time of one call [µs], over ``repeats`` blocks of ``number`` calls."""
    for _ in range(max(10, number // 10)):  # warm-up
        fn()
    blocks = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for _ in range(number):
            fn()
        blocks.append((time.perf_counter_ns() - t0) / number / 1e3)
    return statistics.median(blocks)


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
    from . import robots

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
    ``models`` = 2^ranges vertex models (:mod:`powervalve.valve.ensemble`)."""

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


@dataclass(frozen=True)
class RunStepsRow:
    """The default valve's steps over a run: PD moves of every one-coordinate actuated joint
    by up to 0.5 (rad or m) from the neutral pose, E_umax a fifth of the unfiltered peak."""

    robot: str
    steps: int
    active: int
    """Steps where the valve was active or E_u was above 0.9 E_umax (it looks ahead)."""
    median_ms: float
    p90_ms: float
    peak_ratio: float


def bench_run_steps(name: str, system: UnderactuatedSystem, duration: float = 2.0, dt: float = 0.005,
                    seed: int = 0) -> RunStepsRow:  # fmt: skip
    """Each filter call of a run timed; the median and p90 of the active ones."""
    from .references import PDReference
    from .simulate import rollout

    rng = np.random.default_rng(seed)
    q0, m = system.neutral(), system.model
    goal = {}
    for j in system.actuated:
        jm = m.joints[m.getJointId(j)]
        if jm.nv == 1 and jm.nq == 1:
            goal[j] = float(q0[jm.idx_q] + rng.uniform(-0.5, 0.5))

    def reference() -> PDReference:
        return PDReference(system, [(0.0, goal)], 8.0, 5.0, start=q0)

    free = rollout(PowerValve(system, 1.0, dt, mode="none"), reference(), q0, duration=duration)
    limit = max(float(np.max(free.energy_peak)), 1e-9) / 5.0
    valve = PowerValve(system, limit, dt)
    filter_step = valve.filter
    times: list[float] = []
    busy: list[bool] = []

    def timed(q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, *, certified: bool = False) -> Any:
        t0 = time.perf_counter()
        out = filter_step(q, v, a_ref, certified=certified)
        times.append(time.perf_counter() - t0)
        busy.append(out.active or out.energy > 0.9 * limit)
        return out

    valve.filter = timed  # type: ignore[method-assign]
    tr = rollout(valve, reference(), q0, duration=duration)
    t = np.array(times)[np.array(busy)] * 1e3 if any(busy) else np.zeros(1)
    return RunStepsRow(name, len(times), int(sum(busy)), float(np.median(t)),
                       float(np.percentile(t, 90)), float(np.max(tr.energy_peak)) / limit)  # fmt: skip


@dataclass(frozen=True)
class SimulationRow:
    """``pv.simulate`` of the paper's scenario against bare ``pin.aba`` calls on the crane."""

    samples: int
    substeps: int
    simulate_s: float
    aba_calls: int
    aba_s: float
    ratio: float


def bench_simulation(repeats: int = 3, duration: float | None = None) -> SimulationRow:
    """The paper's scenario through ``pv.simulate`` (its valve, 3 RK4 substeps: four
    dynamics evaluations per substep) against 20 ``pin.aba`` calls per sample (80,000 for
    the 4000 samples), each timed as the median of ``repeats`` runs."""
    from .scenario import load_scenario
    from .simulate import simulate

    sc = load_scenario(bundled_scenario())
    if duration is not None:
        sc = replace(sc, duration=duration)
    system = sc.system()
    m, d = system.model, system.data
    samples = int(round(sc.duration / sc.dt))
    calls = 20 * samples
    q, v, tau = system.neutral(), np.full(m.nv, 0.1), np.zeros(m.nv)
    aba = pin.aba

    def run_aba() -> None:
        for _ in range(calls):
            aba(m, d, q, v, tau)

    sim_t, aba_t = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        tr = simulate(sc)
        sim_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        run_aba()
        aba_t.append(time.perf_counter() - t0)
    ts, ta = statistics.median(sim_t), statistics.median(aba_t)
    return SimulationRow(samples, tr.substeps, ts, calls, ta, ts / ta)


@dataclass(frozen=True)
class PlanningRow:
    """Planning one move of the paper's scenario (:func:`powervalve.plan_move`)."""

    move: int
    objective: str
    """"fixed horizon" (3.2 s) or "minimum time"."""
    median_s: float
    duration_s: float
    iterations: int
    status: str
    ratio: float
    """median_s over one ``pv.simulate`` of the paper's scenario, measured in the same run."""


#: The paper's PD's own peak accelerations (slew, trolley), the planner's limits here.
PAPER_LIMITS = {"slew": 0.873, "trolley": 0.8}


def bench_planning(simulate_s: float, repeats: int = 3) -> list[PlanningRow]:
    """Each move of the paper's scenario planned from rest, with a fixed 3.2 s horizon and
    in minimum time under PAPER_LIMITS; medians of ``repeats`` plans (after a warm-up)."""
    from .plan import plan_move
    from .scenario import load_scenario

    sc = load_scenario(bundled_scenario())
    system = sc.system()
    q = sc.initial_configuration(system)
    rows = []
    for k, (_, goal) in enumerate(sc.targets):
        for objective, horizon in (("fixed horizon", 3.2), ("minimum time", None)):

            def plan(horizon: float | None = horizon, q: np.ndarray = q, goal: dict = goal):  # type: ignore[type-arg]
                return plan_move(system, q, None, goal, energy_limit=sc.energy_limit,
                                 acceleration_limit=PAPER_LIMITS, horizon=horizon, sample_dt=sc.dt)  # fmt: skip

            p = plan()  # warm-up
            times = [plan().solve_time for _ in range(repeats)]
            t = statistics.median(times)
            rows.append(
                PlanningRow(
                    k + 1, objective, t, p.duration, p.iterations, p.status.value, t / simulate_s
                )
            )
        q = p.goal
    return rows


def run_bench(json_path: str | None = None, quick: bool = False) -> int:
    """Print the per-step cost table (``powervalve bench``)."""
    number, repeats = (30, 3) if quick else (300, 7)
    rows: list[BenchRow] = []
    for name, system in default_systems():
        rows.extend(bench_system(name, system, number, repeats))
    _print_steps(rows, number, repeats)
    runs = [bench_run_steps(name, system, duration=0.3 if quick else 2.0)
            for name, system in default_systems()]  # fmt: skip
    _print_runs(runs)
    uncertain = bench_uncertainty(number, repeats)
    _print_uncertainty(uncertain)
    sim = bench_simulation(1, duration=1.0) if quick else bench_simulation()
    print(
        f"pv.simulate, paper's scenario ({sim.samples} samples, {sim.substeps} RK4 substeps): "
        f"{sim.simulate_s:.3f} s; {sim.aba_calls} pin.aba calls: {sim.aba_s:.3f} s; ratio {sim.ratio:.2f}"
    )
    full = sim if not quick else bench_simulation(1)  # the ratio is to the whole 20 s scenario
    planning = bench_planning(full.simulate_s, repeats=1 if quick else 3)
    _print_planning(planning, full.simulate_s)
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
    print(
        f"\n{'steps of a run':<24}{'steps':>6}{'active':>7}{'median [ms]':>13}{'p90 [ms]':>10}{'peak/limit':>12}"
    )
    for run in runs:
        print(
            f"{run.robot:<24}{run.steps:>6}{run.active:>7}{run.median_ms:>13.3f}{run.p90_ms:>10.3f}"
            f"{run.peak_ratio:>12.4f}"
        )
    print("(the default valve on a PD move, E_umax a fifth of the unfiltered peak; active: the valve "
          "changed the reference or E_u was above 0.9 E_umax)")  # fmt: skip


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
