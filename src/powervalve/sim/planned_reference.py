"""A reference that plans each move from the measured state (:class:`PlannedReference`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError, PlanError, check_count, check_positive
from ..model.identification import Identification, MotionRecord, identification
from ..model.joint_values import DEFAULT_KD, DEFAULT_KP, Gains, actuated_vector, resolve_targets
from ..model.system import UnderactuatedSystem
from ..model.uncertainty import ParameterBox, Parameters, contained_box
from ..plan.objectives import objective_for
from ..plan.planner import plan_move
from ..plan.replanning import extension, replan_move
from ..plan.result import Plan
from ..plan.tracking import PlanReference, plan_summary
from .references import BaseReference

#: Model-predictive replanning goes on after a plan's end while the measured E_u is above
#: this fraction of E_umax (the swing a plant that is not the model leaves).
REST_ENERGY = 1e-5
#: With ``identify``: the measured motion each identification fits [s].
IDENTIFY_SECONDS = 1.0
#: A plan on the identified model is checked, not planned, on the values the record cannot
#: rule out, so it ends near rest on them only where they are close: where an observed
#: range's interval is wider than this fraction of the box's, the plan is made as without
#: the interval. On the paper's crane, rope +20 %, the interval is 0.36 % of the box's rope
#: range without noise, 13 % with noise of 1e-5 on q and 1e-4 on v, where the checked plan
#: of move 2 took 4.25 s and the move settled in 5.8 s (robust over the box: 3.42 s).
IDENTIFIED_WIDTH = 0.1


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
        iterations: With ``replan``: model-predictive replanning
            (:mod:`powervalve.plan.replanning`). Every ``replan`` seconds while the motion
            is off its plan, and after the plan's end while the measured swing's E_u is
            above REST_ENERGY · E_umax (until the next move), the rest of the move is planned
            again to the move's end with at most this many SQP iterations, warm-started from
            the last replan shifted in time; a replan that does not converge keeps the last
            plan, and moves the end to ``extension`` from now. None (default): each replan
            is a whole new plan of the move.
        extension: [s] (default: two slowest swing periods at the move's goal, or the
            move's plan's duration where gravity holds no unactuated joint).
        identify: An uncertainty box (as for :class:`powervalve.PowerValve`): the box's
            model that best explains the last IDENTIFY_SECONDS of measured motion
            (:mod:`powervalve.model.identification`), fitted at each replan and at the end
            of each move's plan, and the values the record cannot tell from it (what the
            motion does not observe, such as a payload's mass, keeps its whole range). Each
            move's first plan, and each replan past a move's end, is made on that model,
            judged as the valve over the box (``uncertainty``, or else this box) measures
            E_u, and checked on those values where they are narrow (IDENTIFIED_WIDTH;
            ``plan_move(..., parameters=, judged_over=, checked_over=)``): it ends at rest
            on the plant the record identifies, and the valve passes it through there.
            Replans during a move are made on that model alone. :attr:`identified` holds
            each plan's model. None (default): the model.
        uncertainty: An uncertainty box: plan robust over it (``plan_move(...,
            uncertainty=box)``: one motion that keeps the bound on the model and on each of
            the box's vertex models and ends each within ROBUST_RESIDUAL of rest): every
            plan without ``identify``; with it, each move's first plan until a model has
            been identified or where the values it cannot rule out are wide, and where the
            plan on the identified model fails. On the crane with a 20 % longer rope,
            robust plans leave 3.9e-3 E_umax 5 s after move 2; planned on the identified
            model, 3.9e-9. None (default): plans on one model.
        certify_tolerance: How near its plan's state the measured one must be for the plan
            to certify its continuation [m or rad, m/s or rad/s] (default 1e-6, the same
            motion to round-off; :meth:`powervalve.PlanReference.certified_limit`). With
            noisy sensors, a few times their noise: above the tolerance the certificate
            ends, the valve's braking lookahead returns, and with ``replan`` the planner
            replans every period. On the crane (noise 1e-5 on q, 1e-4 on v per sample), the
            robust plan on a plant inside its box, with 1e-6: 312 CANNOT_HOLD samples, moves
            settled in 5.34 / 5.48 s; with 5e-4: none, 2.31 / 2.51 s.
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
        iterations: int | None = None,
        extension: float | None = None,
        identify: Mapping[str, Any] | ParameterBox | None = None,
        uncertainty: Mapping[str, Any] | ParameterBox | None = None,
        certify_tolerance: float | None = None,
        **options: Any,
    ) -> None:
        self.system = system
        self.uncertainty = contained_box(uncertainty, system)
        """The box robust plans hold the bound over (``uncertainty``)."""
        self.box = contained_box(identify, system, "identify")
        """With ``identify``: the box the plans' models are identified in."""
        self._record = MotionRecord(dt, round(IDENTIFY_SECONDS / dt))
        self._found: Identification | None = None  # the last identification
        self._identify_at = math.inf  # with identify: when the last move's plan ends
        self.identified: list[Parameters | None] = []
        """With ``identify``: the box point each plan in :attr:`plans` was made on (None: a
        robust plan over ``uncertainty``)."""
        self.replan = None if replan is None else check_positive("replan", replan, "s")
        self.iterations = check_count("iterations", iterations)
        if self.iterations is not None and replan is None:
            raise ConfigurationError("iterations goes with replan (the replanning period [s])",
                                     "iterations", iterations)  # fmt: skip
        self.extension = None if extension is None else check_positive("extension", extension, "s")
        self._moves = resolve_targets(system, targets, start)
        self._start = system.neutral() if start is None else np.array(start, dtype=float)
        self._options = dict(energy_limit=energy_limit, acceleration_limit=acceleration_limit,
                             velocity_limit=velocity_limit, horizon=horizon, sample_dt=dt, **options)  # fmt: skip
        objective_for(horizon).check(acceleration_limit, horizon)
        self.kp, self.kd = kp, kd
        self.certify_tolerance = (None if certify_tolerance is None else
                                  check_positive("certify_tolerance", certify_tolerance, "m, rad, m/s or rad/s"))  # fmt: skip
        self.plans: list[Plan] = []
        """The plans followed so far: one per move, and each replan."""
        self.failed_replans: list[Plan] = []
        """Replans that were not feasible (the last plan was kept)."""
        self.move_plans: list[Plan] = []
        """Each move's first plan (made when its target's time came)."""
        self._current: PlanReference | None = None
        self._hold = _Hold(system, self._start, kp, kd)
        self._dt = float(dt)
        self._moves_started = 0
        self._last_plan = -math.inf
        self._iterate: tuple[Plan, float] | None = None  # the last replan and its start
        self._end = math.inf  # when the current move is to end (model-predictive replanning)

    def observe(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Plan the next move when its time has come, from the measured (q, v); with
        ``replan``, plan the current move again from (q, v) when the motion has left its
        plan, at most every ``replan`` seconds (a replan that fails keeps the last plan)."""
        if self.box is not None:
            self._record.add(q, v)
            if t >= self._identify_at - 0.5 * self._dt:  # a move's plan has ended
                self._identify_at = math.inf
                self._identify()
        k = self._moves_started
        if k < len(self._moves) and t >= self._moves[k][0] - 0.5 * self._dt:
            self._moves_started += 1
            self._plan(t, q, v, k)
            return
        current = self._current
        if (self.replan is None or current is None or k == 0
                or t - self._last_plan < self.replan - 0.5 * self._dt
                or current.certified_limit(t, q, v) is not None):  # fmt: skip
            return
        if self.iterations is not None:
            if t < self._end or self._swinging(q, v):
                self._replan(t, q, v, k - 1, current, self.iterations)
        elif t - current.start_time < current.plan.duration:
            self._plan(t, q, v, k - 1, replanning=True)

    def _extension(self, plan: Plan) -> float:
        if self.extension is None:
            self.extension = extension(self.system, plan.goal, plan.duration)
        return self.extension

    def _swinging(self, q: np.ndarray, v: np.ndarray) -> bool:
        return self.system.energy(q, v) > REST_ENERGY * self._options["energy_limit"]

    def _replan(self, t: float, q: np.ndarray, v: np.ndarray, k: int, current: PlanReference,
                iterations: int) -> None:  # fmt: skip
        """One model-predictive replan of move k from (q, v) at t."""
        goal = self._moves[k][1]
        options = {key: x for key, x in self._options.items() if key != "horizon"}
        settling = self._end - t < current.plan.node_dt  # past the end: a new end
        if settling:
            self._end = t + self._extension(current.plan)
        # the solver's iterations carry on from the last replan's, converged or not
        base, start = self._iterate or (current.plan, current.start_time)
        basis = self._bases(first=False, settling=settling)[0]
        plan = replan_move(base, t - start, q, v, goal, horizon=self._end - t,
                           iterations=iterations, system=self.system, **basis.options, **options)  # fmt: skip
        self._last_plan = t
        self._iterate = (plan, t)
        if not plan.feasible:
            self.failed_replans.append(plan)
            self._end = t + self._extension(current.plan)
            return
        self._follow(plan, t, basis.parameters)

    def _bases(self, first: bool, settling: bool = False) -> list[_Basis]:
        """What to plan on, in order of preference (a move's first plan falls back to the
        next where one fails). With ``identify``: a move's first plan, and a replan past
        the move's end (``settling``), on the model identified (at the end of the last
        move's plan, or now), judged as the valve over the box measures E_u and checked on
        the values the record cannot tell from it, where it narrows what it observes to
        IDENTIFIED_WIDTH of the box (then robust over ``uncertainty``, or judged alone),
        else as a replan (a move's first plan robust over ``uncertainty``; judged alone
        while nothing is identified); a replan during the move, on the identified model
        alone (there the motion has left its plan, by the valve or by sensor noise, and a
        checked replan that fails moves the end out). Without ``identify``, or for a move's
        first plan with ``uncertainty`` until a model has been identified, robust over
        ``uncertainty`` (or the model alone)."""
        design = _Basis(None, {"uncertainty": self.uncertainty})
        if self.box is None or (self.uncertainty is not None and first and self._found is None):
            return [design]
        found = self._found if first and self._found is not None else self._identify()
        plain = _Basis(found.point, {"parameters": found.point})
        if not (first or settling):
            return [plain]
        judged = {"parameters": found.point, "judged_over": self.uncertainty or self.box}
        alone = _Basis(found.point, judged)
        if found.box != self.box and _narrow(found.box, self.box):
            checked = _Basis(found.point, {**judged, "checked_over": found.box})
            return [checked, design if self.uncertainty is not None else alone]
        if found.box == self.box:  # nothing identified yet
            return [alone]
        return [design if first and self.uncertainty is not None else plain]

    def _identify(self) -> Identification:
        """The model the record identifies (:attr:`_found`), from the last one's."""
        assert self.box is not None
        prior = self._found or Identification(self.box.center(), self.box)
        self._found = identification(self.system, self.box, self._record, prior.point, prior.box)
        return self._found

    def _follow(self, plan: Plan, t: float, parameters: Parameters | None) -> None:
        self.plans.append(plan)
        if self.box is not None:
            self.identified.append(parameters)
        self._current = plan.reference(t, self.kp, self.kd, self.certify_tolerance)

    def _plan(
        self, t: float, q: np.ndarray, v: np.ndarray, k: int, replanning: bool = False
    ) -> None:
        time, goal = self._moves[k]
        bases = self._bases(first=not replanning)
        for basis in bases if not replanning else bases[:1]:
            plan = plan_move(self.system, q, v, goal, **basis.options, **self._options)
            if plan.feasible:
                break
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
        self._follow(plan, t, basis.parameters)
        if not replanning:
            self.move_plans.append(plan)
        self._iterate = None
        self._end = self._identify_at = t + plan.duration

    def certified_limit(self, t: float, q: np.ndarray, v: np.ndarray) -> float | None:
        """See :meth:`PlanReference.certified_limit` (None before the first plan)."""
        return None if self._current is None else self._current.certified_limit(t, q, v)

    def certifies(self, models: tuple[UnderactuatedSystem, ...]) -> bool:
        """See :meth:`PlanReference.certifies` (the current plan's; False before the first)."""
        return self._current is not None and self._current.certifies(models)

    def acceleration(self, t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray:
        if self._current is None:
            return self._hold.acceleration(t, q_a, v_a)
        return self._current.acceleration(t, q_a, v_a)

    def plan_summary(self) -> dict[str, Any]:
        """``plan_time`` (total wall time [s]), ``plan_iterations`` and ``plan_status``
        (one per move planned so far), as :class:`powervalve.Trajectory` records them."""
        return plan_summary(self.plans)


def _narrow(found: ParameterBox, box: ParameterBox) -> bool:
    """Whether every range ``found`` narrows within ``box`` is at most IDENTIFIED_WIDTH of
    it (the ranges it leaves whole, such as an unobserved mass, aside)."""
    for link, p in box.names:
        lo, hi = box.ranges[link][p]
        a, b = found.ranges[link][p]
        if (a, b) != (lo, hi) and b - a > IDENTIFIED_WIDTH * (hi - lo):
            return False
    return True


class _Basis(NamedTuple):
    """What to plan on: the identified box point (None: the system), and what
    :func:`powervalve.plan_move` takes for it (``uncertainty``, or ``parameters``,
    ``judged_over`` and ``checked_over``)."""

    parameters: Parameters | None
    options: dict[str, Any]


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
