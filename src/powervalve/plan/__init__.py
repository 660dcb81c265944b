"""The move planner: minimum-time or fixed-horizon moves to a target at rest under the
energy bound and the actuators' limits (crocoddyl + mim-solvers' constrained SQP; the
``[plan]`` extra).

    plan = pv.plan_move(system, q0, v0, {"slew": 0.44, "trolley": 0.5},
                        energy_limit=0.025, acceleration_limit={"slew": 0.873, "trolley": 0.8})
    trajectory = pv.rollout(valve, plan.reference(), q0, duration=5.0)

It owns one move's optimal control problem and its solution. Along the data flow:
:mod:`~powervalve.plan.planner` (:func:`plan_move`), :mod:`~powervalve.plan.objectives`
(what a plan optimises: :class:`~powervalve.plan.objectives.Objective`, minimum time and
fixed horizon), :mod:`~powervalve.plan.move_problem` (one move's problem, solved for a node
count), :mod:`~powervalve.plan.solver` (CSQP's settings, and where a stopped solve goes
on), :mod:`~powervalve.plan.members` (the models a plan holds the bound on: one, or a
robust plan's box), :mod:`~powervalve.plan.held_node` (a running node: its dynamics in
crocoddyl's C++, its rows), :mod:`~powervalve.plan.action_models` (the terminal nodes, the
energy's gradient), :mod:`~powervalve.plan.initial_guess` (where a solve starts),
:mod:`~powervalve.plan.goal` (the rest posture a move ends in),
:mod:`~powervalve.plan.resimulation` (the fine-grid run that decides feasibility),
:mod:`~powervalve.plan.result` (:class:`Plan`), :mod:`~powervalve.plan.tracking` (a plan
as a reference), :mod:`~powervalve.plan.replanning` (the rest of a move planned again from
a measured state, warm-started: model-predictive control) and
:mod:`~powervalve.plan.planner_tuning`. It depends on :mod:`powervalve.model`
only. crocoddyl is imported on first use of a name that needs it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .move_problem import MoveProblem
    from .objectives import FixedHorizon, MinimumTime, Objective
    from .planner import plan_move
    from .result import Plan, PlanStatus
    from .tracking import PlanReference

_HOMES = {
    "FixedHorizon": "objectives", "MinimumTime": "objectives", "MoveProblem": "move_problem",
    "Objective": "objectives", "Plan": "result", "PlanReference": "tracking",
    "PlanStatus": "result", "plan_move": "planner",
}  # fmt: skip


def __getattr__(name: str) -> object:
    if name in _HOMES:
        return getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["FixedHorizon", "MinimumTime", "MoveProblem", "Objective", "Plan", "PlanReference",
           "PlanStatus", "plan_move"]  # fmt: skip
