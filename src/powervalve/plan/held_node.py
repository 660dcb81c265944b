"""A running node of the planner: one node_dt of held actuated acceleration, its dynamics
integrated in crocoddyl's C++, its cost and constraint rows here.

Dynamics. The node holds a_a = u for node_dt; the unactuated joints follow eq. (7),
a_u = −M_uu⁻¹ (M_ua a_a + nle_u). On the model whose actuated joints carry a huge armature
J (:data:`~powervalve.model.held_dynamics.ARMATURE_SCALE`), forward dynamics under
τ = [J u; 0] is eq. (7) to within 1/J (docs/design.md §5), so the node is crocoddyl's
``DifferentialActionModelFreeFwdDynamics`` with that armature, integrated by its RK4
(``IntegratedActionModelRK``) over the full torque, all in C++: xnext, ∂xnext/∂x and
∂xnext/∂τ. The armature is set on crocoddyl's side (``dam.armature``): its Cholesky path is
exact, while with crocoddyl 3.2.1 its ABA path drops gravity when the armature sits on the
Pinocchio model. The control is scaled back: ∂xnext/∂u = J ∂xnext/∂τ_a.

Rows, evaluated once per node at its start (constant u: the cost and the limits need no
integration): the cost node_dt · ½ w Σ (a_j / s_j)²; then E_u ≤ bound (eq. 4), |a_a| ≤
acceleration limit and |v_a| ≤ velocity limit, each row in units of its own bound so that
CSQP's QP sees rows of order one (E_u in J beside a_a in m/s² otherwise).
The energy's gradient is :func:`~powervalve.plan.action_models.energy_gradient`.
"""

from __future__ import annotations

import numpy as np

from ..model.held_dynamics import ARMATURE_SCALE, actuated_armature
from .action_models import Guarded, energy_gradient
from .backend import crocoddyl
from .members import Members


class HeldNodeData(crocoddyl.ActionDataAbstract):  # type: ignore[misc]
    """A node's data, with the C++ integrator's own."""

    def __init__(self, model: HeldAccelerationNode) -> None:
        crocoddyl.ActionDataAbstract.__init__(self, model)
        self.inner = model.inner_data()


