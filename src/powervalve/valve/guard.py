"""The braking lookahead as the default valve uses it (docs/design.md §5): the gate that
skips it far from the limit, the radius it carries between steps while engaged, and the
blend toward the brake where the one-sample choice fails. The rollout itself is
:class:`powervalve.valve.lookahead.BrakingLookahead`."""

from __future__ import annotations

import math

import numpy as np

from ..model.linalg import norm, solve
from ..model.system import UnderactuatedSystem
from .admissible import Box
from .budget import CHOICE_RETRY, DEFAULT_ROLLOUT_BUDGET, Backup, Certificate, next_blend, secant
from .gate import LookaheadGate
from .kernel import Evaluator, State
from .lookahead import (
    HORIZON,
    BrakingLookahead,
    WorstLookahead,
    brake,
    brake_samples,
    fitting_radius,
)
from .output import ValveOutput, ValveStatus
from .regula_falsi import regula_falsi
from .tuning import (
    BRAKE_BETA,
    BRAKE_FRACTION,
    BRAKE_ITERATIONS,
    BRAKE_SLACK,
    ENGAGED_FRACTION,
    PREDICTION_TOLERANCE,
    ROUNDOFF_RISE,
    STATIC_SAFETY,
    TARGET_MARGIN,
    WHOLE_BALL_GAIN,
)


