"""A plant run by MuJoCo, an engine independent of Pinocchio, from the same URDF (the
``[mujoco]`` extra; docs/design.md §8).

MuJoCo builds its own model from the URDF and integrates it with its own RK4 on
``steps`` steps per sample. Each step the commanded actuated acceleration a_a becomes
joint torques by computed torque on MuJoCo's own M and bias forces: a_u = −M_uu⁻¹
(M_ua a_a + c_u), τ_a = M_aa a_a + M_au a_u + c_a, with τ_u = 0. Joint limits and contacts
are off, as in the valve's model. E_u is MuJoCo's too: ½ v_uᵀ M_uu v_u from its mass
matrix, and the potential from ``mj_energyPos`` at q and at (q_a, q_u⁰), or, where the
system measures E_u about an equilibrium that moves with q_a, at MuJoCo's own static
equilibrium (q_a, q_u*(q_a)): Newton on MuJoCo's gravity forces on the unactuated joints,
from the last one.

Joints: revolute, continuous and prismatic (MuJoCo's hinge and slide). A continuous joint's
(cos, sin) in Pinocchio is an angle in MuJoCo.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError, ModelError
from ..extras import require
from ..model.system import UnderactuatedSystem
from .plants import Sensors

#: MuJoCo steps per sample by default: 0.5 ms at the crane's 5 ms period, short enough that
#: the torque held over a step keeps a_a within about 1e-4 of its command.
DEFAULT_STEPS = 10


#: MuJoCo's own static equilibrium (:meth:`MujocoPlant._equilibrate`): Newton steps at
#: most, the residual relative to the gravity scale, and the forward-difference step [rad, m].
EQUILIBRIUM_STEPS, EQUILIBRIUM_TOLERANCE, FD_STEP = 20, 1e-12, 1e-7


class MujocoPlant:
    """The valve's system in MuJoCo (see the module doc).

    Args:
        system: The valve's system: its joint names, order, gravity and rest.
        urdf: The URDF to load (default: the one the system was loaded from).
        steps: MuJoCo RK4 steps per sample.
        sensors: Noise and lag (:class:`powervalve.sim.plants.Sensors`).

    Raises:
        MissingExtraError: mujoco is not installed.
        ModelError: The URDF does not load, or a joint is of a
            type the plant does not map (free-flyer, planar, spherical).
    """

    def __init__(self, system: UnderactuatedSystem, urdf: str | os.PathLike[str] | None = None,
                 steps: int = DEFAULT_STEPS, sensors: Sensors | None = None) -> None:  # fmt: skip
        require("mujoco")
        import mujoco

        self._mj = mujoco
        path = urdf if urdf is not None else system.urdf_path
        if path is None:
            raise ConfigurationError("the system has no URDF: pass urdf=", "urdf")
        try:
            self.model = mujoco.MjModel.from_xml_path(os.fspath(path))
        except Exception as exc:
            raise ModelError(f"MuJoCo cannot load '{path}': {exc}") from None
        if int(steps) < 1:
            raise ConfigurationError(f"steps must be ≥ 1, got {steps}", "steps", steps)
        m = self.model
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        m.opt.gravity[:] = system.gravity
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)  # no limits, contacts
        m.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
        self.system, self.steps, self.sensors = system, int(steps), sensors
        self.data = mujoco.MjData(m)
        self._rest = mujoco.MjData(m)
        self._map(system)
        self._M = np.zeros((m.nv, m.nv))
        self._actual = np.zeros(system.n_a)

    def _map(self, system: UnderactuatedSystem) -> None:
        """Index maps between the system's (q, v) and MuJoCo's (qpos, qvel)."""
        mj, m, pm = self._mj, self.model, system.model
        moving = (int(mj.mjtJoint.mjJNT_HINGE), int(mj.mjtJoint.mjJNT_SLIDE))
        self._dof = np.empty(system.nv, dtype=int)  # MuJoCo dof of each system v
        self._joints: list[tuple[int, int, int]] = []  # (pin idx_q, pin nq, mujoco qposadr)
        for name in system.joint_names:
            j = pm.joints[pm.getJointId(name)]
            k = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, name)
            if k < 0 or j.nv != 1 or int(m.jnt_type[k]) not in moving:
                raise ModelError(
                    f"MujocoPlant maps revolute, continuous and prismatic joints only; joint "
                    f"'{name}' is not one in both models"
                )
            self._dof[j.idx_v] = m.jnt_dofadr[k]
            self._joints.append((j.idx_q, j.nq, int(m.jnt_qposadr[k])))
        self._dof_a = self._dof[system.idx_a]
        self._dof_u = self._dof[system.idx_u]
        a, u = self._dof_a, self._dof_u  # the blocks of MuJoCo's M, indexed once
        self._ix = {"aa": np.ix_(a, a), "au": np.ix_(a, u), "ua": np.ix_(u, a), "uu": np.ix_(u, u)}
        q_rest = system.neutral()
        self._rest_u = self._to_qpos(q_rest)  # qpos with every unactuated joint at rest
        self._qpos_u = np.array([self._qpos_index(i) for i in system.idx_u])
        self._moving = system.equilibrium_moves
        self._last_u = self._rest_u[self._qpos_u].copy()  # the last equilibrium's q_u

    def _qpos_index(self, iv: int) -> int:
        return int(self.model.jnt_qposadr[self.model.dof_jntid[self._dof[iv]]])

    def _to_qpos(self, q: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nq)
        for iq, nq, adr in self._joints:
            out[adr] = q[iq] if nq == 1 else math.atan2(q[iq + 1], q[iq])
        return out

    def _to_q(self, qpos: np.ndarray) -> np.ndarray:
        q = np.zeros(self.system.nq)
        for iq, nq, adr in self._joints:
            if nq == 1:
                q[iq] = qpos[adr]
            else:
                q[iq], q[iq + 1] = math.cos(qpos[adr]), math.sin(qpos[adr])
        return q

    def _gravity_u(self, r: Any) -> np.ndarray:
        """MuJoCo's gravity forces on the unactuated joints at r.qpos (bias forces at rest)."""
        self._mj.mj_forward(self.model, r)
        return r.qfrc_bias[self._dof_u].copy()

    def _equilibrate(self, r: Any) -> None:
        """r.qpos[u] ← the static equilibrium at r's actuated posture: Newton from the last
        one on g_u = 0, with a forward-difference Jacobian; the last one where it fails."""
        iu, n = self._qpos_u, self._qpos_u.size
        r.qvel[:] = 0.0
        r.qpos[iu] = self._last_u
        for _ in range(EQUILIBRIUM_STEPS):
            g = self._gravity_u(r)
            if float(np.max(np.abs(g))) <= EQUILIBRIUM_TOLERANCE * (
                1.0 + float(np.max(np.abs(r.qfrc_bias)))
            ):
                self._last_u = r.qpos[iu].copy()
                return
            x = r.qpos[iu].copy()
            J = np.empty((n, n))
            for j in range(n):
                r.qpos[iu] = x
                r.qpos[iu[j]] += FD_STEP
                J[:, j] = (self._gravity_u(r) - g) / FD_STEP
            try:
                r.qpos[iu] = x - np.linalg.solve(J, g)
            except np.linalg.LinAlgError:
                break
        r.qpos[iu] = self._last_u

    # ------------------------------------------------------------------ the Plant protocol
    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        q, v = self.system.check_state(q, v)
        mj, d = self._mj, self.data
        mj.mj_resetData(self.model, d)
        d.qpos[:] = self._to_qpos(q)
        d.qvel[self._dof] = v
        mj.mj_forward(self.model, d)
        self._actual = np.zeros(self.system.n_a)
        self._last_u = self._rest_u[self._qpos_u].copy()
        if self.sensors is not None:
            self.sensors.reset()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._to_q(self.data.qpos), self.data.qvel[self._dof].copy()

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        q, v = self.state()
        if self.sensors is None:
            return q, v
        return self.sensors.noisy(self.system.model, q, v)

    def energy(self) -> float:
        """E_u from MuJoCo's mass matrix and potential (data must be forward-computed)."""
        mj, m, d, r = self._mj, self.model, self.data, self._rest
        mj.mj_fullM(m, d, self._M)
        vu = d.qvel[self._dof_u]
        kinetic = 0.5 * float(vu @ self._M[self._ix["uu"]] @ vu)
        mj.mj_energyPos(m, d)
        r.qpos[:] = d.qpos
        if self._moving:
            self._equilibrate(r)
        else:
            r.qpos[self._qpos_u] = self._rest_u[self._qpos_u]
        mj.mj_kinematics(m, r)
        mj.mj_comPos(m, r)
        mj.mj_energyPos(m, r)
        return kinetic + float(d.energy[0] - r.energy[0])

    def advance(self, a_cmd: np.ndarray, dt: float) -> tuple[np.ndarray, float]:
        mj, m, d = self._mj, self.model, self.data
        m.opt.timestep = dt / self.steps
        a, u, M, ix = self._dof_a, self._dof_u, self._M, self._ix
        first = np.empty(0)
        peak = -math.inf
        for j in range(self.steps):
            if self.sensors is not None and self.sensors.lag is not None:
                a_a, self._actual = self.sensors.lagged(self._actual, a_cmd, m.opt.timestep)
            else:
                a_a = a_cmd
            mj.mj_forward(m, d)
            if j > 0:
                peak = max(peak, self.energy())
            mj.mj_fullM(m, d, M)
            bias = d.qfrc_bias
            a_u = -np.linalg.solve(M[ix["uu"]], M[ix["ua"]] @ a_a + bias[u])
            d.qfrc_applied[:] = 0.0
            d.qfrc_applied[a] = M[ix["aa"]] @ a_a + M[ix["au"]] @ a_u + bias[a]
            if j == 0:
                first = np.empty(self.system.nv)
                first[self.system.idx_a], first[self.system.idx_u] = a_a, a_u
            mj.mj_step(m, d)
        mj.mj_forward(m, d)
        return first, max(peak, self.energy())
