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

import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .linalg import negated_matrix_solver, negated_solver

if TYPE_CHECKING:
    from .system import UnderactuatedSystem

#: Newton steps for g_u = 0 from a cold start, and the residual relative to the gravity scale.
NEWTON_STEPS = 50
NEWTON_TOLERANCE = 1e-12
#: An eigenvalue of ∂g_u/∂q_u below this (relative to the gravity scale) is neutral.
STIFFNESS_TOLERANCE = 1e-9
#: Tracking stops once a Newton step is this small (its Euclidean norm) [rad or m]: Newton
#: converges quadratically, so the posture is then exact to about its square. (At 1e-4 the arm of
#: examples/vertical_arm_3link.toml peaked at 1.0004 E_umax: P_g's error is first order.)
STEP_TOLERANCE = 1e-7
#: ... and takes at most this many steps from its prediction (then starts cold).
TRACKING_STEPS = 8
#: A rollout's follower (:meth:`EquilibriumTracker.follower`) stops once a step is this
#: small: the reference potential's error is second order in the posture's (g_u = 0 there),
#: ½ εᵀ K_uu ε with ε about the square of the last step, so 1e-9 or less of K_uu [J].
FOLLOW_TOLERANCE = 1e-4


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


#: :func:`lowest_equilibrium`'s descent: steps at most, the longest step [rad or m], the step
#: out of a maximum or saddle along its most negative curvature, and backtracking halvings.
DESCENT_STEPS, LONGEST_STEP, ESCAPE_STEP, HALVINGS = 100, 0.5, 0.3, 30


def lowest_equilibrium(
    system: UnderactuatedSystem, q_start: np.ndarray, data: pin.Data | None = None
) -> np.ndarray | None:
    """A stable static equilibrium at q_start's actuated posture: a local minimum of U over
    q_u, by a modified Newton descent from q_start (Newton steps on the curvatures' moduli,
    so that a maximum or a saddle repels; out of one along its most negative curvature; a
    backtracking line search on U). None where the minimum is neutral (an eigenvalue of
    ∂g_u/∂q_u within the tolerance) or none is found (U unbounded below: a free-flyer)."""
    m, su, ix_uu = system.model, system.su, system.ix_uu
    d = data if data is not None else m.createData()
    q = np.array(q_start, dtype=float)
    scale = gravity_scale(system, q)
    floor = STIFFNESS_TOLERANCE * scale
    U = pin.computePotentialEnergy(m, d, q)
    for _ in range(DESCENT_STEPS):
        K = pin.computeGeneralizedGravityDerivatives(m, d, q)
        g = np.array(d.g[su])
        if not (np.all(np.isfinite(K)) and np.all(np.isfinite(g))):
            return None
        eig, vec = np.linalg.eigh(0.5 * (K[ix_uu] + K[ix_uu].T))
        if float(np.max(np.abs(g), initial=0.0)) <= NEWTON_TOLERANCE * scale:
            if eig[0] > floor:
                return q
            if eig[0] >= -floor:
                return None  # neutral
            direction = vec[:, 0] * ESCAPE_STEP
        else:
            direction = -vec @ ((vec.T @ g) / np.maximum(np.abs(eig), floor))
        size = float(np.linalg.norm(direction))
        if size > LONGEST_STEP:
            direction *= LONGEST_STEP / size
        step, t = np.zeros(system.nv), 1.0
        for _ in range(HALVINGS):
            step[su] = t * direction
            x = pin.integrate(m, q, step)
            U_x = pin.computePotentialEnergy(m, d, x)
            if U_x <= U + 1e-14 * (1.0 + abs(U)):  # downhill, or level within round-off
                break
            t *= 0.5
        else:
            return None
        q, U = x, U_x
    return None


def stable_equilibrium(system: UnderactuatedSystem, q_start: np.ndarray) -> np.ndarray | None:
    """A stable equilibrium near q_start (:func:`lowest_equilibrium`), else None."""
    return lowest_equilibrium(system, q_start)


