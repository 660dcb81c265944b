"""The power valve: an online filter of actuated reference accelerations that keeps the
unactuated mechanical energy E_u at or below E_umax.

Modes
-----
``"predictive"`` (default)
    The library's valve. It predicts E_u over the coming sample (trapezoid rule on P_u at
    the sample and at a predicted end state: a Taylor step far from the limit, a Heun step
    near it; so the bound holds between samples, not only at them) and, when the
    reference would break the bound, takes in order:
    the largest β ∈ [0, 1] toward the isolating acceleration a_iso (F_u = 0, damped least
    squares); energy extraction toward the point of the ball with the lowest P_u; a
    Gauss-Newton projection of the reference onto the predicted-safe set. Every candidate
    lies in the ball of radius max(‖a_ref‖, ‖a_iso‖), on any chain (M_ua singular or not
    square). Above E_umax it never lets E_u rise, and damping injection on the time scale
    recovery_time brings it down. Where the potential couples q_a and q_u, a braking
    lookahead (:mod:`powervalve.braking`) also checks that braking the actuated joints to
    rest after the sample would keep the bound, and blends toward that brake where it
    would not. Where nothing fits it applies the lowest prediction and reports
    ``ValveStatus.CANNOT_HOLD``; where the motion is too fast for the sampling period to
    predict, ``ValveStatus.UNRESOLVED``. Known limits: README.
``"paper"``
    Eqs. (10)–(11) exactly as published. Needs a square M_ua; where M_ua is singular it
    falls back to the minimum-norm least-squares solution and reports
    ``ValveStatus.SINGULAR_COUPLING``; where P_u → 0 makes β unbounded it clips |β| at
    1e6 and reports ``ValveStatus.UNBOUNDED_BETA``.
``"none"``
    Passes the reference through, and still reports E_u and P_u.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .braking import HORIZON, BrakingLookahead, brake
from .exceptions import ConfigurationError, NonFiniteError, ValveModeError
from .linalg import negated_solver, solve
from .system import UnderactuatedSystem, coupling_scale, isolating_solution

_WORLD = pin.Convention.WORLD
DEFAULT_MODE = "predictive"
#: Relative tolerance of the valve's one-sample energy prediction: a best effort predicted
#: within it of E_umax is reported as holding the bound (the test bound is 1e-3 too).
PREDICTION_TOLERANCE = 1e-3
#: Mode "predictive" aims at E_umax (1 − TARGET_MARGIN), so that what the prediction misses
#: over a run of samples spent at the limit stays inside the bound.
TARGET_MARGIN = 5e-4
#: Safety margin of the prediction: it adds PREDICTION_MARGIN · dt · |P_u(dt) − P_u(0)|,
#: which bounds the O(dt³) error of the trapezoid rule where P_u varies within a sample.
PREDICTION_MARGIN = 0.05
#: Mode "predictive" accepts the reference on the cheap (Taylor) prediction only when the
#: predicted energy plus this fraction of the energy that flows over the sample stays
#: below the target; otherwise the step predicts from the Heun end state.
HEUN_FRACTION = 0.5
#: Mode "predictive" reports UNRESOLVED where the Taylor and Heun predictions of the
#: reference's sample differ by more than this fraction of E_umax (on the battery they
#: differ by at most 6e-5).
UNRESOLVED_GAP = 0.01
#: Where U couples q_a and q_u, the prediction also counts the energy that P_g > 0 would
#: still bring in while the actuated joints brake to rest at the reference's acceleration:
#: ½ P_g · min(|v_a| / |a_ref|, braking.HORIZON) (P_g falls linearly to zero as v_a does).
#: P_g depends on a_a only through v_a, so without this reserve the one-sample valve notices
#: too late (random chains: 32 % of the active runs on such chains exceeded without it,
#: 25 % with it). The braking lookahead, on by default there, does the rest.
BRAKING_RESERVE = 0.5
#: Relative error of the prediction in the energy that flows over a sample: it adds
#: FLOW_MARGIN · dt · (|P_u| + |P_g| at both ends, the kinetic part P_u − P_g apart), as the
#: Heun end state errs by a few 1e-4 of it on stiff chains, where one sample moves E_u by
#: several times E_umax.
FLOW_MARGIN = 1e-3
#: Where U couples q_a and q_u, the braking lookahead brakes at this fraction of |a_ref|
#: (of |a_iso| where a_ref = 0), so that the ball can shrink a little between samples and
#: still hold the brake; where that brake fails it tries the whole ball.
BRAKE_FRACTION = 0.8
#: ... and keeps that radius while its check comes within this fraction of E_umax (or of
#: the check's rise above E_u, when larger) of the target.
ENGAGED_FRACTION = 0.1
#: The braking lookahead is skipped where this many times a rough account of the energy
#: the brake could bring in (see _braking_guard) stays below the target.
STATIC_SAFETY = 10.0
#: Regula-falsi steps between the brake and the one-sample choice.
BRAKE_ITERATIONS = 3
#: ... aiming this fraction of the brake's headroom below the target.
BRAKE_SLACK = 0.1
#: ValveOutput.beta of the pure brake (a blend toward the one-sample choice lies between).
BRAKE_BETA = -2.0
#: Mode "predictive" skips the end-state prediction where E_u plus FAR_SAFETY times a bound
#: on the energy that can flow over the sample (|P_u| ≤ |v_u| |M_ua a + C_ua v_a| + |P_g|,
#: with v_u and P_g to first order in dt) stays below FAR_FRACTION of the target.
FAR_SAFETY = 4.0
FAR_FRACTION = 0.5
MODES = ("predictive", "paper", "none")


class ValveStatus(enum.IntEnum):
    """What the valve could do at a step."""

    OK = 0
    """The bound is expected to hold over the coming sample."""
    RECOVERING = 1
    """E_u started above E_umax; the valve holds E_u from rising while it comes down."""
    CANNOT_HOLD = 2
    """No admissible acceleration keeps E_u within the bound over this sample (or, with the
    braking lookahead, over the brake to rest that would follow it); the valve applied the
    one with the lowest predicted energy."""
    SINGULAR_COUPLING = 3
    """Mode "paper": M_ua is singular here, so eq. (10) used the least-squares inverse."""
    UNBOUNDED_BETA = 4
    """Mode "paper": P_u → 0 made eq. (10)'s beta unbounded; it was clipped to ±1e6."""
    UNRESOLVED = 5
    """Mode "predictive": the motion is too fast for the sampling period (the Taylor and Heun
    predictions of the sample disagree by more than 1 % of E_umax), so the one-sample
    prediction cannot be trusted and the bound may not hold."""

    @property
    def reason(self) -> str:
        return _REASONS[self]


