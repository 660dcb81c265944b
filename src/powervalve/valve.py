"""The power valve: an online filter of actuated reference accelerations that keeps the
unactuated mechanical energy E_u at or below E_umax.

Modes
-----
``"predictive"`` (default)
    The library's valve. It searches the path of accelerations
    reference (β = 1) → isolating a_iso (β = 0, F_u = 0) → energy-extracting (β = −1),
    and takes the point nearest the reference whose *predicted* E_u over the coming sample
    stays within the bound. The prediction is a second-order model of the sample
    (E_u at the start, P_u at the start, E_u at the end of a Taylor step of the full
    dynamics), so the bound holds between samples too, not only at them. Every candidate
    lies in the ball of radius max(‖a_ref‖, ‖a_iso‖): no blow-up, on any chain (M_ua
    singular or not square). See :class:`PredictiveValve`.
``"paper"``
    Eqs. (10)–(11) exactly as published. Needs a square M_ua; where M_ua is singular it
    falls back to the minimum-norm least-squares solution and reports
    ``ValveStatus.SINGULAR_COUPLING``.
``"none"``
    Passes the reference through, and still reports E_u and P_u.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .exceptions import ConfigurationError, NonFiniteError, ValveModeError
from .system import UnderactuatedSystem

DEFAULT_MODE = "predictive"
MODES = ("predictive", "paper", "none")


class ValveStatus(enum.IntEnum):
    """What the valve could do at a step."""

    OK = 0
    """The bound is expected to hold over the coming sample."""
    RECOVERING = 1
    """E_u started above E_umax; the valve holds E_u from rising while it comes down."""
    CANNOT_HOLD = 2
    """No admissible acceleration keeps E_u within the bound over this sample; the valve
    applied the one with the lowest predicted energy."""
    SINGULAR_COUPLING = 3
    """Mode "paper": M_ua is singular here, so eq. (10) used the least-squares inverse."""

    @property
    def reason(self) -> str:
        return _REASONS[self]


_REASONS = {
    ValveStatus.OK: "",
    ValveStatus.RECOVERING: "E_u is above E_umax; bringing it down",
    ValveStatus.CANNOT_HOLD: "no admissible acceleration keeps E_u within E_umax over this sample",
    ValveStatus.SINGULAR_COUPLING: "M_ua is singular; eq. (10) used its least-squares inverse",
}


@dataclass(frozen=True, slots=True)
class ValveOutput:
    """The result of one valve step.

    Attributes:
        acceleration: Planned actuated acceleration a_a* (order of ``system.actuated``)
            [m/s² or rad/s²].
        beta: The valve's β. Mode "paper": eq. (10). Mode "predictive": the position on the
            path reference (1) → isolating (0) → extracting (−1).
        power: P_u = dE_u/dt after the valve, at the sample [W].
        power_limit: P_umax = (E_umax − E_u(k)) / T_s, eq. (11) [W].
        energy: E_u(k) at the sample [J].
        active: The valve changed the reference.
        reference_power: P_u the reference would have given [W].
        status: Whether the bound could be held; see :class:`ValveStatus`.
        predicted_peak: Mode "predictive": the predicted largest E_u over the coming sample
            [J]; NaN for other modes.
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
        """True unless the valve reported that it could not hold the bound."""
        return self.status is not ValveStatus.CANNOT_HOLD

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
    ) -> None:
        self.system = system
        self.energy_limit = _positive("energy_limit", energy_limit, "J")
        self.dt = _positive("dt", dt, "s")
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
        self._step = {"predictive": self._predictive, "paper": self._paper, "none": self._none}[mode]

    def __repr__(self) -> str:
        return (
            f"PowerValve(mode={self.mode!r}, energy_limit={self.energy_limit}, dt={self.dt}, "
            f"system={self.system!r})"
        )

    def filter(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray) -> ValveOutput:
        """Filter the reference actuated acceleration at state (q, v).

        Args:
            q: Configuration, shape (nq,).
            v: Velocity, shape (nv,).
            a_ref: Reference accelerations of the actuated joints, shape (n_a,), in the
                order of ``system.actuated`` [m/s² or rad/s²].

        Raises:
            ShapeError, NonFiniteError: Bad input (never for a state the valve cannot
                handle: that is reported in the output's ``status``).
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        a_ref = np.asarray(a_ref, dtype=float)
        s = self.system
        if q.shape != (s.nq,) or v.shape != (s.nv,) or a_ref.shape != (s.n_a,):
            s.check_state(q, v)
            s.check_actuated(a_ref)
        if not (math.isfinite(q.sum()) and math.isfinite(v.sum()) and math.isfinite(a_ref.sum())):
            raise NonFiniteError("q, v and a_ref must be finite", "q/v/a_ref")
        return self._step(q, v, a_ref)

    # ------------------------------------------------------------------ modes
    def _none(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray) -> ValveOutput:
        ev = self._ev
        ev.evaluate(q, v)
        P = float(ev.w @ a_ref) + ev.b
        return ValveOutput(
            a_ref.copy(), 1.0, P, (self.energy_limit - ev.E) / self.dt, ev.E, False, P
        )

    def _paper(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray) -> ValveOutput:
        ev = self._ev
        ev.evaluate(q, v)
        E = ev.E
        P_max = (self.energy_limit - E) / self.dt  # eq. (11)
        # eq. (9): the paper's P_u = v_uᵀ F_u (it has no gravity-coupling term P_g)
        P_paper = float(ev.w @ a_ref) + ev.b - ev.Pg
        P_ref = P_paper + ev.Pg
        if not P_paper > P_max:  # eq. (10), "otherwise" branch
            return ValveOutput(a_ref.copy(), 1.0, P_ref, P_max, E, False, P_ref)
        beta = P_max / P_paper  # eq. (10)
        status = ValveStatus.OK
        rhs = ev.C_ua @ ev.va
        try:
            x = np.linalg.solve(ev.M_ua, rhs)  # M_ua⁻¹ C_ua v_a
            ok = bool(np.all(np.isfinite(x))) and _well_conditioned(ev.M_ua, x, rhs)
        except np.linalg.LinAlgError:
            ok = False
        if not ok:
            x = np.linalg.lstsq(ev.M_ua, rhs, rcond=1e-10)[0]
            status = ValveStatus.SINGULAR_COUPLING
        a = beta * a_ref + (beta - 1.0) * x  # eq. (10)
        P = float(ev.w @ a) + ev.b
        return ValveOutput(a, beta, P, P_max, E, True, P_ref, status)

    def _predictive(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray) -> ValveOutput:
        ev = self._ev
        ev.evaluate(q, v)
        E0 = ev.E
        E_max = self.energy_limit
        dt = self.dt
        P_max = (E_max - E0) / dt
        w, b = ev.w, ev.b
        P_ref = float(w @ a_ref) + b
        ev.prepare_prediction()
        peak_ref = ev.peak(a_ref, P_ref, dt)
        above = E0 > E_max
        if not above and peak_ref <= E_max:
            return ValveOutput(a_ref.copy(), 1.0, P_ref, P_max, E0, False, P_ref, ValveStatus.OK, peak_ref)

        # The isolating acceleration: F_u = 0 (least squares, minimum norm).
        a_iso = ev.isolating()
        # Never leave the ball of radius max(|a_ref|, |a_iso|).
        R = max(float(np.linalg.norm(a_ref)), float(np.linalg.norm(a_iso)))
        target = E_max if not above else E0  # never rise; below the limit, stay below it
        P_iso = float(w @ a_iso) + b
        peak_iso = ev.peak(a_iso, P_iso, dt)

        if not above and peak_iso <= target:
            # Largest beta in [0, 1] on a_iso + beta (a_ref - a_iso) whose peak fits.
            beta, a, P, pk = _largest_feasible(
                ev, a_iso, a_ref, P_iso, P_ref, peak_iso, peak_ref, target, dt
            )
            return ValveOutput(a, beta, P, P_max, E0, True, P_ref, ValveStatus.OK, pk)

        # Extract energy: toward the point of the ball that minimises P_u.
        wn = float(np.linalg.norm(w))
        if wn > 1e-300 and R > 0.0:
            a_ext = w * (-R / wn)
            P_ext = float(w @ a_ext) + b
            peak_ext = ev.peak(a_ext, P_ext, dt)
        else:
            a_ext, P_ext, peak_ext = a_iso, P_iso, peak_iso
        status = ValveStatus.RECOVERING if above else ValveStatus.OK
        if above:
            # Above the limit: extract as fast as the ball allows, while E_u comes down.
            best = min(
                ((peak_ext, 1.0), (peak_iso, 0.0), (peak_ref, -1.0)), key=lambda t: t[0]
            )
            if best[0] > E0:
                status = ValveStatus.CANNOT_HOLD
            pk, which = best
            if which == 1.0:
                a, P, beta = a_ext.copy(), P_ext, -1.0
            elif which == 0.0:
                a, P, beta = a_iso, P_iso, 0.0
            else:
                a, P, beta = a_ref.copy(), P_ref, 1.0
            return ValveOutput(a, beta, P, P_max, E0, beta != 1.0, P_ref, status, pk)
        if peak_ext <= target:
            # Smallest extraction gamma in [0, 1] on a_iso + gamma (a_ext - a_iso) that fits.
            g, a, P, pk = _largest_feasible(
                ev, a_ext, a_iso, P_ext, P_iso, peak_ext, peak_iso, target, dt
            )
            return ValveOutput(a, -(1.0 - g), P, P_max, E0, True, P_ref, status, pk)
        # Nothing fits: take the candidate with the lowest predicted peak, and say so.
        pk, beta, a, P = min(
            ((peak_ext, -1.0, a_ext, P_ext), (peak_iso, 0.0, a_iso, P_iso)), key=lambda t: t[0]
        )
        return ValveOutput(
            np.array(a), beta, P, P_max, E0, True, P_ref, ValveStatus.CANNOT_HOLD, pk
        )


def _largest_feasible(
    ev: _Evaluator,
    a_lo: np.ndarray,
    a_hi: np.ndarray,
    P_lo: float,
    P_hi: float,
    peak_lo: float,
    peak_hi: float,
    target: float,
    dt: float,
    iterations: int = 3,
) -> tuple[float, np.ndarray, float, float]:
    """Largest s in [0, 1] with peak(a_lo + s (a_hi − a_lo)) ≤ target, given peak_lo ≤ target
    < peak_hi. Regula falsi on the nearly linear peak(s); returns (s, a, P, peak)."""
    s_lo, s_hi = 0.0, 1.0
    f_lo, f_hi = peak_lo - target, peak_hi - target
    best = (0.0, a_lo, P_lo, peak_lo)
    d = a_hi - a_lo
    dP = P_hi - P_lo
    for _ in range(iterations):
        s = s_lo + (s_hi - s_lo) * (-f_lo) / (f_hi - f_lo) if f_hi > f_lo else s_lo
        # a hair inside, so the accepted side is reached in few iterations
        s = s_lo + 0.999 * (s - s_lo)
        if s <= s_lo:
            break
        a = a_lo + s * d
        P = P_lo + s * dP
        pk = ev.peak(a, P, dt)
        f = pk - target
        if f <= 0.0:
            best = (s, a, P, pk)
            s_lo, f_lo = s, f
            if f > -1e-6 * abs(target):
                break
        else:
            s_hi, f_hi = s, f
    s, a, P, pk = best
    return s, np.array(a, dtype=float), P, pk


def _well_conditioned(A: np.ndarray, x: np.ndarray, rhs: np.ndarray) -> bool:
    """Reciprocal condition estimate of A above 1e-10 (1-norm, from the solved system)."""
    n = A.shape[0]
    if n == 1:
        return abs(A[0, 0]) > 1e-300 and abs(x[0]) < 1e300
    try:
        inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return False
    cond = np.abs(A).sum(axis=0).max() * np.abs(inv).sum(axis=0).max()
    return bool(np.isfinite(cond) and cond < 1e10)


class _Evaluator:
    """Per-state work of the valve, on preallocated buffers (the hot path)."""

    def __init__(self, system: UnderactuatedSystem) -> None:
        s = system
        self.s = s
        self.model, self.data = s.model, s.data
        self._a_full = np.zeros(s.nv)
        self._qr = np.zeros(s.nq)
        self.gravity_separates = _gravity_separates(s)

    def evaluate(self, q: np.ndarray, v: np.ndarray) -> None:
        """Compute E_u, w, b and the blocks the modes need at (q, v)."""
        s, m, d = self.s, self.model, self.data
        M = pin.crba(m, d, q)
        C = pin.computeCoriolisMatrix(m, d, q, v)
        self.q, self.v = q, v
        self.M, self.C = M, C
        va = v[s.sa]
        vu = v[s.su]
        self.va, self.vu = va, vu
        M_ua = M[s.ix_ua]
        C_ua = C[s.ix_ua]
        self.M_ua, self.C_ua = M_ua, C_ua
        qr = self._qr
        qr[:] = q
        qr[s.squ] = s.q_rest_u
        if self.gravity_separates:
            Pg = 0.0
        else:
            g = pin.computeGeneralizedGravity(m, d, q)[s.sa].copy()
            g0 = pin.computeGeneralizedGravity(m, d, qr)[s.sa]
            Pg = float(va @ (g - g0))
        self.Pg = Pg
        # eq. (3) generalised: E_u = ½ v_uᵀ M_uu v_u + U(q) − U(q_a, q_u⁰)
        U = pin.computePotentialEnergy(m, d, q)
        U0 = pin.computePotentialEnergy(m, d, qr)
        self.E = 0.5 * float(vu @ M[s.ix_uu] @ vu) + U - U0
        # eq. (9): P_u = v_uᵀ F_u + P_g = wᵀ a_a + b
        self.w = -(vu @ M_ua)
        self.b = -float(vu @ (C_ua @ va)) + Pg

    def prepare_prediction(self) -> None:
        """a_u(a_a) = −(K a_a + k) with K = M_uu⁻¹ M_ua, k = M_uu⁻¹ nle_u  (eq. 7)."""
        s, m, d = self.s, self.model, self.data
        a = self._a_full
        a[:] = 0.0
        nle_u = pin.rnea(m, d, self.q, self.v, a)[s.su]
        # rnea does not touch data.M / data.C, so the blocks are still this state's
        rhs = np.column_stack((self.M_ua, nle_u))
        sol = np.linalg.solve(self.M[s.ix_uu], rhs)
        self.K = sol[:, :-1]
        self.k = sol[:, -1]

    def isolating(self) -> np.ndarray:
        """a_iso: least-squares solution of M_ua a = −C_ua v_a (F_u = 0)."""
        return np.linalg.lstsq(self.M_ua, -(self.C_ua @ self.va), rcond=1e-10)[0]

    def peak(self, a_a: np.ndarray, P0: float, dt: float) -> float:
        """Predicted largest E_u over [0, dt] under constant a_a.

        E_u(dt) from a second-order Taylor step of the full state; the peak of the
        quadratic through E_u(0), P_u(0) and E_u(dt).
        """
        s, m, d = self.s, self.model, self.data
        acc = self._a_full
        acc[s.sa] = a_a
        acc[s.su] = -(self.K @ a_a + self.k)
        v = self.v
        q1 = pin.integrate(m, self.q, v * dt + acc * (0.5 * dt * dt))
        v1 = v + acc * dt
        M1 = pin.crba(m, d, q1)
        vu1 = v1[s.su]
        qr = self._qr
        qr[:] = q1
        qr[s.squ] = s.q_rest_u
        E1 = (
            0.5 * float(vu1 @ M1[s.ix_uu] @ vu1)
            + pin.computePotentialEnergy(m, d, q1)
            - pin.computePotentialEnergy(m, d, qr)
        )
        E0 = self.E
        c = (E1 - E0 - P0 * dt) / (dt * dt)  # E(τ) ≈ E0 + P0 τ + c τ²
        peak = max(E0, E1)
        if c < 0.0 and P0 > 0.0:
            tau = -P0 / (2.0 * c)
            if tau < dt:
                peak = max(peak, E0 - P0 * P0 / (4.0 * c))
        return peak


def _gravity_separates(system: UnderactuatedSystem, samples: int = 6) -> bool:
    """True when g_a does not depend on q_u (U = U_a + U_u), so P_g ≡ 0.

    Checked at random configurations, to 1e-12 of the gravity scale.
    """
    m, d = system.model, system.data
    rng = np.random.default_rng(12345)
    for _ in range(samples):
        q = pin.randomConfiguration(m, -np.pi * np.ones(m.nq), np.pi * np.ones(m.nq))
        q = _finite_configuration(m, q, rng)
        g = pin.computeGeneralizedGravity(m, d, q)[system.sa].copy()
        g0 = pin.computeGeneralizedGravity(m, d, system.rest_configuration(q))[system.sa]
        scale = 1e-12 * max(1.0, float(np.max(np.abs(g))))
        if np.max(np.abs(g - g0), initial=0.0) > scale:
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
