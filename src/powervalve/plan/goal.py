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
from ..model.equilibrium import STIFFNESS_TOLERANCE, gravity_scale, solve_equilibrium
from ..model.system import UnderactuatedSystem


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
    start = system.rest_configuration(q_target)
    scale = gravity_scale(system, start)
    found = solve_equilibrium(system, start, d)
    if found is None:
        raise PlanError(
            "the unactuated joints have no static equilibrium near their rest position at "
            "the target; a move cannot end at rest there"
        )
    q = found
    K = pin.computeGeneralizedGravityDerivatives(m, d, q)[system.ix_uu]
    eig, vec = np.linalg.eigh(0.5 * (K + K.T))
    if eig.size and eig[0] < -STIFFNESS_TOLERANCE * scale:
        raise PlanError(
            "the only static equilibrium of the unactuated joints near their rest position "
            "at the target is unstable; a move cannot end at rest there"
        )
    return q, vec[:, eig > STIFFNESS_TOLERANCE * scale].T.copy()
