"""E_u and its potential part, for any chain (eq. 3 generalised; docs/design.md §2):

    E_u = ½ v_uᵀ M_uu v_u + U(q) − U(q_a, q_u^ref(q_a)),

with q_u^ref the fixed rest posture q_u⁰ (``energy_reference = "rest"``) or the moving
equilibrium q_u*(q_a) (``"equilibrium"``); the gravity-coupling power
P_g = v_aᵀ (g_a(q) − g_a(q_a, q_u^ref)) that goes with it (by the envelope theorem, for the
equilibrium too). The one place E_u's potential part is computed.
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from typing import TYPE_CHECKING, Protocol

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from .equilibrium import EquilibriumTracker
    from .partition import Index

FloatArray = np.ndarray


class _System(Protocol):
    """What the energy methods read of the system."""

    model: pin.Model
    data: pin.Data
    sa: Index
    su: Index
    squ: Index
    ix_uu: Index
    _fixed: tuple[np.ndarray, float] | None
    _tracker: EquilibriumTracker | None
    unactuated: tuple[str, ...]
    q_rest_u: np.ndarray

    @property
    def equilibrium_moves(self) -> bool: ...

    def rest_configuration(self, q: FloatArray) -> np.ndarray: ...

    def _rest_scratch(self, q: FloatArray) -> np.ndarray: ...

    def energy_from(self, kinetic: float, q: np.ndarray, placed: bool = False) -> float: ...

    def reference_potential(self, q: np.ndarray) -> float: ...

    def gravity_difference(
        self, q: FloatArray, g: FloatArray | None = None, rest: np.ndarray | None = None
    ) -> np.ndarray: ...


class Energy:
    """The energy methods of :class:`~powervalve.model.system.UnderactuatedSystem` (a
    mixin: they read the system's model, data, index sets and reference posture)."""

    _fixed: tuple[np.ndarray, float] | None = None  # (q_a*, q_u) buffer, U(q_a*, q_u⁰)

    def same_energy(self: _System, other: _System) -> bool:
        """True when ``other`` measures the same E_u at every state: the same model
        (Pinocchio's ``==``: kinematic tree, inertias, gravity, armature), the same
        unactuated joints, and the potential measured from the same posture q_u⁰ (or both
        from a moving equilibrium). A plan's certificate holds for a valve on such a
        system only: a payload 50 % heavier moves the same way under the plan's
        accelerations, with 1.5 times its E_u."""
        return other is self or (
            self.unactuated == other.unactuated
            and self.equilibrium_moves == other.equilibrium_moves
            and np.array_equal(self.q_rest_u, other.q_rest_u)
            and self.model == other.model
        )

    def energy(self: _System, q: FloatArray, v: FloatArray, M: FloatArray | None = None) -> float:
        """E_u [J] = ½ v_uᵀ M_uu v_u + U(q) − U(q_a, q_u^ref)  (eq. 3, docs/design.md §2).

        Args:
            M: The mass matrix at q, if already computed (saves a CRBA).
        """
        if M is None:
            M = pin.crba(self.model, self.data, q)
        vu = v[self.su]
        return self.energy_from(0.5 * float(vu.dot(M[self.ix_uu].dot(vu))), q)

    def energy_from(self: _System, kinetic: float, q: np.ndarray, placed: bool = False) -> float:
        """E_u [J] = kinetic + U(q) − U(q_a, q_u⁰) from its kinetic part ½ v_uᵀ M_uu v_u:
        the one place E_u's potential part is computed (the valve's fast paths get the
        kinetic part from the blocks they already have; :meth:`energy_from_separated` is its
        one-pass form where U separates).

        Args:
            placed: ``self.data`` already holds the joint placements at q (as a CRBA in the
                WORLD convention leaves them): U(q) without a kinematics pass.
        """
        m, d = self.model, self.data
        U = pin.computePotentialEnergy(m, d) if placed else pin.computePotentialEnergy(m, d, q)
        return kinetic + U - self.reference_potential(q)

    def reference_potential(self: _System, q: np.ndarray) -> float:
        """U(q_a, q_u^ref) [J]: the potential E_u is measured from (one kinematics pass)."""
        return pin.computePotentialEnergy(self.model, self.data, self._rest_scratch(q))

    def energy_from_separated(self: _System, kinetic: float, q: np.ndarray) -> float:
        """:meth:`energy_from` where U separates (:attr:`gravity_separates`; not checked
        here): U(q) − U(q_a, q_u⁰) = U(q_a*, q_u) − U(q_a*, q_u⁰) for one fixed q_a* (the
        neutral one), one potential-energy pass instead of two."""
        m, d = self.model, self.data
        fixed = self._fixed
        if fixed is None:
            qf = self.rest_configuration(pin.neutral(m))
            fixed = self._fixed = (qf, float(pin.computePotentialEnergy(m, d, qf)))
        qf, U_rest = fixed
        qf[self.squ] = q[self.squ]
        return kinetic + pin.computePotentialEnergy(m, d, qf) - U_rest

    def gravity_difference(self: _System, q: FloatArray, g: FloatArray | None = None,
                           rest: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
        """Δg_a = g_a(q) − g_a(q_a, q_u⁰) (zero when U separates), from g = g(q) if given;
        ``rest``: (q_a, q_u⁰) where a follower of the moving equilibrium gives it."""
        m, d = self.model, self.data
        if g is None:
            g = pin.computeGeneralizedGravity(m, d, q)  # a new array (not a view of data)
        ga = np.array(g[self.sa], dtype=float)
        posture = self._rest_scratch(q) if rest is None else rest
        ga -= pin.computeGeneralizedGravity(m, d, posture)[self.sa]
        return ga

    def equilibrium_kept(self: _System) -> AbstractContextManager[None]:
        """A block whose evaluations at other states (a plan's iterates) leave the moving
        equilibrium the system follows where it was: the measured states alone move it."""
        return nullcontext() if self._tracker is None else self._tracker.kept()

    def gravity_power(
        self: _System, q: FloatArray, v: FloatArray, g: FloatArray | None = None
    ) -> float:
        """P_g = v_aᵀ (g_a(q) − g_a(q_a, q_u⁰)) [W]; zero when U separates."""
        return float(np.asarray(v, dtype=float)[self.sa].dot(self.gravity_difference(q, g)))
