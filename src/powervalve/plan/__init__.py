"""The move planner: minimum-time or fixed-horizon moves to a target at rest under the
energy bound and the actuators' limits (crocoddyl + mim-solvers' constrained SQP).

    plan = pv.plan_move(system, q0, v0, {"slew": 0.44, "trolley": 0.5},
                        energy_limit=0.025, acceleration_limit={"slew": 0.873, "trolley": 0.8})
    trajectory = pv.rollout(valve, plan.reference(), q0)

Modules: :mod:`~powervalve.plan.model` (the crocoddyl action models and their
derivatives), :mod:`~powervalve.plan.equilibrium` (the rest posture a move ends in),
:mod:`~powervalve.plan.problem` (one move's problem, solved for a node count, checked on
the fine grid), :mod:`~powervalve.plan.search` (minimum time), :mod:`~powervalve.plan.planner`
(:func:`plan_move`), :mod:`~powervalve.plan.reference` (a plan as a reference),
:mod:`~powervalve.plan.planned` (a reference that plans each move),
:mod:`~powervalve.plan.result` and :mod:`~powervalve.plan.tuning`.
"""

from .planned import PlannedReference
from .planner import plan_move
from .problem import MoveProblem
from .reference import PlanReference
from .result import Plan, PlanStatus

__all__ = ["MoveProblem", "Plan", "PlanReference", "PlanStatus", "PlannedReference", "plan_move"]
