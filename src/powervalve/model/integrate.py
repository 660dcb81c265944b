"""One classical RK4 step of the held-acceleration dynamics, on the configuration manifold.

Shared by the simulator (:func:`powervalve.rollout`) and the braking lookahead: both hold
a_a over a step and take a_u from eq. (7) (:class:`~.held_dynamics.HeldDynamics`).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .held_dynamics import HeldDynamics

if TYPE_CHECKING:
    from .system import UnderactuatedSystem

#: RK4 substeps per sample of the simulator: the fine grid on which the bound is judged.
DEFAULT_SUBSTEPS = 3


def fine_grid_peak(energy: np.ndarray, energy_peak: np.ndarray) -> float:
    """The largest E_u of a run on the fine grid [J]: at the samples and inside each."""
    return float(max(energy_peak.max(initial=-np.inf), energy.max()))


def checked_substeps(value: object) -> int:
    """``substeps`` as an int ≥ 1 (an integer type, not a bool), or a ConfigurationError."""
    from ..exceptions import ConfigurationError

    try:
        n = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        n = 0
    if isinstance(value, bool) or n < 1:
        raise ConfigurationError(
            f"substeps must be an integer ≥ 1, got {value!r}", "substeps", value
        )
    return int(n)


#: accel(q, v) -> [a_a; a_u] (in v order)
Accel = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _add(model: pin.Model, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    return q + dq


def integrator(model: pin.Model) -> Callable[[pin.Model, np.ndarray, np.ndarray], np.ndarray]:
    """``pin.integrate``, or plain addition where every joint's configuration is its own
    tangent space (nq = nv: revolute, prismatic), where ``pin.integrate`` computes q + dq
    too (the same bits, without the call's overhead)."""
    return _add if model.nq == model.nv else pin.integrate


#: Joints whose configuration space does not commute, by Pinocchio's short name: their
#: exponential map, the Jacobian of its logarithm, and the rows of se(3) they span.
_LIE_JOINTS = {
    "JointModelFreeFlyer": (pin.exp6, pin.Jlog6, None),
    "JointModelSpherical": (pin.exp3, pin.Jlog3, None),
    "JointModelPlanar": (pin.exp6, pin.Jlog6, np.array([0, 1, 5])),  # SE(2) in SE(3)
}


class LieCorrection:
    """The dexp⁻¹ terms that make RK4 of fourth order on joints whose configuration space
    does not commute (Munthe-Kaas' RKMK): a stage at q ⊕ Ω with velocity ξ moves Ω at
    dexp⁻¹_Ω(ξ) = Jlog(exp(Ω)) ξ, not ξ; without it the step is of second order in those
    joints' configuration. Built by :func:`lie_correction`; the rates of all its blocks
    are one vector, in the order of their velocity indices."""

    def __init__(self, blocks: list[tuple[slice, Callable, Callable, np.ndarray | None]]) -> None:
        self.blocks = blocks
        # one joint without a subgroup (a free-flyer): a slice and no loop
        self._single = blocks[0][1:3] if len(blocks) == 1 and blocks[0][3] is None else None
        self.index: slice | np.ndarray = (
            blocks[0][0]
            if len(blocks) == 1
            else np.concatenate([np.arange(b[0].start, b[0].stop) for b in blocks])
        )

    def rates(self, dq: np.ndarray, v: np.ndarray) -> np.ndarray:
        """dexp⁻¹_Ω(ξ) on the blocks, from a stage's displacement dq and velocity v."""
        single = self._single
        if single is not None:
            s = self.index
            return single[1](single[0](dq[s])).dot(v[s])
        out = []
        for s, exp, jlog, rows in self.blocks:
            if rows is None:
                out.append(jlog(exp(dq[s])).dot(v[s]))
            else:  # a subgroup: embedded in the larger group, the Jacobian restricted
                full = np.zeros(6)
                full[rows] = dq[s]
                out.append(jlog(exp(full))[np.ix_(rows, rows)].dot(v[s]))
        return np.concatenate(out)

    def end(self, dq: np.ndarray, h: float, v: np.ndarray, k2: np.ndarray, k3: np.ndarray,
            k4: np.ndarray) -> None:  # fmt: skip
        """The blocks of the step's displacement: h/6 (k1 + 2 k2 + 2 k3 + k4), k1 = v."""
        s = self.index
        dq[s] = (v[s] + k4 + 2.0 * (k2 + k3)) * (h / 6.0)


def lie_correction(model: pin.Model) -> LieCorrection | None:
    """The :class:`LieCorrection` of a model's free-flyer, spherical and planar joints, or
    None where every joint's configuration space commutes (revolute, prismatic, continuous,
    ...). Composite joints are not looked into."""
    blocks = []
    for joint in model.joints[1:]:
        kind = _LIE_JOINTS.get(joint.shortname())
        if kind is not None:
            blocks.append((slice(joint.idx_v, joint.idx_v + joint.nv), *kind))
    return LieCorrection(blocks) if blocks else None


#: The step as four products of a small coefficient matrix with the stacked stages, per
#: step size h and per form (with or without q among the rows): a product of a 2 x k
#: matrix with k rows costs less than one numpy operation on a vector, where the stages
#: written as vector sums cost two to four each; each matrix spans all rows (zeros where a
#: stage is not yet known: a product with the whole stack is faster than with a slice of
#: it). Bounded: cleared when it grows past this.
_TABLEAU_CACHE = 64
_tableaus: dict[tuple[float, bool], tuple[np.ndarray, ...]] = {}


def _tableau(h: float, with_q: bool) -> tuple[np.ndarray, ...]:
    """The products that give, from the rows [q;] v, a1, a2, a3, a4, the stages' (q or its
    tangent displacement, v) and the step's end: q_2 = q + ½h v, v_2 = v + ½h a1;
    q_3 = q + ½h v_2, v_3 = v + ½h a2; q_4 = q + h v_3, v_4 = v + h a3; and
    q' = q + h v + h²/6 (a1 + a2 + a3), v' = v + h/6 (a1 + 2 a2 + 2 a3 + a4)."""
    key = (h, with_q)
    t = _tableaus.get(key)
    if t is None:
        if len(_tableaus) >= _TABLEAU_CACHE:
            _tableaus.clear()
        hh, h6 = 0.5 * h, h / 6.0
        rows = (  # the (q, v) coefficients of the rows v, a1, a2, a3, a4
            ([hh, 0.0, 0.0, 0.0, 0.0], [1.0, hh, 0.0, 0.0, 0.0]),
            ([hh, hh * hh, 0.0, 0.0, 0.0], [1.0, 0.0, hh, 0.0, 0.0]),
            ([h, 0.0, h * hh, 0.0, 0.0], [1.0, 0.0, 0.0, h, 0.0]),
            ([h, h * h6, h * h6, h * h6, 0.0], [1.0, h6, 2.0 * h6, 2.0 * h6, h6]),
        )
        t = _tableaus[key] = tuple(
            np.array([[1.0, *qr], [0.0, *vr]] if with_q else [qr, vr]) for qr, vr in rows
        )
    return t


def rk4_step(
    model: pin.Model, q: np.ndarray, v: np.ndarray, h: float, accel: Accel, k1: np.ndarray,
    integrate: Callable[[pin.Model, np.ndarray, np.ndarray], np.ndarray] = pin.integrate,
    lie: LieCorrection | None = None,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(q, v) after h, from k1 = accel(q, v) (the caller may need it too);
    ``pin.integrate`` keeps continuous joints and free-flyers on their manifolds
    (``integrate``: see :func:`integrator`), and ``lie`` (:func:`lie_correction`) makes the
    step of fourth order on free-flyer, spherical and planar joints too (without it, of
    second order in their configuration). The returned arrays are new."""
    if integrate is _add:  # q among the rows: each product gives the stage's q and v
        c2, c3, c4, c5 = _tableau(h, True)
        S = np.zeros((6, q.shape[0]))
        S[0], S[1], S[2] = q, v, k1
        Y = c2.dot(S)
        S[3] = accel(Y[0], Y[1])
        Y = c3.dot(S)
        S[4] = accel(Y[0], Y[1])
        Y = c4.dot(S)
        S[5] = accel(Y[0], Y[1])
        Y = c5.dot(S)
        return Y[0], Y[1]
    c2, c3, c4, c5 = _tableau(h, False)  # rows from v: the products give (dq, v)
    S = np.zeros((5, v.shape[0]))
    S[0], S[1] = v, k1
    Y = c2.dot(S)
    S[2] = accel(integrate(model, q, Y[0]), Y[1])
    if lie is None:
        Y = c3.dot(S)
        S[3] = accel(integrate(model, q, Y[0]), Y[1])
        Y = c4.dot(S)
        S[4] = accel(integrate(model, q, Y[0]), Y[1])
        Y = c5.dot(S)
        return integrate(model, q, Y[0]), Y[1]
    # RKMK: on the Lie blocks each stage's displacement moves at dexp⁻¹(ξ), not ξ
    ix = lie.index
    r2 = lie.rates(Y[0], Y[1])
    Y = c3.dot(S)
    Y[0][ix] = r2 * (0.5 * h)
    S[3] = accel(integrate(model, q, Y[0]), Y[1])
    r3 = lie.rates(Y[0], Y[1])
    Y = c4.dot(S)
    Y[0][ix] = r3 * h
    S[4] = accel(integrate(model, q, Y[0]), Y[1])
    r4 = lie.rates(Y[0], Y[1])
    Y = c5.dot(S)
    lie.end(Y[0], h, v, r2, r3, r4)
    return integrate(model, q, Y[0]), Y[1]


class FineGrid:
    """The simulator's fine grid: RK4 (of fourth order on every joint, free-flyers
    included: :class:`LieCorrection`) on ``substeps`` steps per sample with the actuated
    acceleration held over each step (eq. 7 by :class:`~.held_dynamics.HeldDynamics`), E_u
    after every step. Shared by the plants of :mod:`powervalve.sim.plants` and the
    planner's re-simulation, so that both judge the bound on the same grid."""

    def __init__(self, system: UnderactuatedSystem, substeps: int = DEFAULT_SUBSTEPS) -> None:
        self.system, self.substeps = system, int(substeps)
        self._held = HeldDynamics(system)
        self._integrate = integrator(system.model)
        self._lie = lie_correction(system.model)  # fourth order on free-flyers too

    def sample(
        self, q: np.ndarray, v: np.ndarray, a_a: np.ndarray, dt: float,
        actuation: Callable[[float], np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:  # fmt: skip
        """One sample of dt [s] from (q, v) with ``a_a`` held, or with what ``actuation(h)``
        returns for each step of h (an actuator's lag). Returns (q, v after the sample; the
        full acceleration at its start, in v order; the largest E_u inside the sample, end
        point included; E_u at its end) [J]."""
        held, model = self._held, self.system.model
        accel, energy = held.acceleration, held.energy
        h = dt / self.substeps
        held.hold(a_a)
        first = np.empty(0)
        e_peak = -math.inf
        for j in range(self.substeps):
            if actuation is not None:
                held.hold(actuation(h))
            k1 = accel(q, v)
            if j == 0:
                first = k1
            else:  # E_u on the fine grid
                e_peak = max(e_peak, energy(q, v))
            q, v = rk4_step(model, q, v, h, accel, k1, self._integrate, self._lie)
        e = energy(q, v)
        return q, v, first, max(e_peak, e), e
