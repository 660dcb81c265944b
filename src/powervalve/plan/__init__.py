"""The move planner: minimum-time or fixed-horizon moves to a target at rest under the
energy bound and the actuators' limits (crocoddyl + mim-solvers' constrained SQP).

    plan = pv.plan_move(system, q0, v0, {"slew": 0.44, "trolley": 0.5},
                        energy_limit=0.025, acceleration_limit={"slew": 0.873, "trolley": 0.8})
    trajectory = pv.rollout(system, valve, plan.reference(), q0)
"""

from .planner import MoveProblem, Plan, PlanStatus, plan_move
from .reference import PlannedReference, PlanReference

__all__ = ["MoveProblem", "Plan", "PlanReference", "PlanStatus", "PlannedReference", "plan_move"]
