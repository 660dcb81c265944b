"""Reference generators for the actuated joints.

A reference is any object with ``acceleration(t, q_a, v_a) -> a_a``: the time [s], the
actuated configuration coordinates (``system.iq_a`` order) and velocities
(``system.idx_a`` order), returning the reference actuated acceleration.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

from .exceptions import (
    ConfigurationError,
    JointError,
    NonFiniteError,
    ShapeError,
    UnknownJointError,
)
from .system import UnderactuatedSystem

Gains = float | Mapping[str, float | Sequence[float]]


@runtime_checkable
class Reference(Protocol):
    """What the simulator and the valve's users need of a reference."""

    def acceleration(self, t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray: ...


class PDReference:
    """The PD law of eq. (16) with piecewise-constant targets, eq. (15):

        q̈_a = −T_p (q_a − q_ad(t)) − T_d q̇_a

    The error q_a − q_ad is ``pin.difference``, so continuous joints wrap correctly.

    Args:
        system: The system.
        targets: ``[(time, {joint: position}), ...]``. Each holds from its time on; a
            joint missing from a target keeps its previous target (initially ``start``).
        kp: T_p [1/s²]: a number, or ``{joint: gain}``.
        kd: T_d [1/s]: a number, or ``{joint: gain}``.
        start: Configuration whose actuated part is the target before the first time.
    """

    def __init__(
        self,
        system: UnderactuatedSystem,
        targets: Sequence[tuple[float, Mapping[str, float | Sequence[float]]]],
        kp: Gains = 2.0,
        kd: Gains = 2.5,
        start: np.ndarray | None = None,
    ) -> None:
        self.system = system
        self.kp = actuated_vector(system, kp, "kp")
        self.kd = actuated_vector(system, kd, "kd")
        resolved = resolve_targets(system, targets, start)
        self._times = [time for time, _ in resolved]
        self._goals = [q for _, q in resolved]
        self._before = system.neutral() if start is None else np.array(start, dtype=float)
        self._full = system.neutral()

    def target(self, t: float) -> np.ndarray:
        """The full configuration whose actuated part is the target at time t."""
        goal = self._before
        for time, q in zip(self._times, self._goals, strict=True):
            if t >= time:
                goal = q
            else:
                break
        return goal

    def acceleration(self, t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray:
        s = self.system
        full = self._full
        full[s.sqa] = q_a
        err = pin.difference(s.model, self.target(t), full)[s.sa]  # q_a − q_ad
        return -self.kp * err - self.kd * v_a  # eq. (16)


def resolve_targets(
    system: UnderactuatedSystem,
    targets: Sequence[tuple[float, Mapping[str, float | Sequence[float]]]],
    start: np.ndarray | None = None,
) -> list[tuple[float, np.ndarray]]:
    """Targets as ``[(time, full configuration)]`` sorted by time: each configuration's
    actuated part is that target, a joint missing from a target keeps its previous one
    (initially ``start``'s, or the neutral one).

    Raises:
        UnknownJointError, JointError: A name is not an actuated joint.
        NonFiniteError: A time or position is not finite.
    """
    q = system.neutral() if start is None else np.array(start, dtype=float)
    out: list[tuple[float, np.ndarray]] = []
    actuated = set(system.actuated)
    for time, positions in sorted(targets, key=lambda tp: float(tp[0])):
        time = float(time)
        if not np.isfinite(time):
            raise NonFiniteError(f"target time must be finite, got {time}", "time", time)
        q = q.copy()
        for name, value in positions.items():
            if name not in actuated:
                if name in system.unactuated:
                    raise JointError(
                        f"joint '{name}' is unactuated and cannot have a target; "
                        f"actuated joints are: {', '.join(system.actuated)}",
                        name,
                        system.actuated,
                    )
                raise UnknownJointError(name, system.actuated, "targets")
            system._set_joint(q, name, value, "target")
        out.append((time, q))
    return out


class SampledReference:
    """A reference from sampled arrays, linearly interpolated:

        a_a(t) = a_s(t) + kp (q_s(t) − q_a) + kd (v_s(t) − v_a)

    With kp = kd = 0 (default) it is pure feedforward. Beyond the last sample the last
    values hold. q_s is subtracted coordinate-wise, so use it with joints whose nq = nv.

    Args:
        t: Sample times [s], shape (N,), strictly increasing.
        q_a: Actuated configurations, shape (N, nq_a).
        v_a: Actuated velocities, shape (N, n_a).
        a_a: Actuated accelerations, shape (N, n_a).
        kp: Tracking gain on position, a number [1/s²].
        kd: Tracking gain on velocity, a number [1/s].
    """

    def __init__(
        self,
        t: np.ndarray,
        q_a: np.ndarray,
        v_a: np.ndarray,
        a_a: np.ndarray,
        kp: float = 0.0,
        kd: float = 0.0,
    ) -> None:
        self.t = np.asarray(t, dtype=float)
        n = self.t.shape[0] if self.t.ndim == 1 else -1
        if self.t.ndim != 1 or n < 1:
            raise ShapeError("t", (max(n, 1),), self.t.shape)
        if np.any(np.diff(self.t) <= 0):
            raise ConfigurationError("sample times t must be strictly increasing", "t")
        arrays = []
        for name, x in (("q_a", q_a), ("v_a", v_a), ("a_a", a_a)):
            x = np.asarray(x, dtype=float)
            if x.ndim == 1:
                x = x[:, None]
            if x.ndim != 2 or x.shape[0] != n:
                raise ShapeError(name, (n, x.shape[-1] if x.ndim else 1), x.shape)
            if not np.all(np.isfinite(x)):
                raise NonFiniteError(f"{name} must be finite", name)
            arrays.append(x)
        self.q_a, self.v_a, self.a_a = arrays
        self.kp, self.kd = float(kp), float(kd)

    def _at(self, x: np.ndarray, t: float) -> np.ndarray:
        return np.array([np.interp(t, self.t, x[:, j]) for j in range(x.shape[1])])

    def acceleration(self, t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray:
        a = self._at(self.a_a, t)
        if self.kp:
            a = a + self.kp * (self._at(self.q_a, t) - q_a)
        if self.kd:
            a = a + self.kd * (self._at(self.v_a, t) - v_a)
        return a


class CallableReference:
    """Wraps a function ``f(t, q_a, v_a) -> a_a`` as a reference."""

    def __init__(self, function: Callable[[float, np.ndarray, np.ndarray], np.ndarray]) -> None:
        if not callable(function):
            raise ConfigurationError("CallableReference needs a callable", "function", function)
        self.function = function

    def acceleration(self, t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray:
        return np.asarray(self.function(t, q_a, v_a), dtype=float)


def as_reference(obj: object) -> Reference:
    """An object with ``acceleration``, or a callable wrapped in :class:`CallableReference`."""
    if hasattr(obj, "acceleration"):
        return obj  # type: ignore[return-value]
    if callable(obj):
        return CallableReference(obj)  # type: ignore[arg-type]
    raise ConfigurationError(
        "a reference needs a method acceleration(t, q_a, v_a), or must be callable",
        "reference",
        obj,
    )


def actuated_vector(
    system: UnderactuatedSystem, gains: Gains, what: str, positive: bool = False
) -> np.ndarray:
    """Per actuated velocity coordinate (``system.actuated`` order), from a number or
    ``{actuated joint: value}`` (a joint with nv > 1 takes a number or nv numbers); every
    actuated joint must be named, and every value finite and ≥ 0 (> 0 with ``positive``)."""
    out = np.zeros(system.n_a)
    if isinstance(gains, Mapping):
        offset = {}
        i = 0
        for name in system.actuated:
            nv = system.model.joints[system.model.getJointId(name)].nv
            offset[name] = (i, nv)
            i += nv
        for name in gains:
            if name not in offset:
                raise UnknownJointError(str(name), system.actuated, what)
        missing = [n for n in system.actuated if n not in gains]
        if missing:
            raise ConfigurationError(
                f"{what} has no value for actuated joint(s): {', '.join(missing)}", what, gains
            )
        for name, value in gains.items():
            i, nv = offset[name]
            arr = (
                np.broadcast_to(np.asarray(value, dtype=float), (nv,))
                if np.ndim(value) == 0
                else np.asarray(value, dtype=float)
            )
            if arr.shape != (nv,):
                raise ShapeError(f"{what}.{name}", (nv,), arr.shape)
            out[i : i + nv] = arr
    else:
        try:
            out[:] = float(gains)
        except (TypeError, ValueError):
            raise ConfigurationError(
                f"{what} must be a number or a table per joint, got {gains!r}", what, gains
            ) from None
    if not np.all(np.isfinite(out)):
        raise NonFiniteError(f"{what} must be finite", what, gains)
    if np.any(out <= 0) if positive else np.any(out < 0):
        kind = "positive" if positive else "non-negative"
        raise ConfigurationError(f"{what} must be {kind}, got {gains!r}", what, gains)
    return out
