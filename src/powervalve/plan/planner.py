"""Plan one move: from a measured state to a target at rest, under the energy bound and
the actuators' limits, in minimum time or over a fixed horizon.

The problem (:mod:`powervalve.plan.move_problem`) is a crocoddyl shooting problem of held
actuated accelerations, solved by mim-solvers' CSQP; the objective
(:mod:`powervalve.plan.objectives`) sets its horizon: minimum time is a search over it.
Every plan is run on the fine grid (:mod:`powervalve.plan.resimulation`), and is only
called feasible when that run keeps E_u ≤ E_umax and ends at the target at rest.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..model.system import UnderactuatedSystem
from ..model.uncertainty import ParameterBox, contained_box, perturbed_system
from .members import Members
from .move_problem import Limit, MoveProblem
from .objectives import Objective, objective_for
from .planner_tuning import ENERGY_MARGIN
from .result import Plan, Seed

#: An uncertainty box: a :class:`ParameterBox`, or its mapping ``{link: {parameter: (lo, hi)}}``.
Box = Mapping[str, Any] | ParameterBox


def plan_move(
    system: UnderactuatedSystem,
    q0: np.ndarray,
    v0: np.ndarray | None,
    target: Mapping[str, float | Sequence[float]] | np.ndarray,
    *,
    energy_limit: float,
    acceleration_limit: Limit | None,
    velocity_limit: Limit | None = None,
    horizon: float | None = None,
    sample_dt: float = 0.005,
    node_dt: float | None = None,
    substeps: int = 3,
    margin: float = ENERGY_MARGIN,
    max_horizon: float | None = None,
    objective: Objective | None = None,
    initial_guess: Plan | Seed | None = None,
    max_iterations: int | None = None,
    uncertainty: Box | None = None,
    judged_over: Box | None = None,
    checked_over: Box | None = None,
    parameters: Mapping[str, Mapping[str, float]] | None = None,
    verbose: bool = False,
) -> Plan:
    """Plan a move from (q0, v0) to ``target`` at rest, with E_u ≤ energy_limit throughout.

    Args:
        system: The mechanism.
        q0: The measured start configuration, shape (nq,).
        v0: The measured start velocity, shape (nv,) (None: at rest).
        target: ``{actuated joint: position}`` (others keep q0's), or a full q.
        energy_limit: E_umax [J].
        acceleration_limit: |a_j| bound [m/s², rad/s²]: a number, or one per actuated
            joint. Required for minimum time.
        velocity_limit: Optional |v_j| bound [m/s, rad/s], likewise.
        horizon: None for minimum time; else the move's duration [s] (rounded up to whole
            nodes).
        sample_dt: The valve's sampling period [s]; nodes are whole numbers of it.
        node_dt: Node spacing [s] (rounded to whole samples); default from the fastest
            swing period (see NODES_PER_PERIOD).
        substeps: RK4 substeps per sample of the fine-grid re-simulation.
        margin: Fraction of E_umax the nodes keep in reserve for the fine grid.
        max_horizon: Minimum time: the longest move the search tries [s] before it reports
            ``PlanStatus.INFEASIBLE`` (default: 20 times the limits' own lower bound, or 10
            of the slowest swing periods at the goal where that is longer; at most 120 s).
        objective: An :class:`~powervalve.plan.objectives.Objective` instead of
            ``horizon`` / ``max_horizon`` / ``max_iterations`` (which then go unused).
        initial_guess: A previous :class:`Plan`, or a :class:`~powervalve.plan.result.Seed`
            of accelerations, to start from (a warm start: its accelerations, stretched to
            the horizon tried), instead of a quintic.
        max_iterations: SQP iterations at most per solve (default: 100 for a fixed
            horizon, 30 for each horizon the minimum-time search tries).
        uncertainty: An uncertainty box (as for :class:`powervalve.PowerValve`): plan one
            motion that keeps E_u ≤ energy_limit on the system and on each of the box's
            vertex models, and ends each of them within ROBUST_RESIDUAL · E_umax of rest (a
            robust plan, :mod:`powervalve.plan.members`). None (default): the system alone.
        judged_over: An uncertainty box whose vertex models measure E_u for the bound, as
            the valve over that box measures it (each vertex's E_u at the plan's states,
            and over each sample, from them, under the vertex's own dynamics), instead of
            the plan's models: a plan on a model identified within the valve's box that
            the valve passes through. None (default): the plan's models (the box's vertex
            models with ``uncertainty``).
        checked_over: An uncertainty box whose vertex models the plan is also run on (on
            the fine grid) and checked on, without being planned for: the bound as judged,
            and the end within ROBUST_RESIDUAL · E_umax of rest. Such a plan certifies, as a
            robust plan does, any plant between its models that follows its actuated motion
            (the box a model was identified to). None (default): no other model.
        parameters: Plan on the system with these link parameters (``{link: {parameter:
            value}}``, as a point of the boxes; ``perturbed_system(system, parameters)``),
            the boxes' vertex models still the system's own. None (default): the system.
        verbose: Print the solver's iterations (mim-solvers' callbacks).

    Returns:
        Plan: The plan; ``plan.status`` says whether it is feasible, ``plan.problem`` and
            ``plan.solver`` are crocoddyl's problem and the solver that made it (its node
            datas share their C++ parts with the search's other tries: ``calc`` it
            before reading them).

    Raises:
        PlanError: A bad request: horizon ≤ 0, minimum time without an acceleration limit,
            a target with no stable rest posture.
        ConfigurationError: A non-positive limit or period, a bad joint name or shape.
    """
    t_start = time.perf_counter()
    goal = (
        objective if objective is not None else objective_for(horizon, max_horizon, max_iterations)
    )
    with system.equilibrium_kept():  # the iterates' E_u must not move the system's tracker
        problem = MoveProblem(system, q0, v0, target, energy_limit=energy_limit,
                              acceleration_limit=acceleration_limit, velocity_limit=velocity_limit,
                              sample_dt=sample_dt, node_dt=node_dt, substeps=substeps, margin=margin,
                              members=_members(system, uncertainty, judged_over, checked_over, parameters))  # fmt: skip
        goal.check(problem.acceleration_limit, goal.horizon)
        problem.seed, problem.verbose = initial_guess, bool(verbose)
        result = goal.solve(problem)
        return problem.to_plan(result, time.perf_counter() - t_start)


def _members(
    system: UnderactuatedSystem, uncertainty: Box | None, judged_over: Box | None,
    checked_over: Box | None, parameters: Mapping[str, Mapping[str, float]] | None,
) -> Members:  # fmt: skip
    """The plan's models (:meth:`Members.of`), on ``system`` at ``parameters``; the boxes
    it is planned robust or judged over must contain ``system``
    (:meth:`ParameterBox.check_contains`), the box it is checked on need not."""
    point = system if parameters is None else perturbed_system(system, parameters)
    robust, judges = (
        contained_box(uncertainty, system),
        contained_box(judged_over, system, "judged_over"),
    )
    return Members.of(point, robust, judges, _box(checked_over), system)


def _box(spec: Box | None) -> ParameterBox | None:
    return None if spec is None else ParameterBox.from_mapping(spec)
