"""The partitioned dynamics for analysis: every block at a state, checked and copied
(:meth:`Analysis.dynamics`), and the paper's quantities built on them. Not the hot path:
the valve uses the system's kernels (:meth:`UnderactuatedSystem.unactuated_response`,
:meth:`UnderactuatedSystem.energy`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
import pinocchio as pin

from .isolation import coupling_scale, isolating_solution

if TYPE_CHECKING:
    from .partition import Index

FloatArray = np.ndarray


@dataclass(frozen=True)
class PartitionedDynamics:
    """The partitioned dynamics at one state (copies; safe to keep).

    Blocks follow the order of ``system.actuated`` (a) and ``system.unactuated`` (u).
    Units are SI: M in [kg] or [kg m] or [kg m²], C in M's units per [s], g in [N] or [N m].
    """

    M_aa: FloatArray
    M_au: FloatArray
    M_ua: FloatArray
    M_uu: FloatArray
    C_aa: FloatArray
    C_au: FloatArray
    C_ua: FloatArray
    C_uu: FloatArray
    g_a: FloatArray
    g_u: FloatArray
    nle_a: FloatArray
    nle_u: FloatArray
    energy: float
    """E_u [J], eq. (3) generalised (docs/design.md §2)."""
    gravity_power: float
    """P_g = v_aᵀ (g_a(q) − g_a(q_a, q_u⁰)) [W]; zero when U separates."""
    w: FloatArray
    """P_u = wᵀ a_a + b: w = −M_uaᵀ v_u [W s²/m or W s²/rad]."""
    b: float
    """P_u = wᵀ a_a + b: b = −v_uᵀ C_ua v_a + P_g [W]."""


class _System(Protocol):
    """What the analysis methods read of the system."""

    model: pin.Model
    data: pin.Data
    idx_a: np.ndarray
    idx_u: np.ndarray
    sa: Index
    su: Index
    ix_aa: Index
    ix_au: Index
    ix_ua: Index
    ix_uu: Index

    @property
    def nv(self) -> int: ...

    def check_state(self, q: FloatArray, v: FloatArray) -> tuple[np.ndarray, np.ndarray]: ...

    def check_actuated(self, a_a: FloatArray, name: str = "a_ref") -> np.ndarray: ...

    def gravity_power(self, q: FloatArray, v: FloatArray, g: FloatArray | None = None) -> float: ...

    def energy(self, q: FloatArray, v: FloatArray, M: FloatArray | None = None) -> float: ...

    def unactuated_response(
        self, q: np.ndarray, v: np.ndarray, acc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]: ...

    def dynamics(self, q: FloatArray, v: FloatArray) -> PartitionedDynamics: ...

    def _unactuated_acceleration(
        self, q: np.ndarray, v: np.ndarray, a_a: np.ndarray
    ) -> np.ndarray: ...


class Analysis:
    """The analysis methods of :class:`~powervalve.model.system.UnderactuatedSystem` (a
    mixin: its methods read the system's model, data and index sets)."""

    def dynamics(self: _System, q: FloatArray, v: FloatArray) -> PartitionedDynamics:
        """Every partitioned quantity at (q, v). Allocates; for analysis, not the hot path."""
        q, v = self.check_state(q, v)
        m, d = self.model, self.data
        M = pin.crba(m, d, q).copy()
        C = pin.computeCoriolisMatrix(m, d, q, v).copy()
        g = pin.computeGeneralizedGravity(m, d, q).copy()
        nle = C @ v + g
        a, u = self.idx_a, self.idx_u
        Pg = self.gravity_power(q, v, g)
        M_ua, C_ua = M[self.ix_ua].copy(), C[self.ix_ua].copy()
        va, vu = v[a], v[u]
        return PartitionedDynamics(
            M_aa=M[self.ix_aa].copy(), M_au=M[self.ix_au].copy(), M_ua=M_ua,
            M_uu=M[self.ix_uu].copy(),
            C_aa=C[self.ix_aa].copy(), C_au=C[self.ix_au].copy(), C_ua=C_ua,
            C_uu=C[self.ix_uu].copy(),
            g_a=g[a].copy(), g_u=g[u].copy(), nle_a=nle[a], nle_u=nle[u],
            energy=self.energy(q, v, M), gravity_power=Pg,
            w=-(M_ua.T @ vu), b=float(-(vu @ C_ua @ va)) + Pg,
        )  # fmt: skip

    def virtual_force(self: _System, q: FloatArray, v: FloatArray, a_a: FloatArray) -> np.ndarray:
        """F_u = −M_ua a_a − C_ua v_a  (eq. 9)."""
        dyn = self.dynamics(q, v)
        a_a = self.check_actuated(a_a, "a_a")
        return -(dyn.M_ua @ a_a) - dyn.C_ua @ np.asarray(v, dtype=float)[self.idx_a]

    def power(self: _System, q: FloatArray, v: FloatArray, a_a: FloatArray) -> float:
        """P_u = dE_u/dt = v_uᵀ F_u + P_g [W] for actuated acceleration a_a."""
        dyn = self.dynamics(q, v)
        return float(dyn.w @ self.check_actuated(a_a, "a_a") + dyn.b)

    def unactuated_acceleration(
        self: _System, q: FloatArray, v: FloatArray, a_a: FloatArray
    ) -> np.ndarray:
        """a_u = −M_uu⁻¹ (M_ua a_a + nle_u)  (eq. 7)."""
        q, v = self.check_state(q, v)
        a_a = self.check_actuated(a_a, "a_a")
        return self._unactuated_acceleration(q, v, a_a)

    def _unactuated_acceleration(
        self: _System, q: np.ndarray, v: np.ndarray, a_a: np.ndarray
    ) -> np.ndarray:
        a = np.zeros(self.nv)
        a[self.sa] = a_a
        return self.unactuated_response(q, v, a)[0]

    def acceleration(self: _System, q: FloatArray, v: FloatArray, a_a: FloatArray) -> np.ndarray:
        """The full acceleration [a_a, a_u] (in v order) for actuated acceleration a_a."""
        q, v = self.check_state(q, v)
        a_a = self.check_actuated(a_a, "a_a")
        a = np.zeros(self.nv)
        a[self.sa] = a_a
        a[self.su] = self._unactuated_acceleration(q, v, a_a)
        return a

    def isolating_acceleration(self: _System, q: FloatArray, v: FloatArray) -> np.ndarray:
        """a_iso: the isolating acceleration, M_ua a_iso = −C_ua v_a (F_u = 0).

        With a_a = a_iso the actuated motion does no work on the unactuated subsystem, so
        E_u is conserved (when U separates). See :func:`isolating_solution` for how a
        singular or non-square M_ua is handled.
        """
        dyn = self.dynamics(q, v)
        C_ua_va = dyn.C_ua @ np.asarray(v, dtype=float)[self.idx_a]
        return isolating_solution(dyn.M_ua, C_ua_va, coupling_scale(dyn.M_uu, dyn.M_aa))
