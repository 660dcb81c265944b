"""The planner's model of the mechanism: held actuated accelerations and eq. (7), as a
crocoddyl differential action model with constraints (mim-solvers' CSQP reads them).

State x = (q, v) on the configuration manifold (``crocoddyl.StateMultibody``, so joints
with nq ≠ nv work); control u = a_a, the actuated accelerations. The unactuated joints
follow eq. (7), a_u = −M_uu⁻¹ (M_ua a_a + nle_u). Its derivatives come from Pinocchio's
RNEA derivatives at the full acceleration a = [a_a; a_u]: the u-rows of
rnea(q, v, a) = τ vanish, so

    ∂a_u/∂x = −M_uu⁻¹ ∂τ_u/∂x,    ∂a_u/∂a_a = −M_uu⁻¹ M_ua.

Constraint rows of a running node: E_u ≤ bound (eq. 4), then |a_a| ≤ acceleration limit,
then |v_a| ≤ velocity limit, each only when given. The energy's gradient is

    ∂E_u/∂q = C(q, ṽ)ᵀ ṽ + g(q) − [g_a(q_a, q_u⁰); 0],   ∂E_u/∂v = [0; M_uu v_u],

with ṽ = [0; v_u] (∂(½ ṽᵀ M ṽ)/∂q = C(q, ṽ)ᵀ ṽ for Pinocchio's Christoffel C). The
terminal node's rows are equalities: the target configuration and rest,
pin.difference(q_goal, q) = 0 and v = 0, declared as ``ng`` rows with equal bounds (CSQP
of mim-solvers 0.3 ignores crocoddyl's terminal-only ``ng_T`` rows).

crocoddyl calls these methods from C++: an exception escaping them would abort the
process, so each method catches everything, records it on the model (``error``) and
returns NaN, which fails the solve; the planner raises the recorded error.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from ..model.linalg import solve
from ..model.system import UnderactuatedSystem
from .backend import crocoddyl


class _Guarded:
    """crocoddyl calls ``calc`` and ``calcDiff`` from C++: an exception escaping them would
    abort the process. These run the model's ``_calc`` / ``_calc_diff`` and, on any error,
    record it on the model (``error``, the first one) and return NaN, which fails the solve;
    the planner then raises the recorded error."""

    system: UnderactuatedSystem
    error: BaseException | None

    def calc(self, data: Any, x: np.ndarray, u: np.ndarray | None = None) -> None:
        try:
            self._calc(data, x, u)
        except BaseException as exc:  # noqa: BLE001  (must not reach C++)
            self._fail(data, exc)

    def calcDiff(self, data: Any, x: np.ndarray, u: np.ndarray | None = None) -> None:  # noqa: N802
        try:
            self._calc_diff(data, x, u)
        except BaseException as exc:  # noqa: BLE001
            self._fail(data, exc)

    def _calc(self, data: Any, x: np.ndarray, u: np.ndarray | None) -> None:
        raise NotImplementedError

    def _calc_diff(self, data: Any, x: np.ndarray, u: np.ndarray | None) -> None:
        raise NotImplementedError

    def _fail(self, data: Any, exc: BaseException) -> None:
        if self.error is None:
            self.error = exc
        data.xout = np.full(self.system.nv, np.nan)
        data.cost = float("nan")


class HeldAccelerationModel(_Guarded, crocoddyl.DifferentialActionModelAbstract):  # type: ignore[misc]
    """A running node: control a_a, cost ½ w Σ (a_j / s_j)², and the constraint rows above.

    Args:
        system: The mechanism.
        state: Its ``crocoddyl.StateMultibody``.
        energy_bound: The planned bound on E_u [J] (E_umax less the planner's margin).
        acceleration_limit: Per actuated velocity coordinate [m/s², rad/s²], or None.
        velocity_limit: Per actuated velocity coordinate [m/s, rad/s], or None.
        scale: s_j, the acceleration scale of the cost (the limit, where given).
        weight: w of the cost.
    """

    def __init__(
        self,
        system: UnderactuatedSystem,
        state: crocoddyl.StateMultibody,
        energy_bound: float,
        acceleration_limit: np.ndarray | None,
        velocity_limit: np.ndarray | None,
        scale: np.ndarray,
        weight: float,
    ) -> None:
        n_a = system.n_a
        rows_a = 0 if acceleration_limit is None else n_a
        rows_v = 0 if velocity_limit is None else n_a
        ng = 1 + rows_a + rows_v
        crocoddyl.DifferentialActionModelAbstract.__init__(self, state, n_a, 1, ng, 0)
        lb = [np.array([-np.inf])]
        ub = [np.array([float(energy_bound)])]
        for limit in (acceleration_limit, velocity_limit):
            if limit is not None:
                lb.append(-limit)
                ub.append(limit)
        self.g_lb = np.concatenate(lb)
        self.g_ub = np.concatenate(ub)
        self.system = system
        self.model = system.model
        self.data_pin = self.model.createData()  # the planner's own, apart from the system's
        self.error: BaseException | None = None
        self._rows_a, self._rows_v = rows_a, rows_v
        self._cost_w = weight / np.asarray(scale, dtype=float) ** 2  # ½ Σ w_j a_j²
        self._acc = np.zeros(system.nv)
        self._v_tilde = np.zeros(system.nv)
        nv = system.nv
        self._Fx = np.zeros((nv, 2 * nv))
        self._Fu = np.zeros((nv, n_a))
        self._Fu[system.sa] = np.eye(n_a)
        self._Gx = np.zeros((ng, 2 * nv))
        self._Gu = np.zeros((ng, n_a))
        if rows_a:
            self._Gu[1 : 1 + n_a] = np.eye(n_a)
        if rows_v:
            # v_a sits at nv + idx_a in x's tangent
            for i, j in enumerate(system.idx_a):
                self._Gx[1 + rows_a + i, nv + j] = 1.0
        self._Luu = np.diag(self._cost_w)

    # ------------------------------------------------------------------ the work
    def _calc(
        self, data: crocoddyl.DifferentialActionDataAbstract, x: np.ndarray, u: np.ndarray | None
    ) -> None:
        s, d = self.system, self.data_pin
        q, v = x[: s.nq], x[s.nq :]
        u = np.zeros(s.n_a) if u is None else u
        acc = self._acc
        acc[s.sa] = u
        acc[s.su] = 0.0
        acc[s.su], M = s.unactuated_response(q, v, acc, data=d)  # eq. (7)
        data.xout = acc
        data.cost = 0.5 * float(self._cost_w.dot(u * u))
        g = data.g
        g[0] = s.energy(q, v, M)  # eq. (3) generalised
        if self._rows_a:
            g[1 : 1 + s.n_a] = u
        if self._rows_v:
            g[1 + self._rows_a :] = v[s.sa]
        data.g = g

    def _calc_diff(
        self, data: crocoddyl.DifferentialActionDataAbstract, x: np.ndarray, u: np.ndarray | None
    ) -> None:
        s, m, d = self.system, self.model, self.data_pin
        nv = s.nv
        q, v = x[: s.nq], x[s.nq :]
        u = np.zeros(s.n_a) if u is None else u
        acc = self._acc
        acc[s.sa] = u
        acc[s.su] = np.asarray(data.xout)[s.su]  # from calc at the same (x, u)
        dtau_dq, dtau_dv, M = pin.computeRNEADerivatives(m, d, q, v, acc)
        M_uu, M_ua = M[s.ix_uu], M[s.ix_ua]
        sol = -solve(M_uu, np.hstack((dtau_dq[s.su], dtau_dv[s.su], M_ua)))
        Fx, Fu = self._Fx, self._Fu
        Fx[s.su] = sol[:, : 2 * nv]
        Fu[s.su] = sol[:, 2 * nv :]
        data.Fx = Fx
        data.Fu = Fu
        data.Lu = self._cost_w * u
        data.Luu = self._Luu
        Gx = self._Gx
        Gx[0] = energy_gradient(s, q, v, self._v_tilde, M_uu)
        data.Gx = Gx
        data.Gu = self._Gu


class TargetAtRestModel(_Guarded, crocoddyl.DifferentialActionModelAbstract):  # type: ignore[misc]
    """The terminal node: the target at rest.

    Equality rows: S · pin.difference(q_goal, q) = 0 and S · v = 0, where S selects the
    actuated coordinates and the unactuated directions P in which gravity holds the rest
    posture (see :func:`powervalve.plan.goal.rest_posture`). Along the other
    unactuated directions (a horizontal passive joint) position is free, and rest is the
    inequality row E_u ≤ E_goal + slack: an equality v_u = 0 there has a rank-deficient
    Jacobian (the linearisation at rest cannot reach it), which stalls the solver.
    """

    def __init__(self, system: UnderactuatedSystem, state: crocoddyl.StateMultibody, q_goal: np.ndarray,
                 held: np.ndarray, goal_energy: float, slack: float) -> None:  # fmt: skip
        nv = system.nv
        S = np.zeros((system.n_a + held.shape[0], nv))
        S[: system.n_a][np.arange(system.n_a), system.idx_a] = 1.0
        S[system.n_a :][:, system.idx_u] = held
        free = held.shape[0] < system.n_u
        rows = 2 * S.shape[0] + int(free)
        crocoddyl.DifferentialActionModelAbstract.__init__(self, state, system.n_a, 1, rows, 0)
        lb, ub = np.zeros(rows), np.zeros(rows)
        if free:
            lb[-1], ub[-1] = -np.inf, goal_energy + slack
        self.g_lb, self.g_ub = lb, ub
        self.system = system
        self.q_goal = np.array(q_goal, dtype=float)
        self.error: BaseException | None = None
        self._S, self._free = S, free
        self._g = np.zeros(rows)
        self._Gx = np.zeros((rows, 2 * nv))
        k = S.shape[0]
        self._Gx[k : 2 * k, nv:] = S
        self._v_tilde = np.zeros(nv)

    def _calc(
        self, data: crocoddyl.DifferentialActionDataAbstract, x: np.ndarray, u: np.ndarray | None
    ) -> None:
        s, k = self.system, self._S.shape[0]
        q, v = x[: s.nq], x[s.nq :]
        g = self._g
        g[:k] = self._S.dot(pin.difference(s.model, self.q_goal, q))
        g[k : 2 * k] = self._S.dot(v)
        if self._free:
            g[-1] = s.energy(q, v)
        data.g = g
        data.cost = 0.0
        data.xout = np.zeros(s.nv)

    def _calc_diff(
        self, data: crocoddyl.DifferentialActionDataAbstract, x: np.ndarray, u: np.ndarray | None
    ) -> None:
        s, k = self.system, self._S.shape[0]
        q, v = x[: s.nq], x[s.nq :]
        self._Gx[:k, : s.nv] = self._S.dot(pin.dDifference(s.model, self.q_goal, q, pin.ARG1))
        if self._free:
            self._Gx[-1] = energy_gradient(s, q, v, self._v_tilde)
        data.Gx = self._Gx


def energy_gradient(system: UnderactuatedSystem, q: np.ndarray, v: np.ndarray, v_tilde: np.ndarray,
                    M_uu: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """∂E_u/∂x in the tangent space (2 nv): C(q, ṽ)ᵀ ṽ + g(q) − [g_a(q_a, q_u⁰); 0] and
    [0; M_uu v_u], ṽ = [0; v_u] (``v_tilde`` is a scratch buffer whose a-part is zero)."""
    s = system
    m, d = s.model, s.data
    v_tilde[s.su] = v[s.su]
    out = np.zeros(2 * s.nv)
    dq = out[: s.nv]
    dq += pin.computeCoriolisMatrix(m, d, q, v_tilde).T.dot(v_tilde)
    dq += pin.computeGeneralizedGravity(m, d, q)
    dq[s.sa] -= pin.computeGeneralizedGravity(m, d, s._rest_scratch(q))[s.sa]
    if M_uu is None:
        M_uu = pin.crba(m, d, q)[s.ix_uu]
    out[s.nv :][s.su] = M_uu.dot(v[s.su])
    return out
