"""Actuator limits: one number for every actuated coordinate, ``{joint: value}``, or an
array of n_a; the valve and the planner read them the same way."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .exceptions import ConfigurationError, ShapeError
from .references import actuated_vector
from .system import UnderactuatedSystem

#: A limit: one number for every actuated coordinate, ``{joint: value}``, or an array of n_a.
Limit = float | Mapping[str, float] | Sequence[float] | np.ndarray


def checked_limit(
    system: UnderactuatedSystem, value: Limit | None, name: str, unit: str
) -> np.ndarray | None:
    """The limit per actuated velocity coordinate [unit], positive and finite; None stays None.

    Raises:
        ShapeError, ConfigurationError, UnknownJointError: A wrong length, a value ≤ 0 or not
            finite, a joint that is not actuated.
    """
    if value is None:
        return None
    if isinstance(value, (np.ndarray, list, tuple)):  # one per actuated velocity coordinate
        out = np.asarray(value, dtype=float)
        if out.shape != (system.n_a,):
            raise ShapeError(name, (system.n_a,), out.shape)
        if not np.all(np.isfinite(out)):
            raise ConfigurationError(f"{name} must be finite [{unit}], got {value!r}", name, value)
    else:
        out = actuated_vector(system, value, name, positive=True)  # type: ignore[arg-type]
    if not np.all(out > 0.0):
        raise ConfigurationError(f"{name} must be positive [{unit}], got {value!r}", name, value)
    return out
