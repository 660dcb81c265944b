"""Where the default valve may choose its acceleration (docs/design.md §4).

Without actuator limits, the ball |a| ≤ R with R the largest of the reference's and the
isolating acceleration's magnitudes: the valve never asks for more than the reference or
the isolation does. With limits, the box lo ≤ a ≤ hi of what the actuators can do over
the coming sample: |a_j| ≤ A_j and, with a velocity limit V_j, |v_j + a_j T_s| ≤ V_j. The
valve may then brake harder than the reference, up to the limits.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.linalg import norm


class Ball:
    """|a| ≤ radius."""

    def __init__(self, radius: float) -> None:
        self.radius = radius

    def pull_in(self, x: np.ndarray) -> np.ndarray:
        """The nearest point of the region along x's ray (the sphere for the ball)."""
        size = norm(x)
        return x * (self.radius / size) if size > self.radius else x

    def contains(self, x: np.ndarray) -> bool:
        return norm(x) <= self.radius

    def lowest(self, g: np.ndarray) -> np.ndarray:
        """The point of the region that minimises gᵀa."""
        return g * (-self.radius / norm(g))


class Box:
    """lo ≤ a ≤ hi, per actuated coordinate."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray) -> None:
        self.lo, self.hi = lo, hi
        reach = np.maximum(-lo, hi)
        self.radius = math.sqrt(float(reach.dot(reach)))

    @classmethod
    def at(cls, accel: np.ndarray, v_a: np.ndarray, dt: float, velocity: np.ndarray | None) -> Box:
        """The box at a state: |a| ≤ accel, and no sample ending beyond ``velocity``."""
        if velocity is None:
            return cls(-accel, accel)
        lo = np.clip((-velocity - v_a) / dt, -accel, accel)
        hi = np.clip((velocity - v_a) / dt, -accel, accel)
        return cls(lo, hi)

    def pull_in(self, x: np.ndarray) -> np.ndarray:
        return np.clip(x, self.lo, self.hi)

    def contains(self, x: np.ndarray) -> bool:
        return bool(np.all(x >= self.lo) and np.all(x <= self.hi))

    def lowest(self, g: np.ndarray) -> np.ndarray:
        return np.where(
            g > 0.0, self.lo, np.where(g < 0.0, self.hi, np.clip(0.0, self.lo, self.hi))
        )


Region = Ball | Box