_REASONS = {
    ValveStatus.OK: "",
    ValveStatus.RECOVERING: "E_u is above E_umax; bringing it down",
    ValveStatus.CANNOT_HOLD: "no admissible acceleration keeps E_u within E_umax over this sample",
    ValveStatus.SINGULAR_COUPLING: "M_ua is singular; eq. (10) used its least-squares inverse",
    ValveStatus.UNBOUNDED_BETA: "P_u -> 0 made eq. (10)'s beta unbounded; clipped to +-1e6",
    ValveStatus.UNRESOLVED: "the motion is too fast for the sampling period; the one-sample prediction is unreliable",
}

#: Mode "paper": |beta| is clipped here, so that eq. (10) stays finite as P_u → 0.
PAPER_BETA_CLIP = 1e6


class ValveOutput(NamedTuple):
    """The result of one valve step (an immutable, typed NamedTuple: cheap to build).

    Attributes:
        acceleration: Planned actuated acceleration a_a* (order of ``system.actuated``)
            [m/s² or rad/s²].
        beta: The valve's β. Mode "paper": eq. (10). Mode "predictive": the position on the
            path reference (1) → isolating (0) → extracting (−1); −2 is the braking
            lookahead's brake, and values between −2 and the one-sample β blend toward it.
        power: P_u = dE_u/dt after the valve, at the sample [W].
        power_limit: P_umax = (E_umax − E_u(k)) / T_s, eq. (11) [W].
        energy: E_u(k) at the sample [J].
        active: The valve changed the reference.
        reference_power: P_u the reference would have given [W].
        status: Whether the bound could be held; see :class:`ValveStatus`.
        predicted_peak: Mode "predictive": the predicted largest E_u over the coming sample
            [J] (far below the limit, a cheaper upper bound of it); NaN for other modes.
    """

    acceleration: np.ndarray
    beta: float
    power: float
    power_limit: float
    energy: float
    active: bool
    reference_power: float
    status: ValveStatus = ValveStatus.OK
    predicted_peak: float = math.nan

    @property
    def holds(self) -> bool:
        """True unless the valve reported that it could not hold the bound, or could not
        predict whether it holds (CANNOT_HOLD, UNRESOLVED)."""
        return self.status is not ValveStatus.CANNOT_HOLD and self.status is not ValveStatus.UNRESOLVED

    @property
    def reason(self) -> str:
        """Why the bound may not hold at this step (empty when it holds)."""
        return self.status.reason


