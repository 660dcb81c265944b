"""Actuator limits: one number for every actuated coordinate, ``{joint: value}``, or an
array of n_a; the valve and the planner read them the same way."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..exceptions import ConfigurationError, ShapeError
from .joint_values import actuated_vector
from .system import UnderactuatedSystem

#: A limit: one number for every actuated coordinate, ``{joint: value}``, an array of n_a,
#: or "urdf" (the URDF's own limits: velocity only, see :func:`urdf_velocity_limit`).
Limit = float | Mapping[str, float] | Sequence[float] | np.ndarray | str
URDF_HINT = ' (or "urdf")'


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
    if isinstance(value, str):
        if value != "urdf" or name != "velocity_limit":
            raise ConfigurationError(
                f"{name} must be a number, a table per joint or one per actuated coordinate"
                f"{URDF_HINT if name == 'velocity_limit' else ''}, got {value!r}",
                name,
                value,
            )
        return urdf_velocity_limit(system)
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


def urdf_velocity_limit(system: UnderactuatedSystem) -> np.ndarray:
    """The URDF's ``<limit velocity=…>`` of each actuated velocity coordinate [m/s, rad/s].

    Raises:
        ConfigurationError: An actuated joint whose URDF gives no (or a zero) velocity limit;
            the message names them.
    """
    out = np.asarray(system.model.velocityLimit, dtype=float)[system.idx_a]
    names = [n for n in system.coordinate_names("v") if n.split(":")[0] in system.actuated]
    missing = [n for n, x in zip(names, out, strict=True) if not (np.isfinite(x) and x > 0.0)]
    if missing:
        raise ConfigurationError(
            f"the URDF gives no velocity limit for actuated joint(s): {', '.join(missing)}; "
            "give velocity_limit as numbers instead",
            "velocity_limit",
            "urdf",
        )
    return out
