"""What a move's plan optimises: the :class:`Objective` extension point, and its two
objectives, :class:`MinimumTime` and :class:`FixedHorizon`.

An objective decides how many nodes the move's problem (:class:`MoveProblem`) gets and
solves it; a new objective is a subclass with a ``name`` (defining it registers it, and the
scenario's ``reference.objective`` comes from the registry).

Minimum time is the fewest nodes for which the move's problem is feasible. The acceleration (and velocity) limits alone bound the move's duration from below, joint by
joint; the search starts a little above that bound, grows the horizon until a plan is
feasible, then bisects between the last infeasible and the first feasible node count,
warm-starting each try from the best plan stretched in time; where the bracket's lower end
failed only cold (in the growth), it steps down from the best plan, each try warm from the
last, and bisects again (a failed solve is not a proof: warm tries converge where cold
ones stall).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..exceptions import PlanError
from .inputs import slowest_period
from .planner_tuning import (
    DESCENT,
    FINE_CANDIDATES,
    FIXED_ITERATIONS,
    GROWTH,
    MAX_HORIZON,
    MAX_HORIZON_FACTOR,
    MAX_PERIODS,
    SEARCH_ITERATIONS,
)
from .result import Attempt, PlanStatus

if TYPE_CHECKING:
    from .move_problem import MoveProblem


class Objective(ABC):
    """How a move is planned: the horizon, and the solve.

    Class attributes:
        name: The objective's name (a scenario's ``reference.objective``); defining a
            subclass with a name registers it.
        needs_acceleration_limit: Planning needs the actuators' acceleration limits.
        needs_horizon: The objective takes the move's duration (``horizon`` [s]).
    """

    name: ClassVar[str] = ""
    needs_acceleration_limit: ClassVar[bool] = False
    needs_horizon: ClassVar[bool] = False
    horizon: float | None = None
    """The move's duration [s], for objectives that take one."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.name:
            OBJECTIVES[cls.name] = cls

    @classmethod
    def check(cls, acceleration_limit: object, horizon: float | None = None) -> None:
        """Raise :class:`PlanError` where the request cannot be planned this way."""
        if cls.needs_acceleration_limit and acceleration_limit is None:
            raise PlanError(
                f"a {cls.name.replace('_', '-')} plan needs [limits] acceleration (the "
                "acceleration_limit: a number, or one per actuated joint)"
            )
        if cls.needs_horizon and horizon is None:
            raise PlanError(f"a {cls.name.replace('_', '-')} plan needs a horizon [s]")

    @abstractmethod
    def solve(self, problem: MoveProblem) -> Attempt:
        """Plan the move: the best attempt found."""


#: The registered objectives by name.
OBJECTIVES: dict[str, type[Objective]] = {}


class MinimumTime(Objective):
    """The shortest horizon (to within one node) whose plan is feasible: the search below.

    Args:
        max_horizon: The longest move tried [s] (default: :func:`default_cap`).
        iterations: SQP iterations at most, for each horizon tried.
    """

    name = "minimum_time"
    needs_acceleration_limit = True

    def __init__(
        self, max_horizon: float | None = None, iterations: int = SEARCH_ITERATIONS
    ) -> None:
        self.max_horizon, self.iterations = max_horizon, int(iterations)

    def solve(self, problem: MoveProblem) -> Attempt:
        return minimum_time(problem, self.max_horizon, self.iterations)


class FixedHorizon(Objective):
    """A move of a given duration, rounded up to whole nodes.

    Args:
        horizon: The move's duration [s], positive and finite.
        iterations: SQP iterations at most.
    """

    name = "fixed_horizon"
    needs_horizon = True

    def __init__(self, horizon: float, iterations: int = FIXED_ITERATIONS) -> None:
        h = float(horizon)
        if not math.isfinite(h) or h <= 0.0:
            raise PlanError(f"the horizon must be a positive finite time [s], got {horizon!r}")
        self.horizon: float = h
        self.iterations = int(iterations)

    def solve(self, problem: MoveProblem) -> Attempt:
        nodes = max(1, math.ceil(self.horizon / problem.node_dt - 1e-9))
        return problem.solve(nodes, problem.initial_guess(nodes), self.iterations)


def objective_for(
    horizon: float | None, max_horizon: float | None = None, iterations: int | None = None
) -> Objective:
    """Minimum time where ``horizon`` is None, else that fixed horizon; ``iterations``:
    the SQP iterations at most per solve (None: the objective's default)."""
    if horizon is None:
        return MinimumTime(max_horizon, SEARCH_ITERATIONS if iterations is None else iterations)
    return FixedHorizon(horizon, FIXED_ITERATIONS if iterations is None else iterations)


