"""Reference generators for the actuated joints, and what a reference is
(:class:`Reference`).

A reference gives ``acceleration(t, q_a, v_a) -> a_a``: from the time [s], the actuated
configuration coordinates (``system.iq_a`` order) and velocities (``system.idx_a`` order),
the reference actuated acceleration. Any object with that method, or any such function,
works (:func:`as_reference` completes it).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

from ..exceptions import (
    ConfigurationError,
    NonFiniteError,
    ShapeError,
)
from ..model.joint_values import DEFAULT_KD, DEFAULT_KP, Gains, actuated_vector, resolve_targets
from ..model.system import UnderactuatedSystem


@runtime_checkable
class Reference(Protocol):
    """Everything :func:`powervalve.rollout` calls on a reference, each sample in this
    order: :meth:`observe`, :meth:`acceleration`, :meth:`certified_limit` (and, where it
    returns a limit, :meth:`certifies`); and :meth:`plan_summary` once, at the end.
    :class:`BaseReference` gives the defaults of the others; :func:`as_reference`
    completes an object that has only ``acceleration``."""

    def acceleration(self, t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray:
        """The reference actuated acceleration at time t [s], from the actuated
        configuration coordinates (``system.iq_a`` order) and velocities (``system.idx_a``)."""
        ...

    def observe(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """The full measured state before :meth:`acceleration` (a planner plans from it)."""
        ...

    def certified_limit(self, t: float, q: np.ndarray, v: np.ndarray) -> float | None:
        """The E_umax [J] that following this reference from (q, v) keeps to rest, if it can
        certify one (a plan still on its states); None otherwise."""
        ...

    def certifies(self, models: tuple[UnderactuatedSystem, ...]) -> bool:
        """Whether :meth:`certified_limit` speaks for the E_u of each of ``models`` (those
        a valve bounds, ``PowerValve.models``): a plan certifies the E_u of the models it
        was planned on, and of no other."""
        ...

    def plan_summary(self) -> dict[str, Any]:
        """What :class:`powervalve.Trajectory` records of a planned run (empty otherwise)."""
        ...


class BaseReference:
    """The defaults of :class:`Reference`'s optional methods: observes nothing, certifies
    nothing, planned nothing. Subclass it and define ``acceleration``."""

    def observe(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        return None

    def certified_limit(self, t: float, q: np.ndarray, v: np.ndarray) -> float | None:
        return None

    def certifies(self, models: tuple[UnderactuatedSystem, ...]) -> bool:
        """True: a reference that certifies a limit answers for the valve's models itself."""
        return True

    def plan_summary(self) -> dict[str, Any]:
        return {}


class PDReference(BaseReference):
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
        kp: Gains = DEFAULT_KP,
        kd: Gains = DEFAULT_KD,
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


class SampledReference(BaseReference):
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


class CallableReference(BaseReference):
    """Wraps a function ``f(t, q_a, v_a) -> a_a`` as a reference."""

    def __init__(self, function: Callable[[float, np.ndarray, np.ndarray], np.ndarray]) -> None:
        if not callable(function):
            raise ConfigurationError("CallableReference needs a callable", "function", function)
        self.function = function

    def acceleration(self, t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray:
        return np.asarray(self.function(t, q_a, v_a), dtype=float)


def as_reference(obj: object) -> Reference:
    """A :class:`Reference`: the object itself, the object completed with
    :class:`BaseReference`'s defaults for the methods it lacks, or a callable wrapped in
    :class:`CallableReference`."""
    if isinstance(obj, Reference):
        return obj
    if hasattr(obj, "acceleration"):
        return _Completed(obj)
    if callable(obj):
        return CallableReference(obj)  # type: ignore[arg-type]
    raise ConfigurationError(
        "a reference needs a method acceleration(t, q_a, v_a), or must be callable",
        "reference",
        obj,
    )


class _Completed(BaseReference):
    """An object with ``acceleration``, and whichever of the optional methods it defines."""

    def __init__(self, obj: Any) -> None:
        self._obj = obj
        for name in ("observe", "certified_limit", "certifies", "plan_summary"):
            if hasattr(obj, name):
                setattr(self, name, getattr(obj, name))

    def acceleration(self, t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray:
        return self._obj.acceleration(t, q_a, v_a)  # type: ignore[no-any-return]
