"""Static equilibria of the unactuated joints: the posture q_u*(q_a) where gravity holds
them at rest for an actuated posture q_a (g_u(q_a, q_u*) = 0), and whether it is stable
(∂g_u/∂q_u positive definite: U has a minimum there).

E_u about the moving equilibrium (docs/design.md §2) measures the potential from
U(q_a, q_u*(q_a)) instead of a fixed rest posture: the energy of the swing, zero at rest in
any actuated posture. :class:`EquilibriumTracker` follows q_u*(q_a) from call to call: a
first-order prediction from the last equilibrium (the implicit function theorem:
δq_u* = −K_uu⁻¹ K_ua δq_a, with K = ∂g/∂q), then Newton on g_u = 0.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .linalg import negated_solver

if TYPE_CHECKING:
    from .system import UnderactuatedSystem

#: Newton steps for g_u = 0 from a cold start, and the residual relative to the gravity scale.
NEWTON_STEPS = 50
NEWTON_TOLERANCE = 1e-12
#: An eigenvalue of ∂g_u/∂q_u below this (relative to the gravity scale) is neutral.
STIFFNESS_TOLERANCE = 1e-9
#: Tracking stops once a Newton step is this small [rad or m]: Newton converges
#: quadratically, so the posture is then exact to about its square. (At 1e-4 the arm of
#: examples/vertical_arm_3link.toml peaked at 1.0004 E_umax: P_g's error is first order.)
STEP_TOLERANCE = 1e-7
#: ... and takes at most this many steps from its prediction (then starts cold).
TRACKING_STEPS = 8


def gravity_scale(system: UnderactuatedSystem, q: np.ndarray) -> float:
    """1 + max |g(q)|: the scale of the residuals [N, N m]."""
    g = pin.computeGeneralizedGravity(system.model, pin.Data(system.model), q)
    return 1.0 + float(np.max(np.abs(g), initial=0.0))


def solve_equilibrium(
    system: UnderactuatedSystem, q_start: np.ndarray, data: pin.Data | None = None
) -> np.ndarray | None:
    """A static equilibrium of the unactuated joints at q_start's actuated posture, by
    Newton from q_start (least squares where ∂g_u/∂q_u is singular); None where Newton does
    not converge."""
    m, su, ix_uu = system.model, system.su, system.ix_uu
    d = data if data is not None else m.createData()
    q = np.array(q_start, dtype=float)
    scale = gravity_scale(system, q)
    for _ in range(NEWTON_STEPS):
        g_u = pin.computeGeneralizedGravity(m, d, q)[su]
        K = pin.computeGeneralizedGravityDerivatives(m, d, q)[ix_uu]
        if not np.all(np.isfinite(K)):
            return None
        if float(np.max(np.abs(g_u), initial=0.0)) <= NEWTON_TOLERANCE * scale:
            return q
        step = np.zeros(system.nv)
        step[su] = -np.linalg.lstsq(K, g_u, rcond=None)[0]
        q = pin.integrate(m, q, step)
    return None


def stiffness(system: UnderactuatedSystem, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The eigenvalues and eigenvectors of ½ (K_uu + K_uuᵀ), K_uu = ∂g_u/∂q_u at q."""
    K = pin.computeGeneralizedGravityDerivatives(system.model, system.model.createData(), q)
    return np.linalg.eigh(0.5 * (K[system.ix_uu] + K[system.ix_uu].T))


def stable_equilibrium(system: UnderactuatedSystem, q_start: np.ndarray) -> np.ndarray | None:
    """The equilibrium found from q_start where it is stable (every eigenvalue of
    ∂g_u/∂q_u above the neutral tolerance), else None."""
    q = solve_equilibrium(system, q_start)
    if q is None:
        return None
    eig, _ = stiffness(system, q)
    if eig.size and eig[0] <= STIFFNESS_TOLERANCE * gravity_scale(system, q):
        return None
    return q


