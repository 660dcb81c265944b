"""Replanning a move from a measured state: one step of model-predictive control.

A replan plans the rest of a move again from the state the plant is in, warm-started from
the last plan or replan, shifted in time (its accelerations from now on, then zero), with
few SQP iterations (a real-time iteration when they are 1 or 2). Its horizon shrinks to the
move's end (a receding horizon would postpone the arrival: with the control's cost, each
replan of a longer horizon moves more slowly); where a replan fails, the end moves to
``extension`` [s] from now. A swing that a plant which is not the model leaves at the goal
takes about two swing periods to remove: on the crane with a 20 % longer rope, from the
goal of its second move, a plan over 1.5 s stalled where 3 s converged in 5 iterations.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..model.system import UnderactuatedSystem
from .inputs import slowest_period
from .planner import plan_move
from .result import Plan, Seed

#: Where a replan fails, the move's end moves to this many of the slowest swing periods at
#: the goal from now.
EXTENSION_PERIODS = 2.0


def shifted(plan: Plan, elapsed: float, horizon: float) -> Seed:
    """``plan``'s accelerations from ``elapsed`` [s] into it on, per valve sample, then zero
    (at rest at its goal) up to ``horizon`` [s]."""
    dt = plan.sample_dt
    a = plan.sampled_acceleration()
    k = max(0, int(round(elapsed / dt)))
    n = max(1, int(round(horizon / dt)))
    out = np.zeros((n, a.shape[1]))
    tail = a[k : k + n]
    out[: tail.shape[0]] = tail
    return Seed(out, n * dt)


def extension(system: UnderactuatedSystem, goal: np.ndarray, fallback: float) -> float:
    """EXTENSION_PERIODS slowest swing periods at the goal [s] (``fallback`` where gravity
    holds no unactuated joint)."""
    period = slowest_period(system, goal)
    return EXTENSION_PERIODS * period if np.isfinite(period) else fallback


def replan_move(
    plan: Plan,
    elapsed: float,
    q: np.ndarray,
    v: np.ndarray,
    target: Mapping[str, float | Sequence[float]] | np.ndarray,
    *,
    horizon: float,
    iterations: int,
    system: UnderactuatedSystem | None = None,
    **options: Any,
) -> Plan:
    """The rest of ``plan``'s move planned again from (q, v), ``elapsed`` [s] into it, over
    ``horizon`` [s] (at least one node), warm-started from :func:`shifted`, with at most
    ``iterations`` SQP iterations, on ``system`` (default: the plan's). ``options`` go to
    :func:`plan_move` (energy_limit, acceleration_limit, ...)."""
    horizon = max(horizon, plan.node_dt)
    return plan_move(system or plan.system, q, v, target, horizon=horizon,
                     initial_guess=shifted(plan, elapsed, horizon), max_iterations=iterations,
                     **options)  # fmt: skip