class PowerValve:
    """The power valve, built once per system, limit and sampling period.

    Args:
        system: The underactuated system.
        energy_limit: E_umax [J], > 0.
        dt: Sampling period T_s [s], > 0.
        mode: ``"predictive"`` (default), ``"paper"`` or ``"none"``; see the module doc.
        recovery_time: Mode "predictive", above E_umax: the time scale [s] of the damping
            injection that brings E_u down (it never lets E_u rise on the way).
        shed_time: Mode "predictive": also shed unactuated energy, on this time scale [s],
            by damping injection added to the reference (None, the default: off).
        braking_lookahead: Mode "predictive": check each step against a brake of the
            actuated joints to rest (:mod:`powervalve.braking`). None (the default): on
            where the potential couples q_a and q_u, the chains that need it. Off saves its
            cost (about 1–2 ms on an active step of a 6-joint arm) and loses the bound there.

    Raises:
        ConfigurationError: energy_limit or dt is not a positive finite number.
        ValveModeError: Unknown mode, or mode "paper" on a system whose M_ua is not square.
    """

    def __init__(
        self,
        system: UnderactuatedSystem,
        energy_limit: float,
        dt: float,
        mode: str | None = None,
        *,
        recovery_time: float = 1.0,
        shed_time: float | None = None,
        braking_lookahead: bool | None = None,
    ) -> None:
        self.system = system
        self.energy_limit = _positive("energy_limit", energy_limit, "J")
        self.dt = _positive("dt", dt, "s")
        self.recovery_time = _positive("recovery_time", recovery_time, "s")
        self.shed_time = None if shed_time is None else _positive("shed_time", shed_time, "s")
        if shed_time is not None and mode not in (None, "predictive"):
            raise ValveModeError("shed_time works with mode 'predictive' only", "shed_time", shed_time)
        mode = DEFAULT_MODE if mode is None else mode
        if mode not in MODES:
            from .exceptions import did_you_mean

            raise ValveModeError(
                f"unknown valve mode '{mode}'{did_you_mean(str(mode), MODES)}; "
                f"modes are: {', '.join(MODES)}",
                "mode",
                mode,
            )
        if mode == "paper" and system.n_u != system.n_a:
            raise ValveModeError(
                "mode 'paper' needs a square M_ua, because eq. (10) inverts it; this system "
                f"has M_ua of shape ({system.n_u}, {system.n_a}) ({system.n_u} unactuated × "
                f"{system.n_a} actuated coordinates). Use the default mode 'predictive'.",
                "mode",
                mode,
            )
        self.mode: str = mode
        self._ev = _Evaluator(system)
        self._shape_q, self._shape_v, self._shape_a = (system.nq,), (system.nv,), (system.n_a,)
        if braking_lookahead is None:
            braking_lookahead = mode == "predictive" and not self._ev.gravity_separates
        elif braking_lookahead and mode != "predictive":
            raise ValveModeError("braking_lookahead works with mode 'predictive' only", "braking_lookahead", braking_lookahead)
        self._lookahead = BrakingLookahead(system, self.dt) if braking_lookahead else None
        self._brake_radius: float | None = None
        self._gate = _LookaheadGate()
        self._step = {"predictive": self._predictive, "paper": self._paper, "none": self._none}[mode]

    def __repr__(self) -> str:
        return (
            f"PowerValve(mode={self.mode!r}, energy_limit={self.energy_limit}, dt={self.dt}, "
            f"system={self.system!r})"
        )

    def filter(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, *, certified: bool = False) -> ValveOutput:
        """Filter the reference actuated acceleration at state (q, v).

        Args:
            q: Configuration, shape (nq,).
            v: Velocity, shape (nv,).
            a_ref: Reference accelerations of the actuated joints, shape (n_a,), in the
                order of ``system.actuated`` [m/s² or rad/s²].
            certified: The reference certifies that following it from (q, v) keeps
                E_u ≤ E_umax to rest (a plan whose states the motion still follows: see
                :meth:`powervalve.PlanReference.certified_limit`). Mode "predictive" then
                skips the braking lookahead, whose brake is only a fallback for references
                that cannot say so; the one-sample prediction still guards the step.

        Raises:
            ShapeError, NonFiniteError: Bad input (never for a state the valve cannot
                handle: that is reported in the output's ``status``).
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        a_ref = np.asarray(a_ref, dtype=float)
        if q.shape != self._shape_q or v.shape != self._shape_v or a_ref.shape != self._shape_a:
            self.system.check_state(q, v)
            self.system.check_actuated(a_ref)
        try:
            out = self._step(q, v, a_ref) if not certified else self._certified(q, v, a_ref)
        except np.linalg.LinAlgError:
            self.system.check_state(q, v)
            self.system.check_actuated(a_ref)
            raise
        # Non-finite input shows in E_u or P_u (they depend on all of q, v, a_ref and the
        # output acceleration): scalar tests instead of array scans on the hot path.
        if not math.isfinite(out.energy + out.reference_power + out.power):
            self.system.check_state(q, v)
            self.system.check_actuated(a_ref)
            raise NonFiniteError("the valve produced a non-finite value at a finite state; please report it", "output")
        return out

    # ------------------------------------------------------------------ modes
    def _none(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray) -> ValveOutput:
        ev = self._ev
        ev.energy_power(q, v, a_ref)
        P = ev.P_ref
        return ValveOutput(a_ref.copy(), 1.0, P, (self.energy_limit - ev.E) / self.dt, ev.E, False, P)

    def _paper(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray) -> ValveOutput:
        ev = self._ev
        ev.energy_power(q, v, a_ref)
        E = ev.E
        P_max = (self.energy_limit - E) / self.dt  # eq. (11)
        # eq. (9): the paper's P_u = v_uᵀ F_u (it has no gravity-coupling term P_g)
        P_paper = ev.P_paper
        if not P_paper > P_max:  # eq. (10), "otherwise" branch
            return ValveOutput(a_ref.copy(), 1.0, ev.P_ref, P_max, E, False, ev.P_ref)
        status = ValveStatus.OK
        if abs(P_max) < PAPER_BETA_CLIP * abs(P_paper):
            beta = P_max / P_paper  # eq. (10)
        else:
            beta = math.copysign(PAPER_BETA_CLIP, P_max) * (1.0 if P_paper >= 0 else -1.0)
            status = ValveStatus.UNBOUNDED_BETA
        # eq. (10): a = β a_ref + (β − 1) M_ua⁻¹ C_ua v_a = a_ref + (β − 1) M_ua⁻¹ r_u, with
        # r_u = M_ua a_ref + C_ua v_a from the RNEA passes; then P_u = β P_paper + P_g
        a = _solve_coupling(pin.crba(ev.model, ev.data, q)[ev.ix_ua], ev.r[ev.su], a_ref, beta - 1.0)
        if a is not None:
            return ValveOutput(a, beta, beta * P_paper + ev.Pg, P_max, E, True, ev.P_ref, status)
        ev.blocks()  # singular M_ua: the least-squares M_ua⁺ C_ua v_a in eq. (10)
        x = np.linalg.lstsq(ev.M_ua, ev.C_ua_va, rcond=1e-10)[0]
        if status is ValveStatus.OK:
            status = ValveStatus.SINGULAR_COUPLING
        a = beta * a_ref + (beta - 1.0) * x
        P = float(ev.w.dot(a)) + ev.b
        return ValveOutput(a, beta, P, P_max, E, True, ev.P_ref, status)

    def reset(self) -> None:
        """Forget the braking radius carried between steps (see :mod:`powervalve.braking`).
        :func:`powervalve.rollout` calls it at the start of every run."""
        self._brake_radius = None
        self._gate = _LookaheadGate()

    def _predictive(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray) -> ValveOutput:
        out = self._one_sample(q, v, a_ref)
        if self._lookahead is None:
            return out
        return self._braking_guard(q, v, a_ref, out)

    def _certified(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray) -> ValveOutput:
        """A certified step: the mode's own step, without the braking lookahead."""
        if self.mode != "predictive":
            return self._step(q, v, a_ref)
        self._brake_radius = None  # the brake no longer follows from an earlier check
        return self._one_sample(q, v, a_ref, braking_reserve=False)

    def _braking_guard(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, out: ValveOutput) -> ValveOutput:
        """Where U couples q_a and q_u: keep the state after the sample one from which
        braking v_a to rest holds the bound (:mod:`powervalve.braking`), else blend the
        one-sample choice toward the brake."""
        ev = self._ev
        E0 = out.energy
        T = self.energy_limit * (1.0 - TARGET_MARGIN)
        target = T if E0 <= T else E0
        # the brake's radius: the reference's magnitude (a PD reference's changes slowly,
        # while |a_iso| can collapse within a few samples), within the ball
        R = math.sqrt(float(a_ref @ a_ref))
        if R == 0.0:
            R = float(np.linalg.norm(ev.isolating()))
        radius = BRAKE_FRACTION * R
        if self._brake_radius is not None:
            # while engaged, keep braking at the radius the last check assumed: then the
            # brake from here is the tail of that check's rollout (recursively safe)
            radius = min(self._brake_radius, R)
        busy = out.active or E0 > T
        if not busy:
            # Far from the limit: STATIC_SAFETY times a rough account of what the brake
            # could bring in stays below the target. Its parts: the kick of an instant stop
            # after the sample (v_u jumps by M_uu⁻¹ M_ua v_a), P_g kept up for the brake, and
            # the sample's energy flow kept up for it.
            sa, su = self.system.sa, self.system.su
            va = v[sa] + out.acceleration * self.dt  # v_a where the brake would start
            speed = math.sqrt(float(va.dot(va)))
            t_brake = min(speed / radius, HORIZON) if radius > 0.0 else HORIZON
            y = ev.M_ua.dot(va)
            kick = float(v[su].dot(y)) + 0.5 * float(y.dot(solve(ev.M[ev.ix_uu], y)))
            rough = max(kick, 0.0) + abs(ev.Pg) * t_brake + 0.5 * ev.flow * (self.dt + t_brake)
            if out.predicted_peak + STATIC_SAFETY * rough <= T:
                self._brake_radius = None
                return out
        gate = self._gate
        if gate.skip(radius, busy):
            return out
        w, b = ev.w, ev.b
        look = self._lookahead
        a = out.acceleration
        G = look.peak(q, v, a, radius)
        if G <= target:
            # engaged once the rollout comes near the target: within a fraction of E_umax,
            # or of the rise of the rollout (a brake that lifts E_u by several limits is
            # that much more sensitive to its radius)
            engaged = target - G < ENGAGED_FRACTION * max(T, G - E0)
            self._brake_radius = radius if engaged else None
            gate.checked(G, target, radius, engaged)
            return out
        self._brake_radius = radius
        gate.checked(G, target, radius, True)
        a_b = brake(v[self.system.sa], radius, self.dt)
        G_b = look.peak(q, v, a_b, radius)
        first_b = look.first
        if G_b > target:
            # the whole ball may still brake hard enough
            R_ball = max(R, float(np.linalg.norm(ev.isolating())))
            if R_ball > radius * 1.01:
                a_hard = brake(v[self.system.sa], R_ball, self.dt)
                G_hard = look.peak(q, v, a_hard, R_ball)
                if G_hard < G_b:
                    radius, a_b, G_b, first_b = R_ball, a_hard, G_hard, look.first
                    self._brake_radius = radius
        if G_b > target:
            # even braking now cannot hold the bound: brake or go on, whichever peaks lower;
            # report it unless that peak is within the prediction's tolerance
            status = out.status if min(G, G_b) <= target + PREDICTION_TOLERANCE * T else ValveStatus.CANNOT_HOLD
            if G < G_b:
                return out._replace(status=status)
            P = float(w @ a_b) + b
            return out._replace(acceleration=a_b, beta=BRAKE_BETA, power=P, active=True,
                                status=status, predicted_peak=max(E0, first_b))
        # regula falsi on s in a_b + s (a − a_b): G(0) = G_b ≤ target < G(1) = G, nearly
        # affine in s (s moves only the first sample)
        # (aiming a little below the target: the next sample's check then has room for
        # what this one's rollout missed)
        aim = target - BRAKE_SLACK * (target - G_b)
        s_lo, g_lo, s_hi, g_hi, first = 0.0, G_b, 1.0, G, first_b
        d = a - a_b
        for _ in range(BRAKE_ITERATIONS):
            s_ = s_lo + (s_hi - s_lo) * max(aim - g_lo, 0.0) / (g_hi - g_lo)
            g = look.peak(q, v, a_b + s_ * d, radius)
            if g <= target:
                s_lo, g_lo, first = s_, g, look.first
                if g >= aim:
                    break
            else:
                s_hi, g_hi = s_, g
        a = a_b + s_lo * d
        P = float(w @ a) + b
        beta = BRAKE_BETA + s_lo * (out.beta - BRAKE_BETA)
        return out._replace(acceleration=a, beta=beta, power=P, active=True, predicted_peak=max(E0, first))

    def _one_sample(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, braking_reserve: bool = True) -> ValveOutput:
        ev = self._ev
        ev.evaluate(q, v, a_ref)
        E0 = ev.E
        dt = self.dt
        P_max = (self.energy_limit - E0) / dt  # eq. (11), reported for comparison
        T = self.energy_limit * (1.0 - TARGET_MARGIN)
        w, b = ev.w, ev.b
        P_ref = P_user = ev.P_ref
        shed = False
        # Damping injection a_ref − κ w lowers P_u by κ |w|², κ = 1 / (τ tr(M_uu⁻¹ M_ua M_uaᵀ))
        # so that the scale does not depend on the masses; no frequency is needed. Above the
        # limit it is how the valve comes down (τ = recovery_time); below it, only with the
        # shedding option (τ = shed_time).
        tau = self.shed_time
        if E0 > T:
            tau = self.recovery_time if tau is None else min(tau, self.recovery_time)
        a_user = a_ref
        a_iso = None
        if tau is not None:
            ev.prepare_prediction()
            gain = float(np.sum(ev.K * ev.M_ua))
            ww = float(w @ w)
            if gain > 0.0 and ww > 0.0:
                kappa = 1.0 / (tau * gain)
                if self.shed_time is None:
                    # recovery alone keeps to the ball max(|a_ref|, |a_iso|): the largest
                    # κ' ≤ κ with |a_ref − κ' w| ≤ R (the larger root of |a_ref − κ w| = R).
                    # The shedding option, which the user asks for, is not bounded so.
                    a_iso = ev.isolating()
                    R2 = max(float(a_ref @ a_ref), float(a_iso @ a_iso))
                    aw = float(a_ref @ w)
                    kappa = min(kappa, (aw + math.sqrt(max(aw * aw - ww * (float(a_ref @ a_ref) - R2), 0.0))) / ww)
                a_ref = a_ref - w * kappa
                P_ref = float(w @ a_ref) + b
                shed = P_ref != P_user
        # f(a): the predicted energy to keep below the target over the coming sample: the
        # larger of E_u at its end and any interior maximum (see _Evaluator.predict).
        ev.heun = False
        # the braking reserve (see BRAKING_RESERVE) assumes the brake as what follows; a
        # certified step knows what follows
        ev.brake = float(np.linalg.norm(a_ref)) if braking_reserve and not ev.gravity_separates else 0.0
        a_u = ev.unactuated(a_ref)
        # Far below the limit: a bound from the sample's start state instead of a prediction
        if E0 < FAR_FRACTION * T:
            far = ev.far_bound(a_ref, P_ref, dt, a_u)
            if far <= FAR_FRACTION * T:
                return ValveOutput(a_ref.copy(), 1.0, P_ref, P_max, E0, shed, P_user, ValveStatus.OK, far)
        f_ref, pk_ref = ev.predict(a_ref, P_ref, dt, a_u)
        # Clearly inside: even an error of half the energy that flows over the sample (the
        # Taylor end state errs by O(dt²) in v) would keep E_u below the target.
        if f_ref + HEUN_FRACTION * dt * ev.flow <= T:
            return ValveOutput(a_ref.copy(), 1.0, P_ref, P_max, E0, shed, P_user, _ok_or_recovering(E0, T), pk_ref)
        if ev.K is None:
            ev.prepare_prediction()  # the search predicts many candidates
        # Near the limit: predict from the more accurate Heun end state (see predict)
        ev.heun = True
        f_taylor = f_ref
        f_ref, pk_ref = ev.predict(a_ref, P_ref, dt)
        # Taylor and Heun disagree by a good part of the limit: the sample is too long for
        # this motion, and the (next-order) error of the Heun prediction is not small either
        unresolved = abs(f_ref - f_taylor) > UNRESOLVED_GAP * self.energy_limit
        holding = ValveStatus.UNRESOLVED if unresolved else _ok_or_recovering(E0, T)
        if f_ref <= T:
            return ValveOutput(a_ref.copy(), 1.0, P_ref, P_max, E0, shed, P_user, holding, pk_ref)

        if a_iso is None:
            a_iso = ev.isolating()  # F_u = 0 (least squares, minimum norm)
        # the ball (with the shedding option: that of the shed reference)
        R = max(float(np.linalg.norm(a_user)), float(np.linalg.norm(a_ref)), float(np.linalg.norm(a_iso)))
        P_iso = float(w @ a_iso) + b
        f_iso, pk_iso = ev.predict(a_iso, P_iso, dt)
        cands = [(f_ref, 1.0, a_ref, P_ref, pk_ref), (f_iso, 0.0, a_iso, P_iso, pk_iso)]
        # Above the limit: never rise (the damping injection brings E_u down)
        target = T if E0 <= T else E0
        wn = float(np.linalg.norm(w))
        # needed only where neither the reference nor a_iso fits, and only where a_a can
        # move P_u at all (w is not round-off: M_ua can vanish while C_ua v_a pumps)
        if R * wn > 1e-9 * ev.flow and f_iso > target and f_ref > target:
            a_ext = w * (-R / wn)  # the point of the ball with the lowest P_u
            P_ext = float(w @ a_ext) + b
            f_ext, pk_ext = ev.predict(a_ext, P_ext, dt)
            cands.append((f_ext, -1.0, a_ext, P_ext, pk_ext))
        found = _search(ev, a_ref, cands, R, target, dt)
        if found is not None:
            f, beta, a, P, pk = found
            return ValveOutput(np.array(a, dtype=float), beta, P, P_max, E0, True, P_user, holding, pk)
        # Nothing fits: the lowest prediction found, and say so.
        f, beta, a, P, pk = min(cands, key=_first)
        if f <= T * (1.0 + PREDICTION_TOLERANCE):
            status = holding
        else:
            status = ValveStatus.CANNOT_HOLD
        return ValveOutput(np.array(a, dtype=float), beta, P, P_max, E0, True, P_user, status, pk)


