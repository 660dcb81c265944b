"""The rest posture a move ends in: the target of the actuated joints, and a static
equilibrium of the unactuated ones there.

Where q_u⁰ is an equilibrium for the target q_a (a crane's payload hanging straight
down), that is q_u⁰ itself and E_u = 0. Where it is not (a passive joint in gravity,
as in the pendubot), Newton's method on g_u(q_a, q_u) = 0 from q_u⁰ finds the nearest
equilibrium, and it must be stable (∂g_u/∂q_u positive definite): a move cannot end at
rest on an unstable one. Its energy E_u = U(q) − U(q_a, q_u⁰) is what stays.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import PlanError
from ..model.system import UnderactuatedSystem

#: Newton steps for g_u = 0, and the residual [N, N m] relative to the gravity scale.
NEWTON_STEPS = 50
NEWTON_TOLERANCE = 1e-12
#: An eigenvalue of ∂g_u/∂q_u below this (relative to the gravity scale) is neutral.
STIFFNESS_TOLERANCE = 1e-9


def rest_posture(
    system: UnderactuatedSystem, q_target: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """q with the actuated part of ``q_target`` and the unactuated joints at a stable
    static equilibrium (see the module doc), and the directions in which gravity holds
    them there: the rows of P (r × n_u) are the eigenvectors of ∂g_u/∂q_u with a positive
    eigenvalue. Along the others (a horizontal passive joint) every position is an
    equilibrium of the same energy, so a move may end anywhere along them.

    Raises:
        PlanError: No stable equilibrium was found from q_u⁰.
    """
    m, d = system.model, system.data
    su = system.su
    q = system.rest_configuration(q_target)
    scale = 1.0 + float(np.max(np.abs(pin.computeGeneralizedGravity(m, d, q)), initial=0.0))
    for _ in range(NEWTON_STEPS):
        g_u = pin.computeGeneralizedGravity(m, d, q)[su]
        K = pin.computeGeneralizedGravityDerivatives(m, d, q)[system.ix_uu]
        if float(np.max(np.abs(g_u), initial=0.0)) <= NEWTON_TOLERANCE * scale:
            break
        step = np.zeros(system.nv)
        step[su] = -np.linalg.lstsq(K, g_u, rcond=None)[0]
        q = pin.integrate(m, q, step)
    else:
        raise PlanError(
            "the unactuated joints have no static equilibrium near their rest position at "
            "the target; a move cannot end at rest there"
        )
    K = pin.computeGeneralizedGravityDerivatives(m, d, q)[system.ix_uu]
    eig, vec = np.linalg.eigh(0.5 * (K + K.T))
    if eig.size and eig[0] < -STIFFNESS_TOLERANCE * scale:
        raise PlanError(
            "the only static equilibrium of the unactuated joints near their rest position "
            "at the target is unstable; a move cannot end at rest there"
        )
    return q, vec[:, eig > STIFFNESS_TOLERANCE * scale].T.copy()
