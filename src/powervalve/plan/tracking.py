"""A plan as a reference (:class:`PlanReference`), for :func:`powervalve.rollout` under
the valve like any other reference. The valve stays the online guard: on the model a plan
keeps E_u below E_umax and the valve passes it through; on a plant that differs from the
model, the valve holds the bound.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..exceptions import check_positive
from ..model.joint_values import DEFAULT_KD, DEFAULT_KP, Gains, actuated_vector

if TYPE_CHECKING:
    from ..model.system import UnderactuatedSystem
    from .result import Plan

#: A plan certifies its continuation while the measured state is within this of the
#: plan's [m or rad, m/s or rad/s]: the same motion, to round-off and a little more (the
#: default of ``certify_tolerance``; with noisy sensors, a few times their noise).
CERTIFY_TOLERANCE = 1e-6


class PlanReference:
    """A plan from ``start_time`` on: its acceleration per valve sample, plus tracking of
    its sampled states (zero on the model), then the goal at rest (PD with the same
    gains); before ``start_time``, the plan's start at rest.

        a_a(t) = a_plan(t) + kp (q_plan(t) − q_a) + kd (v_plan(t) − v_a)
    """

    def __init__(
        self, plan: Plan, start_time: float = 0.0, kp: Gains = DEFAULT_KP, kd: Gains = DEFAULT_KD,
        certify_tolerance: float = CERTIFY_TOLERANCE,
    ) -> None:  # fmt: skip
        s = plan.system
        self.certify_tolerance = check_positive(
            "certify_tolerance", certify_tolerance, "m, rad, m/s or rad/s"
        )
        self.plan = plan
        self.system = s
        self.start_time = float(start_time)
        self.kp = actuated_vector(s, kp, "kp")
        self.kd = actuated_vector(s, kd, "kd")
        tr = plan.resimulated
        self._a = plan.sampled_acceleration()
        self._q, self._v = tr.q, tr.v  # at the samples, as the valve will see them
        # a robust plan certifies any plant of its box that follows its actuated motion
        self._robust = bool(plan.member_runs)
        self._dt = plan.sample_dt
        self._full = plan.goal.copy()
        self._certifies: tuple[tuple[UnderactuatedSystem, ...] | None, bool] = (None, False)

    def acceleration(self, t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray:
        s = self.system
        k = int(round((t - self.start_time) / self._dt))
        K = self._a.shape[0]
        if k < 0:
            q_ref, v_ref, a_ff = self._q[0], self._v[0] * 0.0, 0.0
        elif k < K:
            q_ref, v_ref, a_ff = self._q[k], self._v[k], self._a[k]
        else:
            q_ref, v_ref, a_ff = self.plan.goal, np.zeros(s.nv), 0.0
        full = self._full
        full[s.sqa] = q_a
        err = pin.difference(s.model, q_ref, full)[s.sa]  # q_a − q_plan
        return a_ff - self.kp * err - self.kd * (v_a - v_ref[s.sa])

    def observe(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Nothing to observe: the plan is fixed (see :class:`powervalve.Reference`)."""

    def certified_limit(self, t: float, q: np.ndarray, v: np.ndarray) -> float | None:
        """The E_umax the rest of the plan keeps to [J], while (q, v) at t is still the
        plan's state at t (within ``certify_tolerance``): the planner re-simulated it on the
        fine grid from there to rest. None once the motion has left the plan (the valve
        changed the reference, or the plant is not the planner's model), and after it.

        A robust plan (made over an uncertainty box) compares the actuated part only: it was
        planned for every motion of the box's models at once, so it certifies any plant of
        the box while the actuated joints follow it. The valve then waives the braking
        lookahead, not the bound: its one-sample check still holds E_u at every step
        (docs/planner.md, "Robust plans", measures plants between the box's models)."""
        k = int(round((t - self.start_time) / self._dt))
        if not 0 <= k < self._a.shape[0]:
            return None
        s = self.system
        dq = pin.difference(s.model, self._q[k], q)
        dv = v - self._v[k]
        if self._robust:
            dq, dv = dq[s.sa], dv[s.sa]
        if (
            float(np.max(np.abs(dq))) > self.certify_tolerance
            or float(np.max(np.abs(dv))) > self.certify_tolerance
        ):
            return None
        return self.plan.energy_limit

    def certifies(self, models: tuple[UnderactuatedSystem, ...]) -> bool:
        """Whether the plan's certificate holds for a valve that bounds the E_u of each of
        ``models``: each measures E_u as the plan's system or one of its judges does
        (:meth:`UnderactuatedSystem.same_energy`; checked once per tuple of models)."""
        if models is not self._certifies[0]:
            covered = (self.system, *self.plan.judges)
            ok = all(any(c.same_energy(m) for c in covered) for m in models)
            self._certifies = (models, ok)
        return self._certifies[1]

    def plan_summary(self) -> dict[str, Any]:
        """As :meth:`PlannedReference.plan_summary`, for this one plan."""
        return plan_summary([self.plan])


def plan_summary(plans: Sequence[Plan]) -> dict[str, Any]:
    """What :class:`powervalve.Trajectory` records of planned runs."""
    return {
        "plan_time": float(sum(p.solve_time for p in plans)),
        "plan_iterations": int(sum(p.iterations for p in plans)),
        "plan_status": [p.status.value for p in plans],
    }