class _LookaheadGate:
    """When the braking lookahead may be skipped: after a check that left headroom H below
    the target, for as many samples as an eighth of H lasts at the rate its peak drifted
    between the last two checks (at most MAX_SKIP); never while the valve is active, above
    the limit, engaged, or when the brake's radius moved by more than 5 %."""

    MAX_SKIP = 8
    SAFETY = 8.0

    def __init__(self) -> None:
        self.G = math.nan  # the peak of the last check
        self.radius = math.nan
        self.gap = 0  # samples since it
        self.left = 0  # samples that may still be skipped
        self.drift = math.inf  # per-sample change of the peak, last estimate

    def skip(self, radius: float, busy: bool) -> bool:
        self.gap += 1
        if busy or self.left <= 0 or not abs(radius - self.radius) <= 0.05 * self.radius:
            return False
        self.left -= 1
        return True

    def checked(self, G: float, target: float, radius: float, engaged: bool) -> None:
        drift = abs(G - self.G) / self.gap if math.isfinite(self.G) else math.inf
        if self.left == 0 and self.gap == 1:  # consecutive checks: the freshest estimate
            self.drift = drift
        else:  # after skipping: the drift may have grown, never trust less than before
            self.drift = drift = max(drift, self.drift)
        headroom = target - G
        self.left = 0
        if not engaged and drift > 0.0 and headroom > 0.0:
            self.left = int(min(self.MAX_SKIP, headroom / (self.SAFETY * drift)))
        self.G, self.radius, self.gap = G, radius, 0


