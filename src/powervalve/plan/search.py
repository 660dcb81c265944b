"""Minimum time: the fewest nodes for which the move's problem is feasible.

The acceleration (and velocity) limits alone bound the move's duration from below, joint by
joint; the search starts a little above that bound, grows the horizon until a plan is
feasible, then bisects between the last infeasible and the first feasible node count,
warm-starting each try from the best plan stretched in time.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import PlanError
from .problem import Attempt, MoveProblem
from .result import PlanStatus
from .tuning import GROWTH, MAX_HORIZON, MAX_HORIZON_FACTOR, POSITION_TOLERANCE, SEARCH_ITERATIONS


def lower_bound(problem: MoveProblem) -> float:
    """The shortest move the acceleration (and velocity) limits allow from rest,
    joint by joint: bang-bang, or trapezoidal where the velocity limit caps it."""
    A = problem.acceleration_limit
    if A is None:
        raise PlanError("a minimum-time plan needs an acceleration limit ([limits] acceleration)")
    d = problem.travel
    T = 2.0 * np.sqrt(d / A)
    if problem.velocity_limit is not None:
        V = problem.velocity_limit
        T = np.where(d > V**2 / A, d / V + V / A, T)
    return float(np.max(T, initial=0.0))


def starts_at_rest(problem: MoveProblem, duration: float) -> bool:
    """The actuated joints start at rest, to the tolerance a plan ends with."""
    scale = POSITION_TOLERANCE * np.maximum(problem.travel, 1e-3) / max(duration, problem.sample_dt)
    return bool(np.all(np.abs(problem.v0[problem.system.sa]) <= scale))


def minimum_time(problem: MoveProblem, max_horizon: float | None = None) -> Attempt:
    """The fewest nodes with a feasible plan: grow from the lower bound by GROWTH, then
    bisect; INFEASIBLE when none up to ``max_horizon`` [s] (default: MAX_HORIZON_FACTOR
    times the lower bound, at most MAX_HORIZON) is."""
    h = problem.node_dt
    T_lb = lower_bound(problem)
    cap = (
        min(MAX_HORIZON, max(MAX_HORIZON_FACTOR * T_lb, 10.0 * h))
        if max_horizon is None
        else max_horizon
    )
    # fewer nodes than the limits' bound: infeasible from rest (a moving start: unknown)
    lo = max(0, math.ceil(T_lb / h - 1e-9) - 1) if starts_at_rest(problem, T_lb) else 0
    nodes = max(lo + 1, math.ceil(1.15 * T_lb / h))
    iterations = 0
    best: Attempt | None = None
    last: Attempt | None = None
    while best is None:
        if nodes * h > cap:
            status = PlanStatus.INFEASIBLE
            out = last or Attempt(nodes, [], status, 0)
            out.status, out.iterations = status, iterations
            return out
        guess = (
            problem.initial_guess(nodes)
            if last is None or last.trajectory is None
            else problem.rescaled(last, nodes)
        )
        attempt = problem.solve(nodes, guess, SEARCH_ITERATIONS)
        iterations += attempt.iterations
        if attempt.status is PlanStatus.CONVERGED:
            best = attempt
        else:
            lo, last = nodes, attempt
            nodes = max(nodes + 1, math.ceil(nodes * GROWTH))
    hi = best.nodes
    while hi - lo > 1:
        mid = (lo + hi) // 2
        attempt = problem.solve(mid, problem.rescaled(best, mid), SEARCH_ITERATIONS)
        iterations += attempt.iterations
        if attempt.status is PlanStatus.CONVERGED:
            best, hi = attempt, mid
        else:
            lo = mid
    best.iterations = iterations
    return best
