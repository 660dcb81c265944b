"""The fast kernel of the rollouts: eq. (7) under a held actuated acceleration by one ABA
pass, and E_u at a state without the mass matrix (docs/design.md §2, §5).

Eq. (7) as one ABA. On a copy of the model whose actuated joints carry a huge armature J
(ARMATURE_SCALE times the largest diagonal entry of M), the forward dynamics with
τ_a = J a_a and τ_u = 0 reads

    (M_aa + J) ä_a + M_au ä_u + nle_a = J a_a,     M_ua ä_a + M_uu ä_u + nle_u = 0,

so ä_a = a_a − (M_aa ä_a + M_au ä_u + nle_a) / J → a_a, and ä_u is eq. (7)'s
a_u = −M_uu⁻¹ (M_ua a_a + nle_u) to within the same relative 1/J. The unactuated joints
keep their own armature. One ``pin.aba`` (O(n)) replaces an RNEA pass, the CRBA and a
dense solve; the tests check it against eq. (7) on random chains of every joint type.

E_u without M. Pinocchio's kinetic energy at velocity z = [0; v_u] is ½ v_uᵀ M_uu v_u
(without armature, which is added), so one mechanical-energy pass at (q, z) gives
T_u + U(q), and E_u = that − U(q_a, q_u^ref) (:meth:`UnderactuatedSystem.energy_from`'s
definition).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from .system import UnderactuatedSystem

#: ABA in the WORLD convention: the same accelerations as the default LOCAL one (to the
#: rounding, 1e-16 relative), 6-13 % faster on the free-flyers (solo12 to tiago_dual).
_WORLD = pin.Convention.WORLD

#: The actuated joints' armature, relative to the largest diagonal entry of M at the
#: neutral posture: the truncation error of ä_a and ä_u is about its inverse (1e14 left
#: 2e-13 on ur5; 1e18 is at the rounding of the other terms), and J a_a stays far from
#: overflow for any acceleration a robot reaches.
ARMATURE_SCALE = 1e18


def actuated_armature(model: pin.Model, scale: float = ARMATURE_SCALE) -> float:
    """J: ``scale`` times the largest diagonal entry of M at the neutral posture."""
    M = pin.crba(model, model.createData(), pin.neutral(model))
    return scale * max(float(np.max(np.diag(M))), 1e-300)


class HeldDynamics:
    """Eq. (7) under the actuated acceleration set by :meth:`hold`, by one ABA pass on an
    armature copy of the model (:meth:`acceleration`), and E_u without M (:meth:`energy`).
    Owns its models and their ``pin.Data``; the reference potential uses the system's, or,
    with ``follow``, its own follower of the moving equilibrium (a rollout's:
    :meth:`start` begins it at the system's last equilibrium).
    """

    def __init__(self, system: UnderactuatedSystem, follow: bool = False) -> None:
        self.system = system
        self._follower = system.equilibrium_follower() if follow else None
        base = system.model
        model = pin.Model(base)
        self.armature = actuated_armature(base)
        armature = np.array(model.armature, dtype=float)
        armature[system.idx_a] += self.armature
        model.armature = armature
        self.model, self.data = model, model.createData()
        self._sa = system.sa
        self._tau = np.zeros(system.nv)  # [J a_a; 0]
        unactuated = np.zeros(system.nv)
        unactuated[system.idx_u] = 1.0
        self._unactuated = unactuated  # v ∘ this = z = [0; v_u]
        # the kinetic energy on a copy without armature, the unactuated joints' added here:
        # Pinocchio 4.1's kinetic energy misplaces the armature after a joint with nq ≠ nv
        # (a continuous joint), while its CRBA and ABA place it right
        bare = pin.Model(base)
        bare.armature = np.zeros(base.nv)
        self._bare, self._bare_data = bare, bare.createData()
        armature_u = 0.5 * np.array(base.armature, dtype=float)[system.idx_u]
        self._armature_u = armature_u if np.any(armature_u) else None

    def start(self) -> None:
        """Begin a rollout from the state the system tracks: the follower (if any) restarts
        from the system's last equilibrium."""
        if self._follower is not None:
            self._follower.restart()

    def hold(self, a_a: np.ndarray) -> None:
        """Hold the actuated acceleration a_a (in the order of ``system.actuated``)."""
        self._tau[self._sa] = a_a * self.armature

    def acceleration(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """[a_a; a_u] (in v order) at (q, v) under the held a_a: one ABA pass (a new array)."""
        return pin.aba(self.model, self.data, q, v, self._tau, _WORLD)

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """E_u [J] at (q, v): one mechanical-energy pass at (q, [0; v_u]) and one
        potential-energy pass at the reference posture."""
        total = pin.computeMechanicalEnergy(self._bare, self._bare_data, q, v * self._unactuated)
        if self._armature_u is not None:
            v_u = v[self.system.su]
            total += float(self._armature_u.dot(v_u * v_u))
        follower = self._follower
        if follower is None:
            return float(total - self.system.reference_potential(q))
        reference = pin.computePotentialEnergy(
            self.system.model, follower.data, follower.posture(q)
        )
        return float(total - reference)
