"""Planned references: a plan as a reference, and a reference that plans each move.

Both sit in :func:`powervalve.rollout` under the valve like any other reference. The
valve stays the online guard: on the model a plan keeps E_u below E_umax and the valve
passes it through; on a plant that differs from the model, the valve holds the bound.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..exceptions import PlanError
from ..references import Gains, actuated_vector, resolve_targets
from ..system import UnderactuatedSystem

if TYPE_CHECKING:
    from .planner import Plan

#: A plan certifies its continuation while the measured state is within this of the
#: plan's [m or rad, m/s or rad/s]: the same motion, to round-off and a little more.
CERTIFY_TOLERANCE = 1e-6


class PlanReference:
    """A plan from ``start_time`` on: its acceleration per valve sample, plus tracking of
    its sampled states (zero on the model), then the goal at rest (PD with the same
    gains); before ``start_time``, the plan's start at rest.

        a_a(t) = a_plan(t) + kp (q_plan(t) − q_a) + kd (v_plan(t) − v_a)
    """

    def __init__(self, plan: Plan, start_time: float = 0.0, kp: Gains = 2.0, kd: Gains = 2.5) -> None:
        s = plan.system
        self.plan = plan
        self.system = s
        self.start_time = float(start_time)
        self.kp = actuated_vector(s, kp, "kp")
        self.kd = actuated_vector(s, kd, "kd")
        tr = plan.resimulated
        self._a = plan.sampled_acceleration()
        self._q, self._v = tr.q, tr.v  # at the samples, as the valve will see them
        self._dt = plan.sample_dt
        self._full = plan.goal.copy()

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

    def certified_limit(self, t: float, q: np.ndarray, v: np.ndarray) -> float | None:
        """The E_umax the rest of the plan keeps to [J], while (q, v) at t is still the
        plan's state at t (within CERTIFY_TOLERANCE): the planner re-simulated it on the
        fine grid from there to rest. None once the motion has left the plan (the valve
        changed the reference, or the plant is not the planner's model), and after it."""
        k = int(round((t - self.start_time) / self._dt))
        if not 0 <= k < self._a.shape[0]:
            return None
        dq = pin.difference(self.system.model, self._q[k], q)
        if float(np.max(np.abs(dq))) > CERTIFY_TOLERANCE or float(np.max(np.abs(v - self._v[k]))) > CERTIFY_TOLERANCE:
            return None
        return self.plan.energy_limit

    def plan_summary(self) -> dict[str, Any]:
        """As :meth:`PlannedReference.plan_summary`, for this one plan."""
        return _summary([self.plan])


class PlannedReference:
    """Plans each move from the state measured at its target's time, and follows it.

    :func:`powervalve.rollout` calls :meth:`observe` with the full state before each
    :meth:`acceleration`; outside it, call ``observe(t, q, v)`` yourself each sample.

    Args:
        system: The mechanism (the planner's model; the plant may differ).
        targets: ``[(time, {actuated joint: position}), ...]``, as for the PD reference.
        energy_limit: E_umax [J].
        acceleration_limit, velocity_limit: As for :func:`powervalve.plan_move`.
        horizon: None for minimum time, else each move's duration [s].
        dt: The valve's sampling period [s].
        start: Configuration held before the first target.
        kp, kd: Tracking gains [1/s²], [1/s].
        replan: Plan the current move again from the measured state when the motion has
            left its plan (a plant that is not the model), at most every this many
            seconds; None (default): never.
        **options: Passed on to :func:`powervalve.plan_move` (``node_dt``, ``margin``, …).

    Raises (from :meth:`observe`):
        PlanError: A move could not be planned (its message names the move and why).
    """

    def __init__(
        self,
        system: UnderactuatedSystem,
        targets: Sequence[tuple[float, Mapping[str, float | Sequence[float]]]],
        *,
        energy_limit: float,
        acceleration_limit: float | Mapping[str, float] | None,
        velocity_limit: float | Mapping[str, float] | None = None,
        horizon: float | None = None,
        dt: float = 0.005,
        start: np.ndarray | None = None,
        kp: Gains = 2.0,
        kd: Gains = 2.5,
        replan: float | None = None,
        **options: Any,
    ) -> None:
        self.system = system
        self.replan = replan
        self._moves = resolve_targets(system, targets, start)
        self._start = system.neutral() if start is None else np.array(start, dtype=float)
        self._options = dict(energy_limit=energy_limit, acceleration_limit=acceleration_limit,
                             velocity_limit=velocity_limit, horizon=horizon, sample_dt=dt, **options)  # fmt: skip
        if horizon is None and acceleration_limit is None:
            raise PlanError("a minimum-time plan needs an acceleration limit ([limits] acceleration)")
        self.kp, self.kd = kp, kd
        self.plans: list[Plan] = []
        """The plans followed so far: one per move, and each replan."""
        self.failed_replans: list[Plan] = []
        """Replans that were not feasible (the last plan was kept)."""
        self._current: PlanReference | None = None
        self._hold = _Hold(system, self._start, kp, kd)
        self._dt = float(dt)
        self._moves_started = 0
        self._last_plan = -math.inf

    def observe(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Plan the next move when its time has come, from the measured (q, v); with
        ``replan``, plan the current move again from (q, v) when the motion has left its
        plan, at most every ``replan`` seconds (a replan that fails keeps the last plan)."""
        k = self._moves_started
        if k < len(self._moves) and t >= self._moves[k][0] - 0.5 * self._dt:
            self._moves_started += 1
            self._plan(t, q, v, k)
            return
        current = self._current
        if (self.replan is not None and current is not None and k > 0
                and t - self._last_plan >= self.replan - 0.5 * self._dt
                and t - current.start_time < current.plan.duration
                and current.certified_limit(t, q, v) is None):  # fmt: skip
            self._plan(t, q, v, k - 1, replanning=True)

    def _plan(self, t: float, q: np.ndarray, v: np.ndarray, k: int, replanning: bool = False) -> None:
        from .planner import plan_move

        time, goal = self._moves[k]
        plan = plan_move(self.system, q, v, goal, **self._options)
        self._last_plan = t
        if not plan.feasible and replanning:
            self.failed_replans.append(plan)
            return
        if not plan.feasible:
            raise PlanError(
                f"move {k + 1} (at t = {time:g} s) could not be planned: {plan.status.value} "
                f"after {plan.iterations} iterations in {plan.solve_time:.2f} s",
                plan.status,
            )
        self.plans.append(plan)
        self._current = plan.reference(t, self.kp, self.kd)

    def certified_limit(self, t: float, q: np.ndarray, v: np.ndarray) -> float | None:
        """See :meth:`PlanReference.certified_limit` (None before the first plan)."""
        return None if self._current is None else self._current.certified_limit(t, q, v)

    def acceleration(self, t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray:
        if self._current is None:
            return self._hold.acceleration(t, q_a, v_a)
        return self._current.acceleration(t, q_a, v_a)

    def plan_summary(self) -> dict[str, Any]:
        """``plan_time`` (total wall time [s]), ``plan_iterations`` and ``plan_status``
        (one per move planned so far), as :class:`powervalve.Trajectory` records them."""
        return _summary(self.plans)


def _summary(plans: Sequence[Plan]) -> dict[str, Any]:
    return {
        "plan_time": float(sum(p.solve_time for p in plans)),
        "plan_iterations": int(sum(p.iterations for p in plans)),
        "plan_status": [p.status.value for p in plans],
    }


class _Hold:
    """PD to a fixed configuration at rest."""

    def __init__(self, system: UnderactuatedSystem, q: np.ndarray, kp: Gains, kd: Gains) -> None:
        self.system, self.q = system, q
        self.kp = actuated_vector(system, kp, "kp")
        self.kd = actuated_vector(system, kd, "kd")
        self._full = q.copy()

    def acceleration(self, t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray:
        s = self.system
        self._full[s.sqa] = q_a
        return -self.kp * pin.difference(s.model, self.q, self._full)[s.sa] - self.kd * v_a
