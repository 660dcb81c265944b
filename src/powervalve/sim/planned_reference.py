"""A reference that plans each move from the measured state (:class:`PlannedReference`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import PlanError
from ..model.joint_values import DEFAULT_KD, DEFAULT_KP, Gains, actuated_vector, resolve_targets
from ..model.system import UnderactuatedSystem
from ..plan.objectives import objective_for
from ..plan.planner import plan_move
from ..plan.result import Plan
from ..plan.tracking import PlanReference, plan_summary
from .references import BaseReference


class PlannedReference(BaseReference):
    """Plans each move from the state measured at its target's time, and follows it.

    :func:`powervalve.rollout` calls :meth:`observe` with the full state before each
    :meth:`acceleration`; outside it, call ``observe(t, q, v)`` yourself each sample.

    Args:
        system: The mechanism (the planner's model; the plant may differ).
        targets: ``[(time, {actuated joint: position}), ...]``, as for the PD reference.
        energy_limit: E_umax [J].
        acceleration_limit: As for :func:`powervalve.plan_move`.
        velocity_limit: As for :func:`powervalve.plan_move`.
        horizon: None for minimum time, else each move's duration [s].
        dt: The valve's sampling period [s].
        start: Configuration held before the first target.
        kp: Tracking gain on position [1/s²].
        kd: Tracking gain on velocity [1/s].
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
        velocity_limit: float | Mapping[str, float] | str | None = None,
        horizon: float | None = None,
        dt: float = 0.005,
        start: np.ndarray | None = None,
        kp: Gains = DEFAULT_KP,
        kd: Gains = DEFAULT_KD,
        replan: float | None = None,
        **options: Any,
    ) -> None:
        self.system = system
        self.replan = replan
        self._moves = resolve_targets(system, targets, start)
        self._start = system.neutral() if start is None else np.array(start, dtype=float)
        self._options = dict(energy_limit=energy_limit, acceleration_limit=acceleration_limit,
                             velocity_limit=velocity_limit, horizon=horizon, sample_dt=dt, **options)  # fmt: skip
        objective_for(horizon).check(acceleration_limit, horizon)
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

    def _plan(
        self, t: float, q: np.ndarray, v: np.ndarray, k: int, replanning: bool = False
    ) -> None:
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
        return plan_summary(self.plans)


class _Hold(BaseReference):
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
