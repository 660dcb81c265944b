"""The valve's kernel: the blocks and the one-sample energy prediction at a state
(docs/design.md §2, §4)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..braking import HORIZON
from ..isolation import coupling_scale, isolating_solution
from ..linalg import norm, solve
from ..system import UnderactuatedSystem
from .tuning import BRAKING_RESERVE, FAR_SAFETY, FLOW_MARGIN, PREDICTION_MARGIN

_WORLD = pin.Convention.WORLD


def energy_flow(kinetic0: float, potential0: float, kinetic1: float, potential1: float) -> float:
    """The energy rates that flow over a sample [W]: |P_u − P_g| and |P_g| at its start and
    at its end, the kinetic and the potential parts apart, since where they nearly cancel
    P_u is small while the prediction's error scales with the parts."""
    return abs(kinetic0) + abs(potential0) + abs(kinetic1) + abs(potential1)


class Prediction(NamedTuple):
    """E_u predicted over the coming sample (:meth:`Evaluator.predict`)."""

    f: float
    """The largest E_u over the sample, less the start point: the part a step changes [J]."""
    peak: float
    """max(f, E_u at the sample) [J]."""
    flow: float
    """The energy rates that flow over the sample, kinetic and potential parts apart [W]:
    the scale of the prediction's error."""


class Evaluator:
    """Per-state work of the valve, on preallocated buffers (the hot path).

    O(n) formulation: besides one CRBA for the blocks M_ua and M_uu, it needs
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
        self._rest = s._rest_scratch  # (q_a, q_u⁰) in the system's scratch buffer
        # Where U separates, U(q) − U(q_a, q_u⁰) = U(q_a*, q_u) − U(q_a*, q_u⁰) for one fixed
        # q_a* (the neutral one): one potential-energy pass instead of two.
        self._squ = s.squ
        self._q_fixed_a = s.rest_configuration(pin.neutral(s.model))  # (q_a*, ·)
        self._U_fixed_rest = float(pin.computePotentialEnergy(s.model, s.data, self._q_fixed_a))
        self._gravity_difference = s.gravity_difference  # Δg_a(q); used only where U couples
        self.gravity_separates = s.gravity_separates
        self._response = s.unactuated_response  # eq. (7)
        self.K: np.ndarray | None = None
        self.a_ref: np.ndarray | None = None

    def _coupling(
        self, q: np.ndarray, v: np.ndarray, acc_a: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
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
        return self._response(self.q, self.v, acc, self.M)[0]

    def prepare_prediction(self) -> None:
        """For many a_a: a_u(a_a) = −(K a_a + k), K = M_uu⁻¹ M_ua, k = M_uu⁻¹ nle_u (eq. 7);
        once per evaluated state."""
        if self.K is not None:
            return
        nle_u = pin.rnea(self.model, self.data, self.q, self.v, self._zeros)[self.su]
        sol = solve(self.M[self.ix_uu], np.column_stack((self.M_ua, nle_u)))
        self.K = sol[:, :-1]
        self.k = sol[:, -1]

    def isolating(self) -> np.ndarray:
        """a_iso: M_ua a = −C_ua v_a (F_u = 0), damped least squares."""
        M = self.M
        return isolating_solution(
            self.M_ua, self.C_ua_va, coupling_scale(M[self.ix_uu], M[self.ix_aa])
        )

    def far_bound(
        self, a_a: np.ndarray, P0: float, dt: float, a_u: np.ndarray, brake: float = 0.0
    ) -> tuple[float, float]:
        """An upper bound on E_u over the coming sample under constant a_a, from the start
        state alone (no end state): |P_u| ≤ |v_u| |r_u| + |P_g| with r_u = M_ua a_a + C_ua v_a
        (Cauchy–Schwarz), v_u grown by dt |a_u| and P_g by dt |a_aᵀ Δg_a|; FAR_SAFETY times
        that over dt covers what first order leaves out. Where U couples and ``brake`` > 0,
        the braking reserve of :meth:`predict` is added. Returns (bound, flow), the flow as
        :meth:`predict` would give it with P_u(dt) = P_u(0) (the braking lookahead's rough
        account uses it)."""
        # r_u: the evaluated one when a_a is the evaluated reference
        r_u = self.r[self.su] if a_a is self.a_ref else self.C_ua_va + self.M_ua @ a_a
        vu = self.v[self.su]
        speed = math.sqrt(float(vu.dot(vu))) + dt * math.sqrt(float(a_u.dot(a_u)))
        flow = speed * math.sqrt(float(r_u.dot(r_u)))
        reserve = 0.0
        if not self.gravity_separates:
            Pg_bound = abs(self.Pg) + dt * abs(float(a_a.dot(self.dga)))
            flow += Pg_bound
            if brake > 0.0:
                va = self.v[self.sa] + a_a * dt
                reserve = (
                    BRAKING_RESERVE * Pg_bound * min(math.sqrt(float(va.dot(va))) / brake, HORIZON)
                )
        Pg = self.Pg
        return self.E + FAR_SAFETY * dt * flow + reserve, energy_flow(P0 - Pg, Pg, P0 - Pg, Pg)

    def predict(self, a_a: np.ndarray, P0: float, dt: float, a_u: np.ndarray | None = None,
                heun: bool = False, brake: float = 0.0) -> Prediction:  # fmt: skip
        """Predicted E_u over [0, dt] under constant a_a.

        The state x1 at dt comes from a second-order Taylor step (a_u from eq. 7, given or
        from :meth:`prepare_prediction`), or with ``heun`` from a Heun step (a_u again at the
        Taylor end state: error O(dt³) in v instead of O(dt²), one CRBA and one RNEA more);
        where U couples, ``brake`` > 0 (|a_ref|) adds the braking reserve (BRAKING_RESERVE).
        P_u(dt) is evaluated there exactly, and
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
        if heun:
            # Heun: a_u again at the Taylor end state, then the end state under a constant jerk
            acc1 = acc.copy()
            acc1[su] = self._response(q1, v1, acc_a)[0]
            q1 = pin.integrate(m, self.q, (v + acc * (dt / 3.0) + acc1 * (dt / 6.0)) * dt)
            v1 = v + (acc + acc1) * (0.5 * dt)
        half_z, r = self._coupling(q1, v1, acc_a)
        # eq. (9) at x1: P_u = −v_uᵀ (M_ua a_a + C_ua v_a) + P_g
        P1 = -2.0 * float(half_z.dot(r))
        reserve = 0.0
        Pg1 = 0.0
        if not self.gravity_separates:
            Pg1 = float(v1[sa].dot(self._gravity_difference(q1)))
            if Pg1 > 0.0 and brake > 0.0:
                t_brake = min(norm(v1[sa]) / brake, HORIZON)
                reserve = BRAKING_RESERVE * Pg1 * t_brake
        flow = energy_flow(P0 - self.Pg, self.Pg, P1, Pg1)  # P1: the kinetic part, so far
        P1 += Pg1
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
        return Prediction(f, max(f, E0), flow)