def lower_bound(problem: MoveProblem) -> float:
    """The shortest move the acceleration (and velocity) limits allow from rest,
    joint by joint: bang-bang, or trapezoidal where the velocity limit caps it."""
    A = problem.acceleration_limit
    if A is None:  # no bound (minimum time refuses this case: MinimumTime.check)
        return 0.0
    d = problem.travel
    T = 2.0 * np.sqrt(d / A)
    if problem.velocity_limit is not None:
        V = problem.velocity_limit
        T = np.where(d > V**2 / A, d / V + V / A, T)
    return float(np.max(T, initial=0.0))


def starts_at_rest(problem: MoveProblem, duration: float) -> bool:
    """The actuated joints start at rest, to the tolerance a plan ends with."""
    return bool(np.all(np.abs(problem.v0[problem.system.sa]) <= problem.speed_tolerance(duration)))


def minimum_time(
    problem: MoveProblem, max_horizon: float | None = None, iterations: int = SEARCH_ITERATIONS
) -> Attempt:
    """The fewest nodes with a feasible plan: grow from the lower bound by GROWTH, then
    bisect, each try judged on the nodes alone (a relaxation: a try that fails there fails
    on the fine grid too); the choice is then checked on the fine grid, and where it fails
    there it is solved again with the fine grid in the loop (which lowers the nodes'
    bound), and so are the next longer plans the nodes accepted, then the search bisects
    down to the refused one on the fine grid; where none is accepted, the search runs
    again on the fine grid. INFEASIBLE when none up to ``max_horizon`` [s] (default:
    :func:`default_cap`) is."""
    MinimumTime.check(problem.acceleration_limit)
    h = problem.node_dt
    T_lb = lower_bound(problem)
    cap = default_cap(problem, T_lb) if max_horizon is None else max_horizon
    at_rest = starts_at_rest(problem, T_lb)
    search = _Search(problem, T_lb, at_rest, iterations, fine=False)
    best = search.run(cap)
    total, failed = search.total, search.failed
    if best.status is PlanStatus.CONVERGED:
        best, more, refused = _on_fine_grid(problem, search.converged, iterations)
        total += more
        again = _Search(problem, T_lb, at_rest, iterations, fine=True)
        if best.status is not PlanStatus.CONVERGED:
            best, refused = again.run(cap), 0  # a new search: its own failures
        elif best.nodes - refused > 1 and refused:  # bisect down to the refused plan
            best = again.narrow(best, refused)
        total, failed = total + again.total, max(failed, refused, again.failed)
    best.iterations = total
    if best.status is not PlanStatus.CONVERGED:
        return best
    best.lower_bound = T_lb if at_rest else 0.0
    best.longest_failed = failed * h
    return best


def default_cap(problem: MoveProblem, T_lb: float) -> float:
    """The longest move the search tries by default [s]: MAX_HORIZON_FACTOR times the
    limits' bound ``T_lb``, or MAX_PERIODS of the slowest swing period at the goal where
    that is longer (a short move under a tight bound waits for the swing, not for the
    actuators), at least ten nodes, at most MAX_HORIZON."""
    period = slowest_period(problem.system, problem.goal)
    swing = MAX_PERIODS * period if math.isfinite(period) else 0.0
    return min(MAX_HORIZON, max(MAX_HORIZON_FACTOR * T_lb, swing, 10.0 * problem.node_dt))


def _on_fine_grid(problem: MoveProblem, converged: list[Attempt],
                  iterations: int) -> tuple[Attempt, int, int]:  # fmt: skip
    """The shortest of the plans the nodes accepted (``converged``; the FINE_CANDIDATES
    fewest nodes) that the fine grid accepts, each solved again with the fine grid in the
    loop where it fails there. Returns (it, else a failed attempt; the iterations; the
    most nodes refused on the way, 0 where none was)."""
    total = refused = 0
    for attempt in sorted(converged, key=lambda a: a.nodes)[:FINE_CANDIDATES]:
        attempt.status = PlanStatus.ITERATION_LIMIT  # converged on the nodes: the fine grid decides
        checked = problem.check(attempt, problem.node_bound)
        if checked.status is not PlanStatus.CONVERGED:
            checked = problem.solve(attempt.nodes, attempt.us, iterations)
            total += checked.iterations
        if checked.status is PlanStatus.CONVERGED:
            return checked, total, refused
        refused = attempt.nodes
    return Attempt(0, [], PlanStatus.ITERATION_LIMIT, total), total, refused