class EquilibriumTracker:
    """q_u*(q_a), followed from call to call on its own ``pin.Data`` (the system's keeps
    what the valve's kernel left in it).

    Args:
        system: The system.
        q_equilibrium: A stable equilibrium posture to start from (full q).
    """

    def __init__(self, system: UnderactuatedSystem, q_equilibrium: np.ndarray) -> None:
        self.system = system
        m = system.model
        self.data = m.createData()
        self._q = np.array(q_equilibrium, dtype=float)  # the last equilibrium posture
        self._K = pin.computeGeneralizedGravityDerivatives(m, self.data, self._q).copy()
        self._qa_list = self._q[system.sqa].tolist()
        self._step = np.zeros(system.nv)
        self._neg_solve = negated_solver(system.n_u)  # −K_uu⁻¹ r, closed form for n_u ≤ 2
        self._start = self._q.copy()  # for a cold start, where tracking fails

    def posture(self, q: np.ndarray) -> np.ndarray:
        """(q_a, q_u*(q_a)) for q's actuated posture: valid until the next call."""
        s = self.system
        qa = q[s.sqa]
        if qa.tolist() == self._qa_list:  # the same actuated posture as the last call
            return self._q
        m, su, sa = s.model, s.su, s.sa
        x = self._q.copy()
        x[s.sqa] = qa
        step = self._step
        # the first-order prediction: K_uu δq_u + K_ua δq_a = 0
        dqa = pin.difference(m, self._q, x)[sa]
        K = self._K
        found: np.ndarray | None = None
        try:
            step[su] = self._neg_solve(K[s.ix_uu], K[s.ix_ua] @ dqa)
            found = self._newton(pin.integrate(m, x, step))
        except np.linalg.LinAlgError:
            pass
        if found is not None:
            x = found
        else:  # cold: from the first equilibrium's unactuated posture
            cold = self._start.copy()
            cold[s.sqa] = qa
            found = solve_equilibrium(s, cold, self.data)
            if found is not None:  # else the last posture's q_u: E_u stays continuous
                x = found
        self._q, self._qa_list = x, qa.tolist()
        return x

    def _newton(self, x: np.ndarray) -> np.ndarray | None:
        s, step = self.system, self._step
        for _ in range(TRACKING_STEPS):
            K = pin.computeGeneralizedGravityDerivatives(s.model, self.data, x)
            step[s.su] = self._neg_solve(K[s.ix_uu], self.data.g[s.su])
            x = pin.integrate(s.model, x, step)
            if not np.all(np.isfinite(x)):
                return None
            if float(np.max(np.abs(step))) <= STEP_TOLERANCE:
                self._K = K.copy()
                return x
        return None


#: The energy references: E_u's potential from the fixed rest posture, from the moving
#: equilibrium, or "auto" (the equilibrium where gravity couples q_a and q_u and a stable one
#: exists, else rest).
REFERENCES = ("auto", "rest", "equilibrium")
#: The default stays "rest" in this version: under "auto", the braking lookahead's rollouts
#: track the equilibrium at every step (the random-chain suite ran 6x longer), and the
#: battery's coupled chains are calibrated on the rest reference (docs/valve.md).
DEFAULT_REFERENCE = "rest"


def choose_reference(
    system: UnderactuatedSystem, requested: str
) -> tuple[str, str, EquilibriumTracker | None, np.ndarray | None]:
    """(the reference, why, its tracker where q_u* moves with q_a, the fixed q_u* where
    U separates). ``"auto"``: the equilibrium where gravity couples q_a and q_u and the
    unactuated joints have a stable equilibrium at the neutral actuated posture, else rest.

    Raises:
        ConfigurationError: An unknown reference, or "equilibrium" where no stable one exists.
    """
    from ..exceptions import ConfigurationError, did_you_mean

    if requested not in REFERENCES:
        raise ConfigurationError(
            f"unknown energy_reference '{requested}'{did_you_mean(str(requested), REFERENCES)}; "
            f"references are: {', '.join(REFERENCES)}",
            "energy_reference",
            requested,
        )
    if requested == "rest":
        return "rest", "asked for", None, None
    separates = system.gravity_separates
    if requested == "auto" and separates:
        return "rest", "gravity does not couple the actuated and unactuated joints", None, None
    q_eq = stable_equilibrium(system, system.neutral())
    if q_eq is None:
        why = ("the unactuated joints have no stable static equilibrium near their rest "
               "posture (a free-flyer in gravity, an inverted pendulum)")  # fmt: skip
        if requested == "auto":
            return "rest", why, None, None
        raise ConfigurationError(f"energy_reference 'equilibrium': {why}", "energy_reference")
    if separates:  # q_u* does not move with q_a: a fixed rest posture, found once
        return "equilibrium", "asked for (gravity separates: q_u* is fixed)", None, q_eq[system.squ]
    return "equilibrium", "gravity couples q_a and q_u", EquilibriumTracker(system, q_eq), None