def _ok_or_recovering(E0: float, T: float) -> ValveStatus:
    """The status of a step that holds the bound: RECOVERING when it started above it."""
    return ValveStatus.RECOVERING if E0 > T else ValveStatus.OK


def _first(t: tuple) -> float:  # type: ignore[type-arg]
    return float(t[0])


def _search(
    ev: _Evaluator,
    a_ref: np.ndarray,
    cands: list,  # type: ignore[type-arg]
    R: float,
    target: float,
    dt: float,
) -> tuple | None:  # type: ignore[type-arg]
    """The acceleration nearest the reference whose prediction f fits under ``target``.

    ``cands`` holds (f, beta, a, P_u, peak) for the reference (beta = 1), the isolating
    acceleration (0) and, when it exists, the extracting one (−1). Tried in order:
    0. the reference itself (above the limit it may already come down fast enough);
    1. the segment isolating → reference (the paper's idea with beta in [0, 1]);
    2. the segment extracting → isolating;
    3. a Gauss-Newton projection of a_ref onto {f ≤ target} within the ball.
    Returns None when none fits. A failed projection's points join ``cands``.
    """
    ref, iso = cands[0], cands[1]
    if ref[0] <= target:  # above the limit, the reference itself already comes down
        return ref
    if iso[0] <= target:
        s_, a, P, pk = _largest_feasible(ev, iso[2], ref[2], iso[3], ref[3], iso[0], ref[0], target, dt)
        return (target, s_, a, P, pk)
    if len(cands) > 2 and cands[2][1] == -1.0:
        ext = cands[2]
        if ext[0] <= target:
            s_, a, P, pk = _largest_feasible(ev, ext[2], iso[2], ext[3], iso[3], ext[0], iso[0], target, dt)
            return (target, -(1.0 - s_), a, P, pk)
    if R > 0.0:
        best = _project(ev, a_ref, R, target, dt, min(cands, key=_first))
        if best[0] <= target:
            return best
        cands.append(best)
    return None


def _largest_feasible(
    ev: _Evaluator,
    a_lo: np.ndarray,
    a_hi: np.ndarray,
    P_lo: float,
    P_hi: float,
    f_lo: float,
    f_hi: float,
    target: float,
    dt: float,
    iterations: int = 4,
) -> tuple[float, np.ndarray, float, float]:
    """Largest s in [0, 1] with f(a_lo + s (a_hi − a_lo)) ≤ target, given f_lo ≤ target
    < f_hi. Regula falsi on the nearly affine f(s) (P_u is affine in a; the rest is
    O(dt²)), Illinois variant: where f(s) bends and the same end is kept twice, that end's
    weight halves, so it does not creep in from one side. Returns (s, a, P_u, predicted
    peak), always a point that was checked."""
    s_lo, s_hi = 0.0, 1.0
    g_lo, g_hi = f_lo - target, f_hi - target
    d = a_hi - a_lo
    dP = P_hi - P_lo
    best_s = 0.0
    best_pk = max(f_lo, ev.E)  # predict() gives peak = max(f, E0)
    side = 0  # +1: the last point replaced the low end, −1: the high end (0: none yet)
    for _ in range(iterations):
        s = s_lo + (s_hi - s_lo) * (-g_lo) / (g_hi - g_lo)
        s = s_lo + 0.9995 * (s - s_lo)  # a hair inside, so the accepted side is reached
        if s <= s_lo:
            break
        f, pk = ev.predict(a_lo + s * d, P_lo + s * dP, dt)
        g = f - target
        if g <= 0.0:
            best_s, best_pk = s, pk
            s_lo, g_lo = s, g
            if g > -1e-4 * (f_hi - f_lo):  # within 0.01 % of the span: close enough
                break
            if side == 1:
                g_hi *= 0.5
            side = 1
        else:
            s_hi, g_hi = s, g
            if side == -1:
                g_lo *= 0.5
            side = -1
    return best_s, a_lo + best_s * d, P_lo + best_s * dP, best_pk