class _Search:
    """:func:`minimum_time`'s search, each try checked on the fine grid or (not ``fine``)
    on the nodes alone. After :meth:`run`: ``total`` iterations, ``failed`` the most nodes
    tried without a feasible plan (0: none above the limits' bound), ``converged`` the
    tries that converged."""

    def __init__(self, problem: MoveProblem, T_lb: float, at_rest: bool, iterations: int,
                 fine: bool) -> None:  # fmt: skip
        self.problem, self.iterations, self.fine = problem, iterations, fine
        h = problem.node_dt
        # fewer nodes than the limits' bound: infeasible from rest (a moving start: unknown)
        self.floor = max(0, math.ceil(T_lb / h - 1e-9) - 1) if at_rest else 0
        self.start = max(self.floor + 1, math.ceil(1.15 * T_lb / h))
        self.total, self.failed = 0, 0
        self.converged: list[Attempt] = []

    def _try(self, nodes: int, guess: list[np.ndarray]) -> Attempt:
        attempt = self.problem.solve(nodes, guess, self.iterations, self.fine)
        self.total += attempt.iterations
        if attempt.status is PlanStatus.CONVERGED:
            self.converged.append(attempt)
        return attempt

    def run(self, cap: float) -> Attempt:
        """The fewest nodes' attempt, else an INFEASIBLE one."""
        problem, h = self.problem, self.problem.node_dt
        lo, nodes = self.floor, self.start
        best: Attempt | None = None
        last: Attempt | None = None
        while best is None:
            if nodes * h > cap:
                out = last or Attempt(nodes, [], PlanStatus.INFEASIBLE, 0)
                out.status, out.iterations = PlanStatus.INFEASIBLE, self.total
                return out
            guess = (
                problem.initial_guess(nodes)
                if last is None or last.trajectory is None
                else problem.rescaled(last, nodes)
            )
            attempt = self._try(nodes, guess)
            if attempt.status is PlanStatus.CONVERGED:
                best = attempt
            else:
                lo, last, self.failed = nodes, attempt, nodes
                nodes = max(nodes + 1, math.ceil(nodes * GROWTH))
        return self.narrow(best, lo)

    def narrow(self, best: Attempt, lo: int, seed: int = 0) -> Attempt:
        """Bisect between ``lo`` (failed, warm from a plan of ``seed`` nodes; 0: cold) and
        ``best``, then descend where the lower end failed cold or warm from a plan longer
        than its neighbour's: the fewest nodes' attempt."""
        best, lo, seed = self._bisect(best, lo, seed)
        while lo > self.floor and seed != lo + 1:
            best, lo, seed = self._descend(best, lo)
        self.failed = lo if lo > self.floor else 0
        return best

    def _bisect(self, best: Attempt, lo: int, seed: int = 0) -> tuple[Attempt, int, int]:
        """Bisect between ``lo`` nodes (failed, warm from a plan of ``seed`` nodes; 0: cold)
        and ``best``'s, each try warm from the best plan so far. Returns (the fewest nodes'
        attempt, the lower end, the node count of the plan its failure started from)."""
        hi = best.nodes
        while hi - lo > 1:
            mid = (lo + hi) // 2
            attempt = self._try(mid, self.problem.rescaled(best, mid))
            if attempt.status is PlanStatus.CONVERGED:
                best, hi = attempt, mid
            else:
                lo, seed = mid, best.nodes
        return best, lo, seed

    def _descend(self, best: Attempt, lo: int) -> tuple[Attempt, int, int]:
        """Where the bracket's lower end ``lo`` failed only cold (in the growth, from a
        quintic or a failed try) or warm from a plan longer than the best, which proves
        little where the solver stalls: retry it warm from the best plan, and while that
        converges step down by DESCENT, each try warm from the last; then bisect between
        the warm failure and the best plan. Returns as :meth:`_bisect`."""
        nodes = lo
        while nodes > self.floor:
            attempt = self._try(nodes, self.problem.rescaled(best, nodes))
            if attempt.status is not PlanStatus.CONVERGED:
                break
            best = attempt
            nodes = max(self.floor, min(nodes - 1, math.floor(nodes * DESCENT)))
        return self._bisect(best, nodes, best.nodes)
