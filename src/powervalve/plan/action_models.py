"""The planner's terminal node and the energy's gradient (the running nodes are
:mod:`powervalve.plan.held_node`'s); crocoddyl action models with constraints
(mim-solvers' CSQP reads them).

State x = (q, v) on the configuration manifold (``crocoddyl.StateMultibody``, so joints
with nq ≠ nv work); control u = a_a, the actuated accelerations. The energy's gradient is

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

from ..model.system import UnderactuatedSystem
from .backend import crocoddyl
from .members import Members


class Guarded:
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
        self._poison(data)
        data.cost = float("nan")

    def _poison(self, data: Any) -> None:
        """NaN in the dynamics' output (a differential model's ``xout``)."""
        data.xout = np.full(self.system.nv, np.nan)


class TargetAtRestModel(Guarded, crocoddyl.DifferentialActionModelAbstract):  # type: ignore[misc]
    """The terminal node: the target at rest.

    Equality rows: S · pin.difference(q_goal, q) = 0 and [S; F] · v = 0, where S selects
    the actuated coordinates and the unactuated directions P in which gravity holds the
    rest posture (see :func:`powervalve.plan.goal.rest_posture`), and F the other
    unactuated directions (a horizontal passive joint), along which position is free and
    only the velocity must vanish. Rest there was once the row E_u ≤ E_goal + slack: its
    gradient, M_uu v_u, vanishes as v_u does, and on the horizontal passive elbow arm the
    solver stalled at an elbow speed of 0.1-0.4 rad/s on every horizon tried; the rows on
    v_u plan it (docs/planner.md).
    """

    def __init__(self, system: UnderactuatedSystem, state: crocoddyl.StateMultibody,
                 q_goal: np.ndarray, held: np.ndarray) -> None:  # fmt: skip
        nv, r = system.nv, held.shape[0]
        S = np.zeros((system.n_a + r, nv))
        S[: system.n_a][np.arange(system.n_a), system.idx_a] = 1.0
        S[system.n_a :][:, system.idx_u] = held
        F = np.zeros((system.n_u - r, nv))  # the free directions: held's null space
        F[:, system.idx_u] = np.linalg.svd(held)[2][r:] if r else np.eye(system.n_u)
        k, rows = S.shape[0], 2 * S.shape[0] + F.shape[0]
        crocoddyl.DifferentialActionModelAbstract.__init__(self, state, system.n_a, 1, rows, 0)
        self.g_lb, self.g_ub = np.zeros(rows), np.zeros(rows)
        self.system = system
        self.q_goal = np.array(q_goal, dtype=float)
        self.error: BaseException | None = None
        self._S, self._SF = S, np.vstack([S, F])
        self._g = np.zeros(rows)
        self._Gx = np.zeros((rows, 2 * nv))
        self._Gx[k:, nv:] = self._SF

    def _calc(
        self, data: crocoddyl.DifferentialActionDataAbstract, x: np.ndarray, u: np.ndarray | None
    ) -> None:
        s, k = self.system, self._S.shape[0]
        q, v = x[: s.nq], x[s.nq :]
        g = self._g
        g[:k] = self._S.dot(pin.difference(s.model, self.q_goal, q))
        g[k:] = self._SF.dot(v)
        data.g = g
        data.cost = 0.0
        data.xout = np.zeros(s.nv)

    def _calc_diff(
        self, data: crocoddyl.DifferentialActionDataAbstract, x: np.ndarray, u: np.ndarray | None
    ) -> None:
        s, k = self.system, self._S.shape[0]
        q = x[: s.nq]
        self._Gx[:k, : s.nv] = self._S.dot(pin.dDifference(s.model, self.q_goal, q, pin.ARG1))
        data.Gx = self._Gx


class RobustTargetModel(Guarded, crocoddyl.DifferentialActionModelAbstract):  # type: ignore[misc]
    """The terminal node of a robust plan: the target, and near rest on every member.

    Equality rows on the actuated coordinates (member 0's: the members' are equal),
    pin.difference(q_goal, q)_a = 0 and v_a = 0; then one row per member k, E_u^k ≤
    E_goal^k + slack, in units of ``unit`` [J] (E_umax: rows of order one). One motion
    cannot bring several models' swings exactly to rest, and an equality per member would
    repeat rows wherever two members move alike (a payload's mass changes its energy, not
    its motion).

    The cost w Σ_k (E_u^k − E_goal^k) / unit draws every swing on toward rest, with the
    Hessian of E_u^k at its rest posture (the stiffness ∂g_u/∂q_u, clipped at zero, and
    M_uu): near rest E_u is quadratic, and the rows' linearisation alone converges slowly.
    """

    def __init__(self, members: Members, state: crocoddyl.StateMultibody, goals: list[np.ndarray],
                 goal_energies: list[float], slack: float, unit: float, weight: float) -> None:  # fmt: skip
        system, K = members.systems[0], members.count
        n_a, nv = system.n_a, members.model.nv
        rows = 2 * n_a + K
        crocoddyl.DifferentialActionModelAbstract.__init__(self, state, n_a, 1, rows, 0)
        self._unit = 1.0 / float(unit)
        self._goal_energy = np.asarray(goal_energies, dtype=float)
        self.g_lb = np.concatenate([np.zeros(2 * n_a), np.full(K, -np.inf)])
        self.g_ub = np.concatenate([np.zeros(2 * n_a), (self._goal_energy + slack) * self._unit])
        self.system, self.members = system, members
        self.q_goal = np.array(goals[0], dtype=float)
        self.error: BaseException | None = None
        self._g = np.zeros(rows)
        self._Gx = np.zeros((rows, 2 * nv))
        self._Gx[np.arange(n_a, 2 * n_a), nv + np.asarray(system.idx_a)] = 1.0
        self._v_tilde = np.zeros(members.nv)
        self._weight = float(weight)
        self._Lx = np.zeros(2 * nv)
        self._Lxx = np.zeros((2 * nv, 2 * nv))
        for k, member in enumerate(members.systems):
            dq, dv = members.tangent(k)
            u = np.asarray(member.idx_u)
            self._Lxx[dq, dq][np.ix_(u, u)] = _stiffness(member, goals[k])
            self._Lxx[dv, dv][np.ix_(u, u)] = pin.crba(member.model, member.data, goals[k])[
                member.ix_uu
            ]
        self._Lxx *= self._weight * self._unit

    def _calc(
        self, data: crocoddyl.DifferentialActionDataAbstract, x: np.ndarray, u: np.ndarray | None
    ) -> None:
        s, n_a = self.system, self.system.n_a
        g = self._g
        for k, (member, q, v) in enumerate(self.members.split(x)):
            if k == 0:
                g[:n_a] = pin.difference(s.model, self.q_goal, q)[s.sa]
                g[n_a : 2 * n_a] = v[s.sa]
            g[2 * n_a + k] = member.energy(q, v) * self._unit
        data.g = g
        data.cost = self._weight * float(np.sum(g[2 * n_a :] - self._goal_energy * self._unit))
        data.xout = np.zeros(self.members.model.nv)

    def _calc_diff(
        self, data: crocoddyl.DifferentialActionDataAbstract, x: np.ndarray, u: np.ndarray | None
    ) -> None:
        s, members, n_a = self.system, self.members, self.system.n_a
        Gx, Lx = self._Gx, self._Lx
        for k, (member, q, v) in enumerate(members.split(x)):
            if k == 0:
                Gx[:n_a, : s.nv] = pin.dDifference(s.model, self.q_goal, q, pin.ARG1)[s.sa]
            grad = energy_gradient(member, q, v, self._v_tilde) * self._unit
            dq, dv = members.tangent(k)
            Gx[2 * n_a + k, dq], Gx[2 * n_a + k, dv] = grad[: members.nv], grad[members.nv :]
            Lx[dq], Lx[dv] = grad[: members.nv], grad[members.nv :]
        data.Gx = Gx
        data.Lx = Lx * self._weight
        data.Lxx = self._Lxx

    def _poison(self, data: Any) -> None:
        data.xout = np.full(self.members.model.nv, np.nan)


def _stiffness(system: UnderactuatedSystem, q: np.ndarray) -> np.ndarray:
    """∂g_u/∂q_u at q, symmetrised, its negative eigenvalues set to zero."""
    K = pin.computeGeneralizedGravityDerivatives(system.model, system.data, q)[system.ix_uu]
    eig, vec = np.linalg.eigh(0.5 * (K + K.T))
    return (vec * np.maximum(eig, 0.0)).dot(vec.T)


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
