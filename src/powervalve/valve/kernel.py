"""The valve's kernel: the blocks and the one-sample energy prediction at a state
(docs/design.md §2, §4)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..model.equilibrium import STEP_TOLERANCE
from ..model.held_dynamics import HeldDynamics
from ..model.integrate import integrator
from ..model.isolation import coupling_scale, isolating_solution
from ..model.linalg import norm, solve
from ..model.system import UnderactuatedSystem
from .lookahead import HORIZON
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


class Energetics(NamedTuple):
    """E_u and P_u of the reference at one state (:meth:`Evaluator.energy_power`): what
    modes "paper" and "none" need."""

    q: np.ndarray
    v: np.ndarray
    a_ref: np.ndarray | None
    E: float
    """E_u [J] (over an uncertainty box: the largest vertex energy)."""
    Pg: float
    """P_g = v_aᵀ Δg_a [W] (zero where U separates)."""
    P_ref: float
    """P_u of the reference [W] (of a_a = 0 when a_ref is None)."""
    P_paper: float
    """P_ref − P_g: eq. (9) as published [W]."""
    r: np.ndarray
    """M_:a a_ref + C(q, v) [v_a; 0] (all rows; its u-rows are M_ua a_ref + C_ua v_a)."""
    dga: np.ndarray | None
    """Δg_a = g_a(q) − g_a(q_a, q_u⁰) where U couples, else None."""


class State(NamedTuple):
    """Everything the default valve's step reads at the evaluated state
    (:meth:`Evaluator.evaluate`): :class:`Energetics` and the blocks from the CRBA."""

    q: np.ndarray
    v: np.ndarray
    a_ref: np.ndarray | None
    E: float
    Pg: float
    P_ref: float
    P_paper: float
    r: np.ndarray
    dga: np.ndarray | None
    M: np.ndarray
    """M(q) (its upper triangle at least holds the full blocks the valve reads)."""
    M_ua: np.ndarray
    C_ua_va: np.ndarray
    """C_ua v_a."""
    w: np.ndarray
    """P_u = wᵀ a_a + b: w = −M_uaᵀ v_u."""
    b: float
    """b = −v_uᵀ C_ua v_a + P_g."""
    members: tuple[State, ...] = ()
    """Over an uncertainty box: the state of each vertex model (:mod:`.ensemble`)."""


class Response(NamedTuple):
    """Eq. (7) at a state as an affine map, for many a_a: a_u = −(K a_a + k),
    K = M_uu⁻¹ M_ua, k = M_uu⁻¹ nle_u (:meth:`Evaluator.response`)."""

    K: np.ndarray
    k: np.ndarray
    members: tuple[Response, ...] = ()
    """Over an uncertainty box: the map of each vertex model."""


#: How :meth:`Evaluator.predict` gets the end state: a second-order Taylor step, or Heun's.
TAYLOR, HEUN = "taylor", "heun"


class Evaluator:
    """Per-state work of the valve, on preallocated buffers (the hot path). Its results are
    returned (:class:`State`, :class:`Energetics`, :class:`Prediction`), never stored.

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
        self._integrate = integrator(s.model)  # q + dq where nq = nv (the same bits)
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
        self._energy = s.energy_from  # E_u from its kinetic part
        # ... in one potential-energy pass where U separates (modes "paper" and "none")
        self._energy_alone = s.energy_from_separated if s.gravity_separates else s.energy_from
        self._gravity_difference = s.gravity_difference  # Δg_a(q); used only where U couples
        # at predicted states, a moving equilibrium from a follower: the system's tracker
        # follows the measured states alone (a prediction past a fold would move it)
        self._follower = s.equilibrium_follower(STEP_TOLERANCE)  # None: a fixed reference
        self.gravity_separates = s.gravity_separates
        self._response = s.unactuated_response  # eq. (7)
        # with armature, E_u without M from the kernel that adds it itself (Pinocchio 4.1's
        # kinetic energy misplaces the armature after a joint with nq ≠ nv)
        self._armature_energy = HeldDynamics(s).energy if np.any(s.model.armature) else None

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

    def _gravity(self, q: np.ndarray, v: np.ndarray) -> tuple[float, np.ndarray | None]:
        """(P_g, Δg_a) where U couples: P_g = v_aᵀ Δg_a, Δg_a = g_a(q) − g_a(q_a, q_u⁰) (two
        gravity passes)."""
        dga = self._gravity_difference(q)
        return float(v[self.sa].dot(dga)), dga

    def _predicted_gravity_difference(self, q1: np.ndarray) -> np.ndarray:
        """Δg_a at a predicted state, the moving equilibrium followed from the measured one."""
        follower = self._follower
        if follower is None:
            return self._gravity_difference(q1)
        follower.restart()
        return self._gravity_difference(q1, None, follower.posture(q1))

    def evaluate(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray | None = None) -> State:
        """E_u at (q, v), P_u of the reference a_ref (zeros when None), and the blocks.

        Two RNEA passes, the CRBA and two potential-energy passes (plus two gravity passes
        where U couples q_a and q_u). :meth:`energy_power` does without the CRBA.
        """
        if a_ref is None:
            acc = self._zeros
        else:
            acc = self._acc_a
            acc[self.sa] = a_ref
        half_z, r = self._coupling(q, v, acc)  # r = M_:a a_ref + C(q, v) y
        P_paper = -2.0 * float(half_z.dot(r))
        Pg, dga = (0.0, None) if self.gravity_separates else self._gravity(q, v)
        # the WORLD convention leaves the joint placements at q in data (same cost, same M)
        M = pin.crba(self.model, self.data, q, _WORLD)
        M_ua, C_ua_va, w, b, kinetic = self._blocks(M, v, r, a_ref, Pg)
        E = self._energy(kinetic, q, True)  # eq. (3) generalised, from the CRBA's placements
        return State(q, v, a_ref, E, Pg, P_paper + Pg, P_paper, r, dga, M, M_ua, C_ua_va, w, b)

    def _blocks(self, M: np.ndarray, v: np.ndarray, r: np.ndarray, a_ref: np.ndarray | None,
                Pg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:  # fmt: skip
        """(M_ua, C_ua v_a, w, b, T_u): P_u = wᵀ a_a + b with w = −M_uaᵀ v_u,
        b = −v_uᵀ C_ua v_a + P_g, and T_u = ½ v_uᵀ M_uu v_u."""
        su = self.su
        M_ua = M[self.ix_ua]
        vu = v[su]
        Cy = r[su]
        if a_ref is not None:
            Cy = Cy - M_ua.dot(a_ref)
        y = vu.dot(M[su])  # one product gives v_uᵀ M_ua (at sa) and v_uᵀ M_uu (at su)
        return M_ua, Cy, -y[self.sa], Pg - float(vu.dot(Cy)), 0.5 * float(y[su].dot(vu))

    def energy_power(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray) -> Energetics:
        """E_u and P_u(a_ref) alone, without the CRBA (modes "paper" and "none").

        The kinetic energy T(½ z) = ¼ T_u comes from the body velocities that the second
        RNEA pass leaves in ``data``, and where U separates the potential part needs one
        pass; :meth:`blocks` can follow.
        """
        acc = self._acc_a
        acc[self.sa] = a_ref
        half_z, r = self._coupling(q, v, acc)  # its last pass leaves the velocities of ½ z
        P_paper = -2.0 * float(half_z.dot(r))
        Pg, dga = (0.0, None) if self.gravity_separates else self._gravity(q, v)
        if self._armature_energy is None:
            E = self._energy_alone(4.0 * pin.computeKineticEnergy(self.model, self.data), q)
        else:
            E = self._armature_energy(q, v)
        return Energetics(q, v, a_ref, E, Pg, P_paper + Pg, P_paper, r, dga)

    def blocks(self, e: Energetics) -> State:
        """The :class:`State` of an :class:`Energetics`: the CRBA and what follows from it."""
        M = pin.crba(self.model, self.data, e.q)
        M_ua, C_ua_va, w, b, _ = self._blocks(M, e.v, e.r, e.a_ref, e.Pg)
        return State(*e, M, M_ua, C_ua_va, w, b)

    def unactuated(self, st: State, a_a: np.ndarray) -> np.ndarray:
        """a_u = −M_uu⁻¹ (M_ua a_a + nle_u) (eq. 7) at the state for one a_a: one RNEA pass."""
        acc = self._acc_a
        acc[self.sa] = a_a
        return self._response(st.q, st.v, acc, st.M)[0]

    def response(self, st: State) -> Response:
        """Eq. (7) at the state as an affine map in a_a (for many a_a): one RNEA pass and a
        solve with n_a + 1 right-hand sides."""
        nle_u = pin.rnea(self.model, self.data, st.q, st.v, self._zeros)[self.su]
        sol = solve(st.M[self.ix_uu], np.column_stack((st.M_ua, nle_u)))
        return Response(sol[:, :-1], sol[:, -1])

    def isolating(self, st: State) -> np.ndarray:
        """a_iso: M_ua a = −C_ua v_a (F_u = 0), damped least squares."""
        M = st.M
        return isolating_solution(st.M_ua, st.C_ua_va, coupling_scale(M[self.ix_uu], M[self.ix_aa]))

    def far_bound(self, st: State, a_a: np.ndarray, P0: float, dt: float, a_u: np.ndarray,
                  brake: float = 0.0) -> tuple[float, float]:  # fmt: skip
        """An upper bound on E_u over the coming sample under constant a_a, from the start
        state alone (no end state): |P_u| ≤ |v_u| |r_u| + |P_g| with r_u = M_ua a_a + C_ua v_a
        (Cauchy–Schwarz), v_u grown by dt |a_u| and P_g by dt |a_aᵀ Δg_a|; FAR_SAFETY times
        that over dt covers what first order leaves out. Where U couples and ``brake`` > 0,
        the braking reserve of :meth:`predict` is added. Returns (bound, flow), the flow as
        :meth:`predict` would give it with P_u(dt) = P_u(0) (the braking lookahead's rough
        account uses it)."""
        # r_u: the evaluated one when a_a is the evaluated reference
        r_u = st.r[self.su] if a_a is st.a_ref else st.C_ua_va + st.M_ua.dot(a_a)
        vu = st.v[self.su]
        speed = math.sqrt(float(vu.dot(vu))) + dt * math.sqrt(float(a_u.dot(a_u)))
        flow = speed * math.sqrt(float(r_u.dot(r_u)))
        reserve = 0.0
        Pg = st.Pg
        if st.dga is not None:
            Pg_bound = abs(Pg) + dt * abs(float(a_a.dot(st.dga)))
            flow += Pg_bound
            if brake > 0.0:
                va = st.v[self.sa] + a_a * dt
                reserve = (
                    BRAKING_RESERVE * Pg_bound * min(math.sqrt(float(va.dot(va))) / brake, HORIZON)
                )
        return st.E + FAR_SAFETY * dt * flow + reserve, energy_flow(P0 - Pg, Pg, P0 - Pg, Pg)

    def predict(self, st: State, a_a: np.ndarray, P0: float, dt: float,
                a_u: np.ndarray | Response, method: str = TAYLOR,
                brake: float = 0.0) -> Prediction:  # fmt: skip
        """Predicted E_u over [0, dt] under constant a_a, from the state ``st``.

        The state x1 at dt comes from a second-order Taylor step (a_u from eq. 7: given, or
        from the state's :class:`Response`), or with ``method`` HEUN from a Heun step (a_u
        again at the Taylor end state: error O(dt³) in v instead of O(dt²), one CRBA and one
        RNEA more); where U couples, ``brake`` > 0 (|a_ref|) adds the braking reserve
        (BRAKING_RESERVE). P_u(dt) is evaluated there exactly, and
        E_u(dt) = E0 + ½ dt (P0 + P1) (trapezoid rule, error O(dt³)). P_u(τ) is taken
        linear in between, so E_u(τ) is the quadratic with E(0) = E0, Ė(0) = P0,
        Ė(dt) = P1. ``peak`` is its largest value on [0, dt]; ``f`` the same without the
        start point E0 (the part the valve can still change).
        """
        sa, su, m = self.sa, self.su, self.model
        acc = self._acc
        acc[sa] = a_a
        acc[su] = -(a_u.K.dot(a_a) + a_u.k) if isinstance(a_u, Response) else a_u
        v = st.v
        integrate = self._integrate
        q1 = integrate(m, st.q, (v + acc * (0.5 * dt)) * dt)
        v1 = v + acc * dt
        acc_a = self._acc_a
        acc_a[sa] = a_a
        if method == HEUN:
            # Heun: a_u again at the Taylor end state, then the end state under a constant jerk
            acc1 = acc.copy()
            acc1[su] = self._response(q1, v1, acc_a)[0]
            q1 = integrate(m, st.q, (v + acc * (dt / 3.0) + acc1 * (dt / 6.0)) * dt)
            v1 = v + (acc + acc1) * (0.5 * dt)
        half_z, r = self._coupling(q1, v1, acc_a)
        # eq. (9) at x1: P_u = −v_uᵀ (M_ua a_a + C_ua v_a) + P_g
        P1 = -2.0 * float(half_z.dot(r))
        reserve = 0.0
        Pg1 = 0.0
        if st.dga is not None:
            Pg1 = float(v1[sa].dot(self._predicted_gravity_difference(q1)))
            if Pg1 > 0.0 and brake > 0.0:
                t_brake = min(norm(v1[sa]) / brake, HORIZON)
                reserve = BRAKING_RESERVE * Pg1 * t_brake
        Pg0 = st.Pg
        flow = energy_flow(P0 - Pg0, Pg0, P1, Pg1)  # P1: the kinetic part, so far
        P1 += Pg1
        E0 = st.E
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