class BrakingGuard:
    """Checks a one-sample choice against the brake that would follow it."""

    def __init__(self, system: UnderactuatedSystem, ev: Evaluator, energy_limit: float, dt: float,
                 acceleration_limit: np.ndarray | None = None,
                 members: list[UnderactuatedSystem] | None = None,
                 rollout_budget: int | None = DEFAULT_ROLLOUT_BUDGET) -> None:  # fmt: skip
        self.system, self._ev, self.energy_limit, self.dt = system, ev, energy_limit, dt
        self.budget = rollout_budget  # rollouts per step once certified (None: no bound)
        self._certificate: Certificate | None = None
        self.rollouts = 0  # rollouts of the last check
        self.limit = acceleration_limit  # with limits, every brake stays within them
        # over an uncertainty box, every vertex model rolls the brake out (members)
        self._lookahead: BrakingLookahead | WorstLookahead = (
            BrakingLookahead(system, dt, limit=acceleration_limit, energy_limit=energy_limit)
            if members is None
            else WorstLookahead(members, dt, limit=acceleration_limit, energy_limit=energy_limit)
        )
        self._brake_radius: float | None = None
        self._gate = LookaheadGate()
        self._floor = energy_limit * (1.0 - TARGET_MARGIN + ROUNDOFF_RISE)
        self._roundoff = energy_limit * ROUNDOFF_RISE  # E_u's round-off [J]

    @property
    def engaged_radius(self) -> float | None:
        """The brake's radius [m/s², rad/s²] that the last check engaged and the next step
        keeps (None: not engaged)."""
        return self._brake_radius

    def reset(self) -> None:
        """Forget the braking radius and the certificate carried between steps."""
        self._brake_radius = self._certificate = None
        self._gate = LookaheadGate()

    def release(self) -> None:
        """The brake no longer follows from an earlier check (a certified step)."""
        self._brake_radius = self._certificate = None

    def check(self, st: State, a_ref: np.ndarray, out: ValveOutput, flow: float,
              box: Box | None = None, shed_only: bool = False) -> ValveOutput:  # fmt: skip
        """Where U couples q_a and q_u: keep the state after the sample one from which
        braking v_a to rest holds the bound (:mod:`powervalve.valve.lookahead`), else blend the
        one-sample choice toward the brake, at the evaluated state ``st``. ``flow``: the energy
        flow of the prediction that accepted the reference [W] (for the rough account);
        ``box``: the step's admissible box, with limits; ``shed_only``: the output is the
        reference as the automatic shedding shaped it, accepted (no busier than it)."""
        ev = self._ev
        q, v = st.q, st.v
        E0 = out.energy
        T = self.energy_limit * (1.0 - TARGET_MARGIN)
        target = T if E0 <= T else E0
        # the brake's radius: the reference's magnitude (a PD reference's changes slowly,
        # while |a_iso| can collapse within a few samples), within the ball
        R = math.sqrt(float(a_ref.dot(a_ref)))
        if R == 0.0:
            R = norm(ev.isolating(st))
        radius = BRAKE_FRACTION * R
        carried = self._brake_radius  # the brake the last check engaged, if any, ...
        if carried is None and self._certificate is not None:
            carried = self._certificate.radius  # ... or certified without engaging it
        if self._brake_radius is not None:
            # while engaged, keep braking at the radius the last check assumed (the tail of
            # its rollout: recursively safe), never above the reference's magnitude (a
            # harder brake is tried only where this one fails, see _toward_brake)
            radius = min(self._brake_radius, R)
        busy = (out.active and not shed_only) or E0 > T
        self.rollouts = 0
        if not busy and self._far(st, out, radius, flow, T):
            self._brake_radius = self._certificate = None
            return out
        if self._gate.skip(radius, busy):
            self._certificate = None  # an unchecked step: no tail to fall back on
            return out
        cert = self._certificate
        G = None  # the one-sample choice's peak, where the budget rolled it out already
        if self.budget is not None and cert is not None:
            bounded, G = self._bounded(st, out, radius, target, T, cert, R if box is None else None)
            if bounded is not None:
                return bounded
        if G is None:
            G, _ = self._peak(q, v, out.acceleration, radius)
        if self._holds(G, target):
            # engaged once the rollout comes near the target: within a fraction of E_umax,
            # or of the rise of the rollout (a brake that lifts E_u by several limits is
            # that much more sensitive to its radius)
            engaged = target - G < ENGAGED_FRACTION * max(T, G - E0)
            self._brake_radius = radius if engaged else None
            self._certificate = Certificate(radius, 1.0, G, 1.0)
            self._gate.checked(G, target, radius, engaged)
            return out
        self._gate.checked(G, target, radius, True)
        result, self._brake_radius, self._certificate = self._toward_brake(
            st, out, R, radius, G, target, T, box, carried
        )
        return result

    def _holds(self, G: float, target: float) -> bool:
        """A rollout's peak G keeps to ``target``, or lies within E_u's round-off above the
        valve's own target T (ROUNDOFF_RISE), whatever the step's target (measured from T)."""
        return G <= target or G <= self._floor

    def _peak(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, radius: float
    ) -> tuple[float, float]:
        """The lookahead's rollout, counted in :attr:`rollouts`."""
        self.rollouts += 1
        return self._lookahead.peak(q, v, a, radius)

    def _blend(self, st: State, out: ValveOutput, radius: float, s: float) -> ValveOutput:
        """The blend a_b + s (a − a_b) of the brake at ``radius`` and the one-sample choice."""
        a_b = self._brake_now(st, radius)
        a = a_b + s * (out.acceleration - a_b)
        return out._replace(acceleration=a, beta=BRAKE_BETA + s * (out.beta - BRAKE_BETA),
                            power=float(st.w.dot(a)) + st.b, active=True)  # fmt: skip

    def _bounded(self, st: State, out: ValveOutput, radius: float, target: float, T: float,
                 cert: Certificate, R: float | None) -> tuple[ValveOutput | None, float | None]:  # fmt: skip
        """Within the budget (:mod:`powervalve.valve.budget`): the blends the last steps
        point to, else the tail of the certificate's brake; None where they fail and the
        tail is not certified (stale, its brake outlasts the horizon, or, without limits, it
        leaves the ball max(|a_ref| = R, |a_iso|) that has shrunk since): the full search
        follows. Also returns the one-sample choice's peak where a try rolled it out (the
        full search starts from it), else None."""
        aim = target - BRAKE_SLACK * (target - out.energy)
        s, last, slope = cert.next_s, (cert.s, cert.G), cert.slope
        budget = self.budget or 0
        guess, G_choice, misses = s, None, cert.misses + 1
        if budget > 1 and s < 1.0 and cert.misses % CHOICE_RETRY == 0:
            s = 1.0  # the one-sample choice first, as the full search tries it
        drift = cert.drift
        for k in range(budget):
            tried = out if s >= 1.0 else self._blend(st, out, radius, s)
            G, first = self._peak(st.q, st.v, tried.acceleration, radius)
            if k == 0:  # how far the state's drift lifted G above the certificate's line
                drift = max(G - (cert.G + cert.slope * (s - cert.s)), 0.0)
            slope = secant(*last, s, G, slope)
            if s >= 1.0:
                G_choice = G
            # the brake may stay above the target where the full search's least bad choice
            # left it, rising by E_u's round-off at most (the search would accept 1e6x that)
            if self._holds(G, target) or (s == 0.0 and G <= cert.G + self._roundoff):
                engaged = s < 1.0 or target - G < ENGAGED_FRACTION * max(T, G - out.energy)
                self._brake_radius = radius if engaged else None
                self._certificate = Certificate(
                    radius, s, G, next_blend(s, G, slope, aim - drift, True), slope,
                    drift=drift, misses=0 if s >= 1.0 else misses,
                )  # fmt: skip
                self._gate.checked(G, target, radius, engaged)
                return tried._replace(predicted_peak=max(out.energy, first)), G_choice
            s, last = (
                (guess if k == 0 and guess < s else next_blend(s, G, slope, aim, False)),
                (s, G),
            )
        v_a = st.v[self.system.sa]
        r = fitting_radius(v_a, self.limit, cert.radius)
        speed = norm(v_a)
        # the tail is certified where its brake ended within the certified rollout's horizon
        complete = speed == 0.0 or (
            r > 0.0 and brake_samples(speed, r, self.dt) * self.dt <= HORIZON
        )
        a = brake(v_a, r, self.dt)
        if cert.stale or not complete or (R is not None and not self._in_ball(st, a, R)):
            self._certificate = cert._replace(next_s=s, slope=slope, misses=misses)
            return None, G_choice
        self._certificate = cert._replace(next_s=s, slope=slope, stale=True, misses=misses)
        self._brake_radius = cert.radius
        tail = out._replace(acceleration=a, beta=BRAKE_BETA, power=float(st.w.dot(a)) + st.b,
                            active=True, predicted_peak=max(out.energy, cert.G))  # fmt: skip
        return tail, G_choice

    def _in_ball(self, st: State, a: np.ndarray, R: float) -> bool:
        """|a| ≤ max(R, |a_iso|): within the admissible ball without limits."""
        n = norm(a)
        return n <= R or n <= norm(self._ev.isolating(st))

    def _far(self, st: State, out: ValveOutput, radius: float, flow: float, T: float) -> bool:
        """Far from the limit: STATIC_SAFETY times a rough account of what the brake could
        bring in stays below the target. Its parts: the kick of an instant stop after the
        sample (v_u jumps by M_uu⁻¹ M_ua v_a), P_g kept up for the brake, and the sample's
        energy flow kept up for it."""
        ev, v = self._ev, st.v
        sa, su = self.system.sa, self.system.su
        va = v[sa] + out.acceleration * self.dt  # v_a where the brake would start
        speed = math.sqrt(float(va.dot(va)))
        radius = fitting_radius(va, self.limit, radius)  # the brake's own deceleration
        t_brake = min(speed / radius, HORIZON) if radius > 0.0 else HORIZON
        y = st.M_ua.dot(va)
        kick = float(v[su].dot(y)) + 0.5 * float(y.dot(solve(st.M[ev.ix_uu], y)))
        rough = max(kick, 0.0) + abs(st.Pg) * t_brake + 0.5 * flow * (self.dt + t_brake)
        return out.predicted_peak + STATIC_SAFETY * rough <= T

    def _toward_brake(self, st: State, out: ValveOutput, R: float, radius: float, G: float, target: float,
                      T: float, box: Box | None, carried: float | None,
                      ) -> tuple[ValveOutput, float, Certificate | None]:  # fmt: skip
        """The one-sample choice fails the check (peak G > target): blend it toward the
        brake, or, where even the brake fails, take whichever peaks lower and report it.
        Returns (the output, the brake's radius that the next step keeps engaged, what the
        step certified)."""
        q, v = st.q, st.v
        backup = self._braking(st, radius)
        if not self._holds(backup.G, target):
            harder = self._harder(st, out, R, backup, target, box, carried)
            if harder is None:  # the choice holds with the hardest brake after it
                return out, math.inf, Certificate(math.inf, 1.0, target, 1.0)
            backup, G_choice = harder
            if G_choice is not None:
                G = G_choice
        if not self._holds(backup.G, target):
            result = self._least_bad(st, out, backup, G, target, T)
            held = result.beta == BRAKE_BETA and result.status != ValveStatus.CANNOT_HOLD
            cert = Certificate(backup.radius, 0.0, backup.G, 0.0, G - backup.G) if held else None
            return result, backup.radius, cert
        # regula falsi on s in a_b + s (a − a_b): G(0) = G_b ≤ target < G(1) = G, nearly
        # affine in s (s moves only the first sample), aiming a little below the target:
        # the next sample's check then has room for what this one's rollout missed
        a_b, radius, G_b = backup.a, backup.radius, backup.G
        aim = target - BRAKE_SLACK * (target - G_b)
        d = out.acceleration - a_b

        def rolled(s: float) -> tuple[float, tuple[float, float]]:
            G_s, first_s = self._peak(q, v, a_b + s * d, radius)
            return G_s, (G_s, first_s)

        s_lo, found = regula_falsi(rolled, G_b, G, aim=aim, accept=max(target, self._floor),
                                   done=lambda g: g >= aim, iterations=BRAKE_ITERATIONS)  # fmt: skip
        G_lo, first = (G_b, backup.first) if found is None else found
        a = a_b + s_lo * d
        P = float(st.w.dot(a)) + st.b
        beta = BRAKE_BETA + s_lo * (out.beta - BRAKE_BETA)
        slope = G - G_b  # the secant over the whole blend, at this state
        cert = Certificate(radius, s_lo, G_lo, next_blend(s_lo, G_lo, slope, aim, True), slope)
        result = out._replace(acceleration=a, beta=beta, power=P, active=True,
                              predicted_peak=max(out.energy, first))  # fmt: skip
        return result, radius, cert

    def _harder(self, st: State, out: ValveOutput, R: float, backup: Backup, target: float,
                box: Box | None, carried: float | None) -> tuple[Backup, float | None] | None:  # fmt: skip
        """The brake at the check's radius fails: try others, the lowest kept (its radius
        carried to the next step). Returns None where the one-sample choice holds with the
        hardest brake after it, else (the best backup, the choice's peak if that changed)."""
        ev = self._ev
        q, v, limit = st.q, st.v, self.limit
        v_a = v[self.system.sa]
        # the whole ball (with limits: the hardest brake the actuators allow)
        R_ball = (
            max(R, norm(ev.isolating(st)))
            if limit is None
            else fitting_radius(v_a, limit, math.inf)
        )
        checked = backup.radius
        if R_ball > backup.radius * WHOLE_BALL_GAIN:
            backup = self._lower(st, backup, R_ball)
        if limit is None or self._holds(backup.G, target):
            return backup, None
        if carried is not None and carried not in (checked, backup.radius):
            # the brake the last check engaged (the reference has since shrunk below it) or
            # certified: from a state that check certified, the tail of its rollout
            backup = self._lower(st, backup, carried)
            if self._holds(backup.G, target):
                return backup, None
        # with limits any admissible first sample may precede the hardest brake: the
        # one-sample choice itself, or the box's vertex with the lowest P_u (it extracts the
        # most over the sample), may hold where braking from now on does not
        G_h, _ = self._peak(q, v, out.acceleration, math.inf)
        if self._holds(G_h, target):
            return None
        if box is not None:
            a_ext = box.lowest(st.w)
            tried = Backup(a_ext, math.inf, *self._peak(q, v, a_ext, math.inf))
            if tried.G < backup.G:
                return tried, G_h  # the one-sample choice with the same brake after it
        return backup, None

    def _braking(self, st: State, radius: float) -> Backup:
        """The brake from now at ``radius`` (within the limits), rolled out."""
        a = self._brake_now(st, radius)
        return Backup(a, radius, *self._peak(st.q, st.v, a, radius))

    def _brake_now(self, st: State, radius: float) -> np.ndarray:
        """The brake's first sample from the state, at ``radius`` within the limits."""
        v_a = st.v[self.system.sa]
        return brake(v_a, fitting_radius(v_a, self.limit, radius), self.dt)

    def _lower(self, st: State, backup: Backup, radius: float) -> Backup:
        """The brake at ``radius`` where it peaks lower than ``backup``, else ``backup``."""
        tried = self._braking(st, radius)
        if tried.G < backup.G:
            return tried
        return backup

    def _least_bad(self, st: State, out: ValveOutput, backup: Backup, G: float, target: float,
                   T: float) -> ValveOutput:  # fmt: skip
        """Even braking now cannot hold the bound: brake or go on, whichever peaks lower;
        reported unless that peak is within the prediction's tolerance."""
        status = (
            out.status
            if min(G, backup.G) <= target + PREDICTION_TOLERANCE * T
            else ValveStatus.CANNOT_HOLD
        )
        if G < backup.G:
            return out._replace(status=status)
        return out._replace(
            acceleration=backup.a,
            beta=BRAKE_BETA,
            power=float(st.w.dot(backup.a)) + st.b,
            active=True,
            status=status,
            predicted_peak=max(out.energy, backup.first),
        )
