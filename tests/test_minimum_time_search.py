"""The minimum-time search's logic on a stand-in problem whose feasibility is a rule of the
node count, the start (cold or warm) and the grid (the nodes or the fine grid): where it
grows, bisects, descends and falls back, and what it reports as the longest failure."""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace

import numpy as np
import pytest

from powervalve.plan.objectives import minimum_time
from powervalve.plan.result import Attempt, PlanStatus

#: (nodes, the node count of the plan a warm try starts from (0: cold), on the fine grid)
Rule = Callable[[int, int, bool], bool]


class StandIn:
    """What :func:`minimum_time` asks of a move problem (``rule``: whether a solve converges;
    ``fine_from``: the fewest nodes the fine grid accepts). 0.1 s nodes; the limits' bound is
    2 s (1 m at 1 m/s², bang-bang), so at most 19 nodes cannot be feasible from rest."""

    node_dt = 0.1
    acceleration_limit = np.array([1.0])
    velocity_limit = None
    travel = np.array([1.0])
    v0 = np.zeros(1)
    system = SimpleNamespace(sa=slice(0, 1))
    node_bound = 1.0

    def __init__(self, rule: Rule, fine_from: int) -> None:
        self.rule, self.fine_from = rule, fine_from
        self.tries: list[tuple[int, int, bool]] = []

    def speed_tolerance(self, duration: float) -> float:
        return 1e-3

    def initial_guess(self, nodes: int) -> list[int]:
        return [0] * nodes

    def rescaled(self, attempt: Attempt, nodes: int) -> list[int]:
        return [attempt.nodes] * nodes

    def solve(self, nodes: int, guess: list[int], iterations: int, fine: bool = True) -> Attempt:
        seed = guess[0] if guess else 0
        self.tries.append((nodes, seed, fine))
        ok = self.rule(nodes, seed, fine) and (nodes >= self.fine_from or not fine)
        status = PlanStatus.CONVERGED if ok else PlanStatus.ITERATION_LIMIT
        return Attempt(nodes, [nodes] * nodes, status, 1)

    def check(self, attempt: Attempt, bound: float, fine: bool = True) -> Attempt:
        ok = attempt.nodes >= self.fine_from  # a plan the nodes accepted, on the fine grid
        attempt.status = PlanStatus.CONVERGED if ok else PlanStatus.ITERATION_LIMIT
        return attempt


def _search(rule: Rule, fine_from: int = 0) -> tuple[Attempt, StandIn]:
    """The search on a stand-in whose solves follow ``rule``, and whose fine grid refuses
    plans of fewer than ``fine_from`` nodes."""
    problem = StandIn(rule, fine_from)
    return minimum_time(problem, max_horizon=10.0), problem  # type: ignore[arg-type]


def test_a_monotone_problem_ends_one_node_above_a_warm_failure_from_its_neighbour():
    best, problem = _search(lambda n, seed, fine: n >= 27)
    assert best.status is PlanStatus.CONVERGED and best.nodes == 27
    assert best.longest_failed == pytest.approx(2.6)
    assert best.lower_bound == pytest.approx(2.0)
    assert (26, 27, False) in problem.tries


def test_where_tries_from_far_plans_stall_the_search_retries_from_the_neighbour():
    """Solves converge from 30 nodes, but only warm from a plan at most two nodes longer
    (from 36 on, from anywhere): the bisection's failure at 35 nodes, warm from 38, proves
    nothing. The search retries there from the plan one node longer, and descends to 30
    nodes (it stopped at 36 when any warm failure counted as one)."""

    def rule(n: int, seed: int, fine: bool) -> bool:
        return n >= 36 or (n >= 30 and 0 < seed - n <= 2)

    best, problem = _search(rule)
    assert best.nodes == 30 and best.longest_failed == pytest.approx(2.9)
    assert problem.tries[-1] == (29, 30, False)  # the lower end, warm from its neighbour


def test_where_the_fine_grid_refuses_the_nodes_shortest_plan_it_bisects_down_on_it():
    """The nodes accept 27 nodes, the fine grid only 30 (overshoot between the nodes): the
    fine grid refuses the nodes' shortest plan, accepts the next longer one the search
    found (32 nodes), and the search bisects on the fine grid between them (it returned
    32 nodes before, six above the nodes' failure)."""
    best, problem = _search(lambda n, seed, fine: n >= 27, fine_from=30)
    assert best.nodes == 30
    assert best.longest_failed == pytest.approx(2.9)
    assert (29, 30, True) in problem.tries


def test_where_nothing_converges_up_to_the_cap_it_is_infeasible():
    best, problem = _search(lambda n, seed, fine: False)
    assert best.status is PlanStatus.INFEASIBLE
    assert max(n for n, _, _ in problem.tries) * StandIn.node_dt <= 10.0
