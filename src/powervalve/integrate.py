"""One classical RK4 step of the held-acceleration dynamics, on the configuration manifold.

Shared by the simulator (:func:`powervalve.rollout`) and the braking lookahead: both hold
a_a over a step and take a_u from eq. (7).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

#: accel(q, v) -> ([a_a; a_u], M(q))
Accel = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def rk4_step(model: pin.Model, q: np.ndarray, v: np.ndarray, h: float, accel: Accel, k1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) after h, from k1 = accel(q, v)[0] (the caller usually needs its M too);
    ``pin.integrate`` keeps continuous joints and free-flyers on their manifolds."""
    v2 = v + k1 * (0.5 * h)
    k2 = accel(pin.integrate(model, q, v * (0.5 * h)), v2)[0]
    v3 = v + k2 * (0.5 * h)
    k3 = accel(pin.integrate(model, q, v2 * (0.5 * h)), v3)[0]
    v4 = v + k3 * h
    k4 = accel(pin.integrate(model, q, v3 * h), v4)[0]
    q = pin.integrate(model, q, (v + 2.0 * v2 + 2.0 * v3 + v4) * (h / 6.0))
    return q, v + (k1 + 2.0 * k2 + 2.0 * k3 + k4) * (h / 6.0)
