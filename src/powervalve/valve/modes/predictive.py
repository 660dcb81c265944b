"""Mode "predictive", the default valve (docs/design.md §4): the one-sample prediction and
the candidate search, with the braking guard on top where the potential couples q_a and
q_u."""

from __future__ import annotations

import math

import numpy as np

from ...model.linalg import norm
from ..admissible import Ball, Box, Region
from ..candidates import EXTRACTING, ISOLATING, REFERENCE, Candidate, Predict, first, search
from ..fold import FoldCheck
from ..guard import BrakingGuard
from ..kernel import HEUN, TAYLOR, Evaluator, Prediction, Response, State
from ..output import ValveOutput, ValveStatus
from ..robust_kernel import RobustEvaluator
from ..tuning import (
    FAR_FRACTION,
    HEUN_FRACTION,
    PREDICTION_TOLERANCE,
    ROUNDOFF_COUPLING,
    TARGET_MARGIN,
    UNRESOLVED_GAP,
)
from .base import ValveMode, ValveSettings


class PredictiveValve(ValveMode):
    """Mode "predictive", the default."""

    name = "predictive"
    order = 0
    options = frozenset(
        {"shed_time", "braking_lookahead", "acceleration_limit", "velocity_limit", "uncertainty"}
    )

    def __init__(self, ev: Evaluator, settings: ValveSettings) -> None:
        super().__init__(ev, settings)
        self.system = system = settings.system
        self.recovery_time, self.shed_time = settings.recovery_time, settings.shed_time
        # shed_time "auto": swing left at the limit where the equilibrium moves with q_a
        # would hold later moves back, so it is shed on the recovery time scale
        self.sheds_swing = settings.auto_shed and system.equilibrium_moves
        self.acceleration_limit = settings.acceleration_limit
        self.velocity_limit = settings.velocity_limit
        lookahead = settings.braking_lookahead
        if lookahead is None:
            # on where the potential couples q_a and q_u, and wherever the actuators have
            # limits: there the valve's choice can saturate, and a chain whose potential
            # separates can still run away through its velocity coupling
            lookahead = not ev.gravity_separates or self.acceleration_limit is not None
        members = ev.systems if isinstance(ev, RobustEvaluator) else None
        self.guard = (
            BrakingGuard(
                system,
                ev,
                self.energy_limit,
                self.dt,
                self.acceleration_limit,
                members,
                settings.rollout_budget,
            )  # fmt: skip
            if lookahead
            else None
        )

        # where E_u is measured from a moving equilibrium: no sample past a fold of it
        self.fold = (
            FoldCheck(system, ev, self.energy_limit, self.dt, self.acceleration_limit)
            if system.equilibrium_moves
            else None
        )

    @property
    def braking_lookahead(self) -> bool:
        return self.guard is not None

    def reset(self) -> None:
        if self.guard is not None:
            self.guard.reset()

    def step(
        self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, certified: bool = False
    ) -> ValveOutput:
        """The one-sample choice, checked by the braking guard; a certified step (the
        reference certifies what follows) needs neither the guard nor its braking reserve."""
        # a NaN or infinite q or a_ref (v is checked by PowerValve.filter): raise before numpy
        # warns, or before a NaN reaches the braking lookahead (x·x never warns)
        if not math.isfinite(float(a_ref.dot(a_ref)) + float(q.dot(q))):
            self.system.check_state(q, v)
            self.system.check_actuated(a_ref)
        st = self._ev.evaluate(q, v, a_ref)
        box = self._box(st)
        if certified:
            if self.guard is not None:
                self.guard.release()
            return self.one_sample(st, a_ref, box, braking_reserve=False, shedding=False)[0]
        out, flow = self.one_sample(st, a_ref, box)
        if self.guard is not None:
            # where the valve sheds by itself nearly every step is active: a reference it
            # only shaped (shed, or pulled into the box) and accepted is no busier than it
            shed_only = self.sheds_swing and out.active and out.beta == 1.0
            out = self.guard.check(st, a_ref, out, flow, box, shed_only)
        if self.fold is not None:
            out, stopped = self.fold.check(st, out)
            if stopped and self.guard is not None:  # not the step the guard certified
                self.guard.release()
        return out

    def _box(self, st: State) -> Box | None:
        """The admissible box of the step, with the actuators' limits (None without)."""
        if self.acceleration_limit is None:
            return None
        return Box.at(self.acceleration_limit, st.v[self.system.sa], self.dt, self.velocity_limit)

    def one_sample(self, st: State, a_ref: np.ndarray, box: Box | None, braking_reserve: bool = True,
                   shedding: bool = True) -> tuple[ValveOutput, float]:  # fmt: skip
        """The one-sample valve (docs/design.md §4) at the evaluated state, and the energy flow [W] of the
        prediction that decided an accepted reference (the braking guard's rough account).
        ``box``: the actuators' admissible box, if any. ``braking_reserve``: where U couples,
        count what P_g > 0 would still bring in while a brake follows (a certified step
        knows what follows instead). ``shedding``: the automatic shedding may act (not on a
        certified step: the plan accounts for its own swing)."""
        ev = self._ev
        E0, dt = st.E, self.dt
        P_max = (self.energy_limit - E0) / dt  # eq. (11), reported for comparison
        T = self.energy_limit * (1.0 - TARGET_MARGIN)
        P_user = st.P_ref
        a_user = a_ref
        sheds = shedding and self.sheds_swing
        a_ref, P_ref, shed, a_iso, response = self._shaped(st, a_ref, box, T, sheds)

        def accept(status: ValveStatus, peak: float) -> ValveOutput:  # the reference, shaped
            return ValveOutput(acceleration=a_ref.copy(), beta=1.0, power=P_ref, power_limit=P_max,
                               energy=E0, active=shed, reference_power=P_user, status=status,
                               predicted_peak=peak)  # fmt: skip

        brake = norm(a_ref) if braking_reserve and not ev.gravity_separates else 0.0
        a_u = ev.unactuated(st, a_ref)
        # Far below the limit: a bound from the sample's start state instead of a prediction
        if E0 < FAR_FRACTION * T:
            far, flow = ev.far_bound(st, a_ref, P_ref, dt, a_u, brake)
            if far <= FAR_FRACTION * T:
                return accept(ValveStatus.OK, far), flow
        taylor = ev.predict(st, a_ref, P_ref, dt, a_u, TAYLOR, brake)
        # Clearly inside: even an error of half the energy that flows over the sample (the
        # Taylor end state errs by O(dt²) in v) would keep E_u below the target.
        if taylor.f + HEUN_FRACTION * dt * taylor.flow <= T:
            return accept(_ok_or_recovering(E0, self.energy_limit), taylor.peak), taylor.flow
        if response is None:
            response = ev.response(st)  # the search predicts many candidates
        exact = ev.predict

        def predict(a: np.ndarray, P: float, dt: float) -> Prediction:  # near the limit: Heun
            return exact(st, a, P, dt, response, HEUN, brake)

        ref = predict(a_ref, P_ref, dt)
        # Taylor and Heun disagree by a good part of the limit: the sample is too long for
        # this motion, and the (next-order) error of the Heun prediction is not small either
        unresolved = abs(ref.f - taylor.f) > UNRESOLVED_GAP * self.energy_limit
        holding = ValveStatus.UNRESOLVED if unresolved else _ok_or_recovering(E0, self.energy_limit)
        if ref.f <= T:
            return accept(holding, ref.peak), ref.flow
        out = self._searched(
            predict, st, a_user, a_ref, P_ref, ref, a_iso, T, P_max, P_user, holding, box
        )
        return out, ref.flow

    def _shaped(
        self, st: State, a_ref: np.ndarray, box: Box | None, T: float, sheds: bool
    ) -> tuple[np.ndarray, float, bool, np.ndarray | None, Response | None]:
        """The reference pulled into the actuators' box, then damped where damping is
        injected (:meth:`_damped`; ``sheds``: the automatic shedding). Returns (a_ref, P_ref,
        changed, a_iso if computed, the state's eq. (7) map if computed)."""
        clipped = False
        if box is not None and not box.contains(a_ref):  # more than the actuators give
            a_ref = box.pull_in(a_ref)
            clipped = True
        if self.shed_time is None and st.E <= T and not sheds:  # no damping injection
            P_ref = st.P_ref if not clipped else float(st.w.dot(a_ref)) + st.b
            return a_ref, P_ref, clipped, None, None
        a_ref, P_ref, shed, a_iso, response = self._damped(st, a_ref, st.E, T, box, sheds)
        return a_ref, P_ref, shed or clipped, a_iso, response

    def _damped(
        self, st: State, a_ref: np.ndarray, E0: float, T: float, box: Box | None, sheds: bool
    ) -> tuple[np.ndarray, float, bool, np.ndarray | None, Response | None]:
        """Damping injection a_ref − κ w lowers P_u by κ |w|², κ = 1 / (τ tr(M_uu⁻¹ M_ua M_uaᵀ)),
        so that the scale does not depend on the masses; no frequency is needed. Above the
        limit it is how the valve comes down (τ = recovery_time); below it, only with the
        shedding option (τ = shed_time) or the automatic shedding (τ = recovery_time, in
        the ball as recovery). Returns (a_ref, P_ref, shed, a_iso if computed, the
        state's eq. (7) map if computed)."""
        ev = self._ev
        w, b = st.w, st.b
        P_ref = P_user = st.P_ref
        shed = False
        tau = self.shed_time
        if E0 > T or (tau is None and sheds):
            tau = self.recovery_time if tau is None else min(tau, self.recovery_time)
        a_iso: np.ndarray | None = None
        response: Response | None = None
        if tau is not None:
            response = ev.response(st)
            gain = float(np.sum(response.K * st.M_ua))
            ww = float(w.dot(w))
            if gain > 0.0 and ww > 0.0:
                kappa = 1.0 / (tau * gain)
                if box is not None:  # with limits: the box bounds the injection
                    a_ref = box.pull_in(a_ref - w * kappa)
                    P_ref = float(w.dot(a_ref)) + b
                    return a_ref, P_ref, P_ref != P_user, None, response
                if self.shed_time is None:
                    # recovery alone keeps to the ball max(|a_ref|, |a_iso|): the largest
                    # κ' ≤ κ with |a_ref − κ' w| ≤ R (the larger root of |a_ref − κ w| = R).
                    # The shedding option, which the user asks for, is not bounded so.
                    a_iso = ev.isolating(st)
                    R2 = max(float(a_ref.dot(a_ref)), float(a_iso.dot(a_iso)))
                    aw = float(a_ref.dot(w))
                    kappa = min(
                        kappa,
                        (aw + math.sqrt(max(aw * aw - ww * (float(a_ref.dot(a_ref)) - R2), 0.0)))
                        / ww,
                    )
                a_ref = a_ref - w * kappa
                P_ref = float(w.dot(a_ref)) + b
                shed = P_ref != P_user
        return a_ref, P_ref, shed, a_iso, response

    def _searched(self, predict: Predict, st: State, a_user: np.ndarray, a_ref: np.ndarray, P_ref: float,
                  ref: Prediction, a_iso: np.ndarray | None, T: float, P_max: float, P_user: float,
                  holding: ValveStatus, box: Box | None) -> ValveOutput:  # fmt: skip
        """The reference would break the bound: the candidate nearest it that fits (see
        :func:`~powervalve.valve.candidates.search`), else the lowest prediction, reported."""
        ev, dt, E0 = self._ev, self.dt, st.E
        w, b = st.w, st.b
        if a_iso is None:
            a_iso = ev.isolating(st)  # F_u = 0 (least squares, minimum norm)
        region: Region
        if box is not None:  # with limits: the box
            region = box
            a_iso = region.pull_in(a_iso)
        else:  # the ball (with the shedding option: that of the shed reference)
            region = Ball(max(norm(a_user), norm(a_ref), norm(a_iso)))
        R = region.radius
        P_iso = float(w.dot(a_iso)) + b
        iso = predict(a_iso, P_iso, dt)
        cands = [Candidate(ref.f, 1.0, a_ref, P_ref, ref.peak, REFERENCE),
                 Candidate(iso.f, 0.0, a_iso, P_iso, iso.peak, ISOLATING)]  # fmt: skip
        # Above the limit: never rise (the damping injection brings E_u down)
        target = T if E0 <= T else E0
        wn = norm(w)
        # needed only where neither the reference nor a_iso fits, and only where a_a can
        # move P_u at all (w is not round-off: M_ua can vanish while C_ua v_a pumps)
        if R * wn > ROUNDOFF_COUPLING * iso.flow and iso.f > target and ref.f > target:
            a_ext = region.lowest(w)  # the admissible point with the lowest P_u
            P_ext = float(w.dot(a_ext)) + b
            ext = predict(a_ext, P_ext, dt)
            cands.append(Candidate(ext.f, -1.0, a_ext, P_ext, ext.peak, EXTRACTING))
        found = search(predict, st, a_ref, cands, region, target, dt)
        if found is not None:
            return ValveOutput(acceleration=np.array(found.a, dtype=float), beta=found.beta,
                               power=found.P, power_limit=P_max, energy=E0, active=True,
                               reference_power=P_user, status=holding, predicted_peak=found.peak)  # fmt: skip
        # Nothing fits: the lowest prediction found, and say so.
        best = min(cands, key=first)
        status = holding if best.f <= T * (1.0 + PREDICTION_TOLERANCE) else ValveStatus.CANNOT_HOLD
        return ValveOutput(acceleration=np.array(best.a, dtype=float), beta=best.beta, power=best.P,
                           power_limit=P_max, energy=E0, active=True, reference_power=P_user,
                           status=status, predicted_peak=best.peak)  # fmt: skip


def _ok_or_recovering(E0: float, limit: float) -> ValveStatus:
    """The status of a step that holds the bound: RECOVERING when it started above E_umax
    (not above the target a margin below it, which the valve steers to while holding)."""
    return ValveStatus.RECOVERING if E0 > limit else ValveStatus.OK
