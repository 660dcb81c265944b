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


#: (h/2, h, h²/6, h/6) as 0-d arrays, per step size h: numpy 2 multiplies an array by a
#: 0-d array in about 60 % of the time it takes with a Python float (the float's conversion
#: is the difference), for the same bits. Bounded: cleared when it grows past this.
_COEFFICIENT_CACHE = 64
_coefficients: dict[float, tuple[np.ndarray, ...]] = {}


def _step_coefficients(h: float) -> tuple[np.ndarray, ...]:
    c = _coefficients.get(h)
    if c is None:
        if len(_coefficients) >= _COEFFICIENT_CACHE:
            _coefficients.clear()
        c = _coefficients[h] = tuple(np.array(x) for x in (0.5 * h, h, h * h / 6.0, h / 6.0))
    return c


def rk4_step(
    model: pin.Model, q: np.ndarray, v: np.ndarray, h: float, accel: Accel, k1: np.ndarray,
    integrate: Callable[[pin.Model, np.ndarray, np.ndarray], np.ndarray] = pin.integrate,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(q, v) after h, from k1 = accel(q, v) (the caller may need it too);
    ``pin.integrate`` keeps continuous joints and free-flyers on their manifolds
    (``integrate``: see :func:`integrator`)."""
    hh, h1, h2_6, h_6 = _step_coefficients(h)
    v2 = v + k1 * hh
    v3: np.ndarray
    if integrate is _add:  # q + dq inline (the same bits as the call)
        k2 = accel(q + v * hh, v2)
        v3 = v + k2 * hh
        k3 = accel(q + v2 * hh, v3)
        k4 = accel(q + v3 * h1, v + k3 * h1)
    else:
        k2 = accel(integrate(model, q, v * hh), v2)
        v3 = v + k2 * hh
        k3 = accel(integrate(model, q, v2 * hh), v3)
        k4 = accel(integrate(model, q, v3 * h1), v + k3 * h1)
    # v + 2 v2 + 2 v3 + v4 = 6 v + h (k1 + k2 + k3), with v4 = v + h k3: fewer vector ops
    s = k1 + k2
    s += k3
    q = integrate(model, q, v * h1 + s * h2_6)
    s += k2
    s += k3
    s += k4
    s *= h_6
    return q, v + s


class FineGrid:
    """The simulator's fine grid: RK4 on ``substeps`` steps per sample with the actuated
    acceleration held over each step (eq. 7 by :class:`~.held_dynamics.HeldDynamics`), E_u
    after every step. Shared by the plants of :mod:`powervalve.sim.plants` and the
    planner's re-simulation, so that both judge the bound on the same grid."""

    def __init__(self, system: UnderactuatedSystem, substeps: int = DEFAULT_SUBSTEPS) -> None:
        self.system, self.substeps = system, int(substeps)
        self._held = HeldDynamics(system)
        self._integrate = integrator(system.model)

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
            q, v = rk4_step(model, q, v, h, accel, k1, self._integrate)
        e = energy(q, v)
        return q, v, first, max(e_peak, e), e
