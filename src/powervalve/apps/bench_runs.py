"""Whole runs for ``powervalve bench``: the steps of a closed loop on each robot
(:func:`bench_run_steps`), the paper's scenario (:func:`bench_simulation`) and the
planner's moves (:func:`bench_planning`)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

from ..model.system import UnderactuatedSystem
from ..resources import bundled_scenario
from ..valve import PowerValve
from ..valve.budget import DEFAULT_ROLLOUT_BUDGET


@dataclass(frozen=True)
class RunStepsRow:
    """The default valve's steps over a run: PD moves of every one-coordinate actuated joint
    by up to 0.5 (rad or m) from the neutral pose, E_umax a fifth of the unfiltered peak.
    Times of the active steps (the valve active or E_u above 0.9 E_umax: it looks ahead);
    over several runs, the median of each figure."""

    robot: str
    steps: int
    active: int
    median_ms: float
    p90_ms: float
    p99_ms: float
    max_ms: float
    peak_ratio: float
    floor_us: float
    """One ``pin.rnea`` + ``pin.crba`` pair on the robot, timed in the same run [µs]."""
    rollouts: dict[int, int]
    """Active steps by the number of braking-lookahead rollouts they made."""
    limits: bool = False
    """With acceleration limits: 3x the largest |a_ref,j| of the unfiltered run."""


def run_steps(name: str, system: UnderactuatedSystem, duration: float = 2.0, dt: float = 0.005,
              seed: int = 0, rollout_budget: int | None = DEFAULT_ROLLOUT_BUDGET,
              limits: bool = False) -> RunStepsRow:  # fmt: skip
    """One run of ``duration`` [s], each filter call timed; with ``limits``, under
    acceleration limits of 3x the unfiltered run's largest |a_ref,j|."""
    from ..sim.references import PDReference
    from ..sim.rollout import rollout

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
    accel = None
    if limits:
        accel = 3.0 * np.max(np.abs(free.a_ref), axis=0)
        accel = np.maximum(accel, 1e-3 * max(float(np.max(accel)), 1e-6))  # a joint left still
    valve = PowerValve(system, limit, dt, rollout_budget=rollout_budget, acceleration_limit=accel)
    filter_step = valve.filter
    guard = getattr(valve.strategy, "guard", None)
    times: list[float] = []
    counts: list[int] = []

    def timed(q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, *, certified: bool = False) -> Any:
        t0 = time.perf_counter()
        out = filter_step(q, v, a_ref, certified=certified)
        times.append(time.perf_counter() - t0)
        counts.append(-1 if not (out.active or out.energy > 0.9 * limit)
                      else guard.rollouts if guard is not None else 0)  # fmt: skip
        return out

    valve.filter = timed  # type: ignore[method-assign]
    tr = rollout(valve, reference(), q0, duration=duration)
    busy = np.array(counts) >= 0
    t = np.array(times)[busy] * 1e3 if busy.any() else np.zeros(1)
    q, v = tr.q[len(tr.q) // 2], tr.v[len(tr.v) // 2]
    floor = median_us(lambda: (pin.rnea(m, system.data, q, v, v), pin.crba(m, system.data, q)))
    hist: dict[int, int] = {}
    for c in np.array(counts)[busy].tolist():
        hist[c] = hist.get(c, 0) + 1
    return RunStepsRow(name, len(times), int(busy.sum()), float(np.median(t)), float(np.percentile(t, 90)),
                       float(np.percentile(t, 99)), float(np.max(t)), tr.peak_ratio, floor,
                       dict(sorted(hist.items())), limits)  # fmt: skip


def bench_run_steps(systems: list[tuple[str, UnderactuatedSystem]], duration: float = 2.0,
                    repeats: int = 3, rollout_budget: int | None = DEFAULT_ROLLOUT_BUDGET) -> list[RunStepsRow]:  # fmt: skip
    """:func:`run_steps` on each robot, without and with limits, ``repeats`` runs
    interleaved across the robots (a slow spell of the machine hits every robot alike); per
    robot, the median of each figure over its runs (the histogram and the peak are the
    same in every run)."""
    runs: dict[tuple[str, bool], list[RunStepsRow]] = {}
    for _ in range(repeats):
        for name, system in systems:
            for limits in (False, True):
                runs.setdefault((name, limits), []).append(
                    run_steps(name, system, duration, rollout_budget=rollout_budget, limits=limits)
                )
    rows = []
    for rs in runs.values():
        med = {f: statistics.median(getattr(r, f) for r in rs)
               for f in ("median_ms", "p90_ms", "p99_ms", "max_ms", "floor_us")}  # fmt: skip
        rows.append(replace(rs[0], **med))
    return rows


#: A block of timed calls lasts at most about this long [s]: a slow step (an active one on
#: a big robot) is timed over fewer calls, so that the whole bench stays within minutes.
BLOCK_SECONDS = 0.05


def median_us(fn: Callable[[], object], number: int = 300, repeats: int = 7) -> float:
    """Median time of one call [µs], over ``repeats`` blocks of ``number`` calls (fewer,
    down to 3, where a block would last longer than BLOCK_SECONDS)."""
    t0 = time.perf_counter()
    fn()
    number = max(3, min(number, int(BLOCK_SECONDS / max(time.perf_counter() - t0, 1e-9))))
    for _ in range(max(3, number // 10)):  # warm-up
        fn()
    blocks = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for _ in range(number):
            fn()
        blocks.append((time.perf_counter_ns() - t0) / number / 1e3)
    return statistics.median(blocks)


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
    from ..sim.run import simulate
    from ..sim.scenario_file import load_scenario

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


def bench_planning(simulate_s: float, repeats: int = 3, warm_up: bool = True) -> list[PlanningRow]:
    """Each move of the paper's scenario planned from rest, with a fixed 3.2 s horizon and
    in minimum time under PAPER_LIMITS; medians of ``repeats`` plans (after a warm-up plan,
    unless ``warm_up`` is False: then the first plan is one of the repeats)."""
    from ..plan import plan_move
    from ..sim.scenario_file import load_scenario

    sc = load_scenario(bundled_scenario())
    system = sc.system()
    q = sc.initial_configuration(system)
    rows = []
    for k, (_, goal) in enumerate(sc.targets):
        for objective, horizon in (("fixed horizon", 3.2), ("minimum time", None)):

            def plan(horizon: float | None = horizon, q: np.ndarray = q, goal: dict = goal):  # type: ignore[type-arg]
                return plan_move(system, q, None, goal, energy_limit=sc.energy_limit,
                                 acceleration_limit=PAPER_LIMITS, horizon=horizon, sample_dt=sc.dt)  # fmt: skip

            p = plan()  # the warm-up, or the first repeat
            first = [] if warm_up else [p.solve_time]
            times = first + [plan().solve_time for _ in range(repeats - len(first))]
            t = statistics.median(times)
            rows.append(
                PlanningRow(
                    k + 1, objective, t, p.duration, p.iterations, p.status.value, t / simulate_s
                )
            )
        q = p.goal
    return rows


#: The replan the bench times: 0.2 s into move 1's minimum-time plan, run on a rope this much
#: longer than the planner's model, with this many SQP iterations (as ``PlannedReference(...,
#: replan=0.2, iterations=3)`` would).
REPLAN_ROPE, REPLAN_AT, REPLAN_ITERATIONS = 1.2, 0.2, 3


def bench_replan(simulate_s: float, repeats: int = 3) -> PlanningRow:
    """One model-predictive replan (:func:`powervalve.plan.replanning.replan_move`) of the
    paper's move 1 from the state a longer rope has left it in; the median of ``repeats``."""
    from ..model.uncertainty import perturbed_system
    from ..plan import plan_move
    from ..plan.replanning import replan_move
    from ..sim.plants import ModelPlant
    from ..sim.rollout import rollout
    from ..sim.scenario_file import load_scenario

    sc = load_scenario(bundled_scenario())
    system = sc.system()
    q0 = sc.initial_configuration(system)
    goal = sc.targets[0][1]
    kw = dict(energy_limit=sc.energy_limit, acceleration_limit=PAPER_LIMITS, sample_dt=sc.dt)
    plan = plan_move(system, q0, None, goal, **kw)  # type: ignore[arg-type]
    plant = ModelPlant(perturbed_system(system, {"payload": {"com_scale": REPLAN_ROPE}}))
    valve = PowerValve(system, sc.energy_limit, sc.dt)
    tr = rollout(valve, plan.reference(), q0, duration=REPLAN_AT, plant=plant)
    q, v = tr.q[-1], tr.v[-1]

    def replan() -> Any:
        return replan_move(plan, REPLAN_AT, q, v, goal, horizon=plan.duration - REPLAN_AT,
                           iterations=REPLAN_ITERATIONS, **kw)  # type: ignore[arg-type]  # fmt: skip

    p = replan()
    t = statistics.median([p.solve_time] + [replan().solve_time for _ in range(repeats - 1)])
    label = f"replan, {REPLAN_ITERATIONS} it."
    return PlanningRow(1, label, t, p.duration, p.iterations, p.status.value, t / simulate_s)