class HeldAccelerationNode(Guarded, crocoddyl.ActionModelAbstract):  # type: ignore[misc]
    """A running node: control a_a held for ``node_dt``, the cost and rows above.

    Args:
        members: The mechanism, or it and the models of an uncertainty box
            (:class:`~powervalve.plan.members.Members`): one energy row per member and
            judge (one in all for a plan on one model).
        state: The members' stacked ``crocoddyl.StateMultibody``.
        node_dt: The node's duration [s].
        energy_bound: The planned bound on E_u [J] (E_umax less the planner's margin).
        acceleration_limit: Per actuated velocity coordinate [m/s², rad/s²], or None.
        velocity_limit: Per actuated velocity coordinate [m/s, rad/s], or None.
        scale: s_j, the acceleration scale of the cost (the limit, where given).
        weight: w of the cost.
    """

    def __init__(self, members: Members, state: crocoddyl.StateMultibody, node_dt: float,
                 energy_bound: float, acceleration_limit: np.ndarray | None,
                 velocity_limit: np.ndarray | None, scale: np.ndarray, weight: float) -> None:  # fmt: skip
        system, K = members.systems[0], members.rows
        n_a, nv = system.n_a, members.model.nv
        rows_a = 0 if acceleration_limit is None else n_a
        rows_v = 0 if velocity_limit is None else n_a
        ng = K + rows_a + rows_v
        crocoddyl.ActionModelAbstract.__init__(self, state, n_a, 1, ng, 0)
        self.system, self.members = system, members
        self.error: BaseException | None = None
        self.node_dt = float(node_dt)
        # the dynamics: forward dynamics on the armature, RK4, in C++
        self.armature = [actuated_armature(m.model, ARMATURE_SCALE) for m in members.systems]
        arm = np.zeros(nv)
        for idx, J in zip(members.actuated, self.armature, strict=True):
            arm[idx] = J
        actuation = crocoddyl.ActuationModelFull(state)
        dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(
            state, actuation, crocoddyl.CostModelSum(state, nv)
        )
        dam.armature = arm
        self.integrator = crocoddyl.IntegratedActionModelRK(dam, crocoddyl.RKType.four, node_dt)
        self._pool: list[crocoddyl.ActionDataAbstract] = []
        self._taken = 0
        self._tau = np.zeros(nv)
        self._scaled = list(zip(members.actuated, self.armature, strict=True))  # (idx, J)
        # the rows, each in units of its own bound (which is 1 there)
        self._energy_unit = 1.0 / float(energy_bound)
        lb, ub = [np.full(K, -np.inf)], [np.ones(K)]
        for limit in (acceleration_limit, velocity_limit):
            if limit is not None:
                lb.append(-np.ones(n_a))
                ub.append(np.ones(n_a))
        self.g_lb, self.g_ub = np.concatenate(lb), np.concatenate(ub)
        self._inv_acc = None if acceleration_limit is None else 1.0 / acceleration_limit
        self._inv_vel = None if velocity_limit is None else 1.0 / velocity_limit
        self._rows_a = rows_a
        self._cost_w = self.node_dt * weight / np.asarray(scale, dtype=float) ** 2
        self._Luu = np.diag(self._cost_w)
        self._Gx = np.zeros((ng, 2 * nv))
        self._Gu = np.zeros((ng, n_a))
        if self._inv_acc is not None:
            self._Gu[K : K + n_a] = np.diag(self._inv_acc)
        if self._inv_vel is not None:  # member 0's v_a (the members' are equal)
            for i, j in enumerate(system.idx_a):
                self._Gx[K + rows_a + i, nv + j] = self._inv_vel[i]
        self._v_tilde = np.zeros(members.nv)
        self._zero_u = np.zeros(n_a)
        self._energy_rows = members.energy_rows()  # laid out once: the hot path reads them
        self._v_a = slice(members.count * system.nq, None)

    def createData(self) -> HeldNodeData:  # noqa: N802  (crocoddyl's name)
        return HeldNodeData(self)

    def inner_data(self) -> crocoddyl.ActionDataAbstract:
        """The C++ integrator's data for the next node data: one of those made for the
        problems before, since :meth:`reuse_datas` (30-120 µs each to make: 12 ms of a
        minimum-time move of the paper's crane in a profile), else a new one."""
        if self._taken == len(self._pool):
            self._pool.append(self.integrator.createData())
        self._taken += 1
        return self._pool[self._taken - 1]

    def reuse_datas(self) -> None:
        """Let the next problem's node datas share the integrator datas of the problems
        built before it: the planner solves its problems one after another, so an older
        problem's datas hold the last solve's values (``calc`` it before reading them)."""
        self._taken = 0

    def _poison(self, data: HeldNodeData) -> None:
        data.xnext = np.full(self.state.nx, np.nan)

    def torque(self, u: np.ndarray) -> np.ndarray:
        """The integrator's control for a_a = u: [J u; 0] on every member (the node's
        buffer; copy it to keep it)."""
        tau = self._tau
        for idx, J in self._scaled:
            tau[idx] = u * J
        return tau

    def _calc(self, data: HeldNodeData, x: np.ndarray, u: np.ndarray | None) -> None:
        u = self._zero_u if u is None else u
        self.integrator.calc(data.inner, x, self.torque(u))
        data.xnext = data.inner.xnext
        data.cost = 0.5 * float(self._cost_w.dot(u * u))
        g, unit = data.g, self._energy_unit
        for row, energy, _, sq, sv, _, _ in self._energy_rows:
            g[row] = energy(x[sq], x[sv]) * unit  # eq. (3)
        K = self.members.rows
        if self._inv_acc is not None:
            g[K : K + u.shape[0]] = u * self._inv_acc
        if self._inv_vel is not None:
            g[K + self._rows_a :] = x[self._v_a][self.system.sa] * self._inv_vel
        data.g = g

    def _calc_diff(self, data: HeldNodeData, x: np.ndarray, u: np.ndarray | None) -> None:
        u = self._zero_u if u is None else u
        inner = data.inner
        self.integrator.calcDiff(inner, x, self.torque(u))
        data.Fx = inner.Fx
        Fu = np.asarray(inner.Fu)
        scaled = self._scaled
        data.Fu = (
            Fu[:, scaled[0][0]] * scaled[0][1]
            if len(scaled) == 1
            else sum(Fu[:, idx] * J for idx, J in scaled)
        )
        data.Lu = self._cost_w * u
        data.Luu = self._Luu
        Gx, nv, unit, v_tilde = self._Gx, self.members.nv, self._energy_unit, self._v_tilde
        for row, _, judge, sq, sv, dq, dv in self._energy_rows:
            grad = energy_gradient(judge, x[sq], x[sv], v_tilde) * unit
            Gx[row, dq], Gx[row, dv] = grad[:nv], grad[nv:]
        data.Gx = Gx
        data.Gu = self._Gu