def _project(
    ev: _Evaluator,
    a_ref: np.ndarray,
    R: float,
    target: float,
    dt: float,
    best: tuple,  # type: ignore[type-arg]
    iterations: int = 4,
) -> tuple:  # type: ignore[type-arg]
    """Gauss-Newton projection of a_ref onto {a : f(a) ≤ target, |a| ≤ R}.

    Linearises the prediction f at the current point (finite differences), projects a_ref
    onto that half-space, then onto the ball; repeats. Returns the feasible point nearest
    a_ref that was found, else the point with the lowest f, as (f, beta, a, P_u, peak).
    """
    w, b = ev.w, ev.b
    n = a_ref.size
    a = np.array(best[2], dtype=float)
    f = best[0]
    feasible = None
    h = 1e-4 * R
    for _ in range(iterations):
        grad = np.empty(n)
        for i in range(n):
            x = a.copy()
            x[i] += h
            grad[i] = (ev.predict(x, float(w @ x) + b, dt)[0] - f) / h
        gn2 = float(grad @ grad)
        if not gn2 > 0.0:
            break
        # project a_ref onto {x : f + grad·(x − a) ≤ target − margin}
        margin = 0.02 * max(f - target, 0.0)
        viol = f + float(grad @ (a_ref - a)) - (target - margin)
        x = a_ref - (max(viol, 0.0) / gn2) * grad
        norm = float(np.linalg.norm(x))
        if norm > R:
            # the half-space misses the ball's near side: descend as steeply as allowed
            x = x * (R / norm) if viol <= 0.0 else _ball_descent(a, grad, R)
        P = float(w @ x) + b
        fx, pk = ev.predict(x, P, dt)
        if fx <= target:
            if feasible is None or np.linalg.norm(x - a_ref) < np.linalg.norm(feasible[2] - a_ref):
                feasible = (fx, -1.0, x, P, pk)
            break
        if fx < best[0]:
            best = (fx, -1.0, x, P, pk)
        a, f = x, fx
    return feasible if feasible is not None else best


def _ball_descent(a: np.ndarray, grad: np.ndarray, R: float) -> np.ndarray:
    """The point of the ball |x| ≤ R that minimises the linearisation grad·x."""
    return grad * (-R / float(np.linalg.norm(grad)))


#: Mode "paper" treats M_ua as singular below this reciprocal condition number.
PAPER_RCOND = 1e-10


def _solve_coupling(A: np.ndarray, rhs: np.ndarray, a_ref: np.ndarray, c: float) -> np.ndarray | None:
    """a_ref + c A⁻¹ rhs for the square M_ua (eq. 10), or None where A is singular (1-norm
    reciprocal condition number below PAPER_RCOND). Closed form in Python floats for
    n ≤ 2, where numpy's per-call overhead dominates."""
    n = A.shape[0]
    if n == 1:
        a = A[0, 0]
        return None if a == 0.0 else a_ref + c * (rhs / a)
    if n == 2:
        (a, b), (d, e) = A.tolist()
        r0, r1 = rhs.tolist()
        det = a * e - b * d
        norm = max(abs(a) + abs(d), abs(b) + abs(e))
        inv_norm = max(abs(e) + abs(d), abs(b) + abs(a)) / abs(det) if det != 0.0 else math.inf
        if not norm * inv_norm < 1.0 / PAPER_RCOND:
            return None
        s0, s1 = a_ref.tolist()
        c /= det
        return np.array([s0 + c * (e * r0 - b * r1), s1 + c * (a * r1 - d * r0)])
    try:
        inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return None
    cond = np.abs(A).sum(axis=0).max() * np.abs(inv).sum(axis=0).max()
    if not (np.isfinite(cond) and cond < 1.0 / PAPER_RCOND):
        return None
    return a_ref + c * inv.dot(rhs)