class EquilibriumTracker:
    """q_u*(q_a), followed from call to call on its own ``pin.Data`` (the system's keeps
    what the valve's kernel left in it).

    Args:
        system: The system.
        q_equilibrium: A stable equilibrium posture to start from (full q).
        tolerance: Newton stops once a step is this small [rad or m].
    """

    def __init__(self, system: UnderactuatedSystem, q_equilibrium: np.ndarray,
                 tolerance: float = STEP_TOLERANCE) -> None:  # fmt: skip
        self.system = system
        self._tolerance2 = tolerance * tolerance
        m = system.model
        self.data = m.createData()
        self._flat = m.nq == m.nv  # q + dq is pin.integrate, q − q' pin.difference
        self._neg_solve = negated_solver(system.n_u)  # −K_uu⁻¹ r, closed form for n_u ≤ 2
        self._neg_solve_matrix = negated_matrix_solver(system.n_u)
        self._step = np.zeros(system.nv)  # its actuated part stays zero
        self._q = np.array(q_equilibrium, dtype=float)  # the last equilibrium posture
        self._qa_list = self._q[system.sqa].tolist()
        self._G = self._sensitivity(pin.computeGeneralizedGravityDerivatives(m, self.data, self._q))
        self._start = self._q.copy()  # for a cold start, where tracking fails, and restart()
        self._G_start, self._start_list = self._G, self._qa_list
        self._leader: EquilibriumTracker | None = None
        self._floor = STIFFNESS_TOLERANCE * gravity_scale(system, self._q)

    def _sensitivity(self, K: np.ndarray) -> np.ndarray:
        """∂q_u*/∂q_a = −K_uu⁻¹ K_ua (the implicit function theorem on g_u = 0); zero where
        K_uu is singular (a neutral posture: the prediction is then the last q_u)."""
        s = self.system
        try:
            return self._neg_solve_matrix(K[s.ix_uu], K[s.ix_ua])
        except (ZeroDivisionError, np.linalg.LinAlgError):
            return np.zeros((s.n_u, s.n_a))

    def restart(self) -> None:
        """Follow q_u*(q_a) afresh: from the equilibrium this tracker was built at or, for a
        follower, from its leader's last one (whose arrays are never changed in place)."""
        lead = self._leader
        if lead is None:
            self._q, self._G, self._qa_list = self._start.copy(), self._G_start, self._start_list
        else:
            self._q, self._G, self._qa_list = lead._q, lead._G, lead._qa_list

    @contextmanager
    def kept(self) -> Iterator[None]:
        """A block after which the tracker is where it was before it, whatever the block
        evaluated (the arrays it holds are never changed in place)."""
        saved = self._q, self._G, self._qa_list
        try:
            yield
        finally:
            self._q, self._G, self._qa_list = saved

    def follower(self, tolerance: float = FOLLOW_TOLERANCE) -> EquilibriumTracker:
        """A tracker for rollouts from the state this one tracks, on its own ``pin.Data``,
        to ``tolerance``: :meth:`restart` starts it from this tracker's last equilibrium,
        so that a rollout neither moves this one nor depends on the rollouts before it."""
        follower = EquilibriumTracker(self.system, self._start, tolerance)
        follower._leader = self
        return follower

    def posture(self, q: np.ndarray) -> np.ndarray:
        """(q_a, q_u*(q_a)) for q's actuated posture: valid until the next call."""
        s = self.system
        key = q[s.sqa].tolist()
        if key == self._qa_list:  # the same actuated posture as the last call
            return self._q
        found, x = self._continued(q)
        if found is None:  # the branch turned unstable, or tracking failed: descend
            found = lowest_equilibrium(s, x, self.data)
            if found is None:  # cold: from the first equilibrium's unactuated posture
                cold = self._start.copy()
                cold[s.sqa] = q[s.sqa]
                found = lowest_equilibrium(s, cold, self.data)
            if found is not None:
                self._G = self._sensitivity(
                    pin.computeGeneralizedGravityDerivatives(s.model, self.data, found)
                )
            else:  # the last posture's q_u: E_u stays continuous
                found = x
        self._q, self._qa_list = found, key
        return found

    def follows(self, q: np.ndarray) -> bool:
        """Follow the branch to q's actuated posture, as :meth:`posture` does; False where it
        does not reach there (past a fold, where :meth:`posture` would descend to another
        well), and the tracker then stays where it was."""
        key = q[self.system.sqa].tolist()
        if key == self._qa_list:
            return True
        found, _ = self._continued(q)
        if found is None:
            return False
        self._q, self._qa_list = found, key
        return True

    def _continued(self, q: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
        """(the branch's posture at q's actuated posture, or None where Newton from the
        first-order prediction δq_u = (∂q_u*/∂q_a) δq_a fails; the last q_u at q_a)."""
        s = self.system
        qa = q[s.sqa]
        last = self._q
        x = last.copy()
        x[s.sqa] = qa
        step = self._step
        dqa = qa - last[s.sqa] if self._flat else pin.difference(s.model, last, x)[s.sa]
        step[s.su] = self._G.dot(dqa)
        return self._newton(x + step if self._flat else pin.integrate(s.model, x, step)), x

    def _newton(self, x: np.ndarray) -> np.ndarray | None:
        """Newton on g_u = 0 from x; None where it does not converge in TRACKING_STEPS, where
        a step is not finite, or where it converges to an unstable equilibrium."""
        s, step, data, solve = self.system, self._step, self.data, self._neg_solve
        m, su, ix_uu, flat = s.model, s.su, s.ix_uu, self._flat
        for i in range(TRACKING_STEPS):
            K = pin.computeGeneralizedGravityDerivatives(m, data, x)
            try:
                step[su] = solve(K[ix_uu], data.g[su])
            except (ZeroDivisionError, np.linalg.LinAlgError):
                return None
            size = float(step.dot(step))
            if not size < math.inf:  # a singular K_uu or a non-finite posture
                return None
            x = x + step if flat else pin.integrate(m, x, step)
            if size <= self._tolerance2:
                if not self._stable(K[ix_uu]):  # past a neutral posture: a maximum now
                    return None
                if i > 0:  # the prediction missed: ∂q_u*/∂q_a anew (else it still serves)
                    self._G = self._sensitivity(K)
                return x
        return None

    def _stable(self, K_uu: np.ndarray) -> bool:
        """Every eigenvalue of ∂g_u/∂q_u above the neutral tolerance (U has a minimum)."""
        if K_uu.shape[0] == 1:
            return float(K_uu[0, 0]) > self._floor
        return float(np.linalg.eigvalsh(0.5 * (K_uu + K_uu.T))[0]) > self._floor


#: The energy references: E_u's potential from the fixed rest posture, from the moving
#: equilibrium, or "auto" (the equilibrium where gravity couples q_a and q_u and a stable one
#: exists, else rest).
REFERENCES = ("auto", "rest", "equilibrium")
#: The default: the swing's energy wherever gravity couples and a stable equilibrium exists;
#: elsewhere "rest", which is the same where U separates (the crane: bit-identical).
DEFAULT_REFERENCE = "auto"


#: :func:`equilibrium_is_fixed` samples this many actuated postures (seeded: the same each time).
FIXED_SAMPLES, FIXED_SEED = 6, 20261217


def equilibrium_is_fixed(system: UnderactuatedSystem, q_eq: np.ndarray) -> bool:
    """True when q_eq's unactuated posture stays a stable equilibrium (g_u = 0 to 1e-12 of
    the gravity scale, ∂g_u/∂q_u positive definite) at random actuated postures: q_u* does
    not move with q_a, as a crane's payload under a hoist, so E_u about it is E_u from that
    fixed posture."""
    m, d = system.model, system.model.createData()
    rng = np.random.default_rng(FIXED_SEED)
    for _ in range(FIXED_SAMPLES):
        q = pin.integrate(m, pin.neutral(m), rng.uniform(-1.0, 1.0, m.nv))
        q[system.squ] = q_eq[system.squ]
        g = pin.computeGeneralizedGravity(m, d, q)
        scale = gravity_scale(system, q)
        if float(np.max(np.abs(g[system.su]), initial=0.0)) > 1e-12 * scale:
            return False
        eig, _ = stiffness(system, q)
        if eig.size and eig[0] <= STIFFNESS_TOLERANCE * scale:
            return False
    return True


def choose_reference(
    system: UnderactuatedSystem, requested: str
) -> tuple[str, str, EquilibriumTracker | None, np.ndarray | None]:
    """(the reference, why, its tracker where q_u* moves with q_a, the rest posture q_u⁰ it
    implies: q_u* at the neutral actuated posture, or None to keep q_u⁰). ``"auto"``: the equilibrium where gravity couples q_a and q_u and the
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
               "posture (a free-flyer in gravity, an inverted pendulum, a joint on a vertical axis)")  # fmt: skip
        if requested == "auto":
            return "rest", why, None, None
        raise ConfigurationError(f"energy_reference 'equilibrium': {why}", "energy_reference")
    if separates:  # q_u* does not move with q_a: a fixed rest posture, found once
        return "equilibrium", "asked for (gravity separates: q_u* is fixed)", None, q_eq[system.squ]
    if equilibrium_is_fixed(system, q_eq):  # a hoist: it changes U, not where q_u hangs
        why = "gravity couples q_a and q_u, but q_u* does not move with q_a (found once)"
        return "equilibrium", why, None, q_eq[system.squ]
    tracker = EquilibriumTracker(system, q_eq)
    return "equilibrium", "gravity couples q_a and q_u", tracker, q_eq[system.squ]