class _Evaluator:
    """Per-state work of the valve, on preallocated buffers (the hot path).

    O(n) formulation (issue 5): besides one CRBA for the blocks M_ua and M_uu, it needs
    only RNEA passes, never the O(n²) Coriolis matrix. Write y = [v_a; 0], z = [0; v_u]
    (so v = y + z) and h(x) = rnea(q, x, 0) − g(q) = C(q, x) x. The Christoffel C(q, x) y
    is symmetric bilinear in x and y, so h(½ (v + y)) − h(½ (v − y)) = C(q, v) y, and

        rnea(q, [v_a; ½ v_u], [a_a; 0]) − rnea(q, [0; ½ v_u], 0) = M_:a a_a + C(q, v) y

    (gravity cancels). Its u-rows are M_ua a_a + C_ua v_a, so P_u = −v_uᵀ (them) + P_g:
    two RNEA passes per state (the tests check them against the Coriolis matrix).
    """

    def __init__(self, system: UnderactuatedSystem) -> None:
        s = system
        self.model, self.data = s.model, s.data
        self.sa, self.su = s.sa, s.su
        self.ix_ua, self.ix_uu, self.ix_aa = s.ix_ua, s.ix_uu, s.ix_aa
        nv = s.nv
        actuated = np.zeros(nv, dtype=bool)
        actuated[s.idx_a] = True
        self._half_vy = np.where(actuated, 1.0, 0.5)  # v ∘ this = ½ (v + y) = [v_a; ½ v_u]
        self._half_z = np.where(actuated, 0.0, 0.5)  # v ∘ this = ½ z = [0; ½ v_u]
        self._zeros = np.zeros(nv)
        self._acc = np.zeros(nv)  # [a_a; a_u]
        self._acc_a = np.zeros(nv)  # [a_a; 0]
        self._rest = s.rest_configuration  # (q_a, q_u⁰) in the system's scratch buffer
        # Where U separates, U(q) − U(q_a, q_u⁰) = U(q_a*, q_u) − U(q_a*, q_u⁰) for one fixed
        # q_a* (the neutral one): one potential-energy pass instead of two.
        self._squ = s.squ
        self._q_fixed_a = s.rest_configuration(pin.neutral(s.model)).copy()  # (q_a*, ·)
        self._U_fixed_rest = float(pin.computePotentialEnergy(s.model, s.data, self._q_fixed_a))
        self._gravity_difference = s.gravity_difference  # Δg_a(q); used only where U couples
        self.gravity_separates = _gravity_separates(s)
        self._neg_solve = negated_solver(s.n_u)  # −M_uu⁻¹ r, closed form for n_u ≤ 2
        self.K: np.ndarray | None = None
        self.a_ref: np.ndarray | None = None
        self.heun = False  # predict from the Heun end state instead of the Taylor one
        self.P1 = 0.0  # P_u at the end state of the last prediction
        self.brake = 0.0  # |a_ref| [m/s² or rad/s²], for the braking reserve
        self.flow = 0.0  # the energy rates that flow over the last predicted sample [W]

    def _coupling(self, q: np.ndarray, v: np.ndarray, acc_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(½ z, M acc_a + C(q, v) y): two RNEA passes (see the class doc), the one at
        velocity ½ z last (:meth:`energy_power` reads the body velocities it leaves)."""
        m, d = self.model, self.data
        half_z = v * self._half_z
        r = pin.rnea(m, d, q, v * self._half_vy, acc_a)
        r -= pin.rnea(m, d, q, half_z, self._zeros)
        return half_z, r

    def evaluate(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray | None = None) -> None:
        """E_u at (q, v), and P_u of the reference a_ref (zeros when None), with the blocks.

        Sets ``E``, ``Pg``, ``P_ref`` = P_u(a_ref) and ``P_paper`` = P_ref − P_g (eq. 9 as
        published) from two RNEA passes, the CRBA (for ``M_ua``, ``w``, ``b`` and
        ``C_ua_va``, see :meth:`blocks`) and one potential-energy pass (plus two gravity
        passes when U couples q_a and q_u). :meth:`energy_power` does without the CRBA.
        """
        m, d = self.model, self.data
        self.q, self.v = q, v
        if a_ref is None:
            acc = self._zeros
        else:
            acc = self._acc_a
            acc[self.sa] = a_ref
        self.a_ref = a_ref
        half_z, r = self._coupling(q, v, acc)  # r = M_:a a_ref + C(q, v) y
        self.r = r
        self.P_paper = P_paper = -2.0 * float(half_z.dot(r))
        self.Pg = Pg = 0.0 if self.gravity_separates else self._gravity(q, v)
        self.P_ref = P_paper + Pg
        # eq. (3) generalised: E_u = ½ v_uᵀ M_uu v_u + U(q) − U(q_a, q_u⁰)
        self.blocks()
        U = pin.computePotentialEnergy(m, d)  # from the placements the CRBA just left
        self.E = self._kinetic + U - pin.computePotentialEnergy(m, d, self._rest(q))

    def _gravity(self, q: np.ndarray, v: np.ndarray) -> float:
        """P_g = v_aᵀ Δg_a at the evaluated state, Δg_a = g_a(q) − g_a(q_a, q_u⁰) kept as ``dga``."""
        self.dga = dga = self._gravity_difference(q)
        return float(v[self.sa].dot(dga))

    def energy_power(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray) -> None:
        """E_u and P_u(a_ref) alone, without the CRBA (modes "paper" and "none").

        The same ``E``, ``Pg``, ``P_ref``, ``P_paper`` and ``r`` as :meth:`evaluate`, with
        fewer passes and no CRBA: the kinetic energy T(½ z) = ¼ T_u comes from the body
        velocities that the second RNEA pass leaves in ``data``, and where U separates the
        potential part needs one pass (see ``_q_fixed_a``). :meth:`blocks` can follow.
        """
        m, d = self.model, self.data
        self.q, self.v, self.a_ref = q, v, a_ref
        acc = self._acc_a
        acc[self.sa] = a_ref
        half_z, r = self._coupling(q, v, acc)  # its last pass leaves the velocities of ½ z
        self.r = r
        self.P_paper = P = -2.0 * float(half_z.dot(r))
        kinetic = 4.0 * pin.computeKineticEnergy(m, d)
        if self.gravity_separates:
            self.Pg = 0.0
            self.P_ref = P
            qf = self._q_fixed_a
            qf[self._squ] = q[self._squ]
            self.E = kinetic + pin.computePotentialEnergy(m, d, qf) - self._U_fixed_rest
        else:
            self.Pg = Pg = self._gravity(q, v)
            self.P_ref = P + Pg
            U = pin.computePotentialEnergy(m, d, q)
            self.E = kinetic + U - pin.computePotentialEnergy(m, d, self._rest(q))

    def blocks(self) -> None:
        """The CRBA and what follows from it at the evaluated state: ``M``, ``M_ua``,
        ``C_ua_va``, and P_u = wᵀ a_a + b with w = −M_uaᵀ v_u, b = −v_uᵀ C_ua v_a + P_g."""
        su = self.su
        # the WORLD convention leaves the joint placements at q in data (same cost, same M)
        M = pin.crba(self.model, self.data, self.q, _WORLD)
        self.M = M
        self.M_ua = M_ua = M[self.ix_ua]
        self.K = None
        vu = self.v[su]
        Cy = self.r[su]
        if self.a_ref is not None:
            Cy = Cy - M_ua @ self.a_ref
        self.C_ua_va = Cy
        y = vu.dot(M[su])  # one product gives v_uᵀ M_ua (at sa) and v_uᵀ M_uu (at su)
        self._kinetic = 0.5 * y[su].dot(vu)
        self.w = -y[self.sa]
        self.b = self.Pg - float(vu.dot(Cy))

    def unactuated(self, a_a: np.ndarray) -> np.ndarray:
        """a_u = −M_uu⁻¹ (M_ua a_a + nle_u) (eq. 7) for one a_a: one RNEA pass."""
        acc = self._acc_a
        acc[self.sa] = a_a
        r = pin.rnea(self.model, self.data, self.q, self.v, acc)[self.su]
        return self._neg_solve(self.M[self.ix_uu], r)

    def prepare_prediction(self) -> None:
        """For many a_a: a_u(a_a) = −(K a_a + k), K = M_uu⁻¹ M_ua, k = M_uu⁻¹ nle_u (eq. 7)."""
        nle_u = pin.rnea(self.model, self.data, self.q, self.v, self._zeros)[self.su]
        sol = solve(self.M[self.ix_uu], np.column_stack((self.M_ua, nle_u)))
        self.K = sol[:, :-1]
        self.k = sol[:, -1]

    def isolating(self) -> np.ndarray:
        """a_iso: M_ua a = −C_ua v_a (F_u = 0), damped least squares."""
        M = self.M
        return isolating_solution(self.M_ua, self.C_ua_va, coupling_scale(M[self.ix_uu], M[self.ix_aa]))

    def far_bound(self, a_a: np.ndarray, P0: float, dt: float, a_u: np.ndarray) -> float:
        """An upper bound on E_u over the coming sample under constant a_a, from the start
        state alone (no end state): |P_u| ≤ |v_u| |r_u| + |P_g| with r_u = M_ua a_a + C_ua v_a
        (Cauchy–Schwarz), v_u grown by dt |a_u| and P_g by dt |a_aᵀ Δg_a|; FAR_SAFETY times
        that over dt covers what first order leaves out. Where U couples, the braking reserve
        of :meth:`predict` is added. Sets ``flow`` as :meth:`predict` would with P_u(dt) =
        P_u(0) (the braking lookahead's rough account uses it)."""
        # r_u: the evaluated one when a_a is the evaluated reference
        r_u = self.r[self.su] if a_a is self.a_ref else self.C_ua_va + self.M_ua @ a_a
        vu = self.v[self.su]
        speed = math.sqrt(float(vu.dot(vu))) + dt * math.sqrt(float(a_u.dot(a_u)))
        flow = speed * math.sqrt(float(r_u.dot(r_u)))
        reserve = 0.0
        if not self.gravity_separates:
            Pg_bound = abs(self.Pg) + dt * abs(float(a_a.dot(self.dga)))
            flow += Pg_bound
            if self.brake > 0.0:
                va = self.v[self.sa] + a_a * dt
                reserve = BRAKING_RESERVE * Pg_bound * min(math.sqrt(float(va.dot(va))) / self.brake, HORIZON)
        Pg = self.Pg
        self.flow = abs(P0 - Pg) + abs(Pg) + abs(P0) + (0.0 if self.gravity_separates else abs(Pg))
        return self.E + FAR_SAFETY * dt * flow + reserve

    def predict(self, a_a: np.ndarray, P0: float, dt: float, a_u: np.ndarray | None = None) -> tuple[float, float]:
        """Predicted E_u over [0, dt] under constant a_a: (f, peak).

        The state x1 at dt comes from a second-order Taylor step (a_u from eq. 7, given or
        from :meth:`prepare_prediction`); P_u(dt) is evaluated there exactly, and
        E_u(dt) = E0 + ½ dt (P0 + P1) (trapezoid rule, error O(dt³)). P_u(τ) is taken
        linear in between, so E_u(τ) is the quadratic with E(0) = E0, Ė(0) = P0,
        Ė(dt) = P1. ``peak`` is its largest value on [0, dt]; ``f`` the same without the
        start point E0 (the part the valve can still change).
        """
        sa, su, m = self.sa, self.su, self.model
        acc = self._acc
        acc[sa] = a_a
        acc[su] = -(self.K @ a_a + self.k) if a_u is None else a_u
        v = self.v
        q1 = pin.integrate(m, self.q, (v + acc * (0.5 * dt)) * dt)
        v1 = v + acc * dt
        acc_a = self._acc_a
        acc_a[sa] = a_a
        if self.heun:
            # Heun: a_u again at the Taylor end state, then the end state under a constant
            # jerk (error O(dt³) in v instead of O(dt²)). One CRBA and one RNEA more.
            acc1 = acc.copy()
            rhs = pin.rnea(m, self.data, q1, v1, acc_a)[su]
            acc1[su] = self._neg_solve(pin.crba(m, self.data, q1)[self.ix_uu], rhs)
            q1 = pin.integrate(m, self.q, (v + acc * (dt / 3.0) + acc1 * (dt / 6.0)) * dt)
            v1 = v + (acc + acc1) * (0.5 * dt)
        half_z, r = self._coupling(q1, v1, acc_a)
        # eq. (9) at x1: P_u = −v_uᵀ (M_ua a_a + C_ua v_a) + P_g
        P1 = -2.0 * float(half_z.dot(r))
        reserve = 0.0
        # the energy that flows over the sample, kinetic and potential parts apart: the
        # scale of the prediction's error where they nearly cancel
        flow = abs(P0 - self.Pg) + abs(self.Pg) + abs(P1)
        if not self.gravity_separates:
            Pg1 = float(v1[sa].dot(self._gravity_difference(q1)))
            flow += abs(Pg1)
            P1 += Pg1
            if Pg1 > 0.0 and self.brake > 0.0:
                t_brake = min(float(np.linalg.norm(v1[sa])) / self.brake, HORIZON)
                reserve = BRAKING_RESERVE * Pg1 * t_brake
        self.P1, self.flow = P1, flow
        E0 = self.E
        E1 = E0 + 0.5 * dt * (P0 + P1)
        f = E1
        if P0 > 0.0 > P1:  # interior maximum of the quadratic, where P_u crosses zero
            f = max(E1, E0 + 0.5 * P0 * (P0 * dt / (P0 - P1)))
        # The trapezoid rule errs by dt³ P̈ / 12: where P_u swings within the sample, that
        # error can push E_u up a little every sample and ratchet it over the bound. Bound
        # it by a fraction of the swing of P_u across the sample, plus a fraction of the
        # energy that flows (where a sample moves E_u by several times the limit).
        f += PREDICTION_MARGIN * dt * abs(P1 - P0) + FLOW_MARGIN * dt * flow + reserve
        return f, max(f, E0)


def _gravity_separates(system: UnderactuatedSystem, samples: int = 6) -> bool:
    """True when g_a does not depend on q_u (U = U_a + U_u), so P_g ≡ 0.

    Checked at random configurations, to 1e-12 of the gravity scale.
    """
    m, d = system.model, system.data
    rng = np.random.default_rng(12345)
    for _ in range(samples):
        q = pin.randomConfiguration(m, -np.pi * np.ones(m.nq), np.pi * np.ones(m.nq))
        q = _finite_configuration(m, q, rng)
        g = pin.computeGeneralizedGravity(m, d, q)
        scale = 1e-12 * max(1.0, float(np.max(np.abs(g[system.sa]), initial=0.0)))
        if np.max(np.abs(system.gravity_difference(q, g)), initial=0.0) > scale:
            return False
    return True


def _finite_configuration(m: pin.Model, q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random configuration, robust to infinite joint limits."""
    if np.all(np.isfinite(q)):
        return q
    v = rng.uniform(-1.0, 1.0, m.nv)
    return pin.integrate(m, pin.neutral(m), v)


def _positive(name: str, value: float, unit: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} must be a number [{unit}], got {value!r}", name, value) from None
    if not math.isfinite(x) or x <= 0.0:
        raise ConfigurationError(f"{name} must be positive and finite [{unit}], got {value!r}", name, value)
    return x
