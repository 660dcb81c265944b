"""Values given per joint by name: positions into a configuration vector, and numbers per
actuated joint (gains, limits) into a vector in ``system.actuated`` order.

The one home of "joint names to q": the system's :meth:`configuration`, its rest posture,
the references' targets and the planner's target all go through :func:`set_joint`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..exceptions import (
    ConfigurationError,
    JointError,
    NonFiniteError,
    ShapeError,
    UnknownJointError,
)

if TYPE_CHECKING:
    from .system import UnderactuatedSystem

#: A number, or ``{actuated joint: value}`` (a joint with nv > 1: a number or nv numbers).
Gains = float | Mapping[str, float | Sequence[float]]
#: The reference's PD gains of eq. (16) by default, as in the paper's simulation:
#: T_p = diag(2) [1/s²], T_d = diag(2.5) [1/s] (also the plans' tracking gains).
DEFAULT_KP = 2.0
DEFAULT_KD = 2.5
#: ``{joint: position}``: an angle or length, or nq numbers for a joint with nq > 1.
Positions = Mapping[str, float | Sequence[float]]


def set_joint(model: pin.Model, q: np.ndarray, name: str, value: Any, what: str) -> None:
    """Write joint ``name``'s position into q: a continuous joint takes its angle [rad]
    (stored as cos, sin), any other joint nq numbers. ``what`` names the value in errors."""
    j = model.joints[model.getJointId(name)]
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(
            f"{what} position of joint '{name}' is not finite: {value}", name, value
        )
    if j.nq == 2 and j.nv == 1 and arr.size == 1:  # continuous joint: an angle
        q[j.idx_q : j.idx_q + 2] = [np.cos(arr[0]), np.sin(arr[0])]
        return
    if arr.size != j.nq:
        raise ShapeError(f"{what} position of joint '{name}'", (j.nq,), arr.shape)
    q[j.idx_q : j.idx_q + j.nq] = arr


def set_actuated(
    system: UnderactuatedSystem, q: np.ndarray, positions: Positions, what: str
) -> np.ndarray:
    """Write actuated joints' positions into q (in place; returned for chaining).

    Raises:
        JointError: A name is an unactuated joint (which cannot have a target).
        UnknownJointError: A name is not a joint (the message lists the actuated ones).
    """
    actuated = set(system.actuated)
    for name, value in positions.items():
        if name not in actuated:
            if name in system.unactuated:
                raise JointError(
                    f"joint '{name}' is unactuated and cannot have a {what}; "
                    f"actuated joints are: {', '.join(system.actuated)}",
                    name,
                    system.actuated,
                )
            raise UnknownJointError(str(name), system.actuated, f"{what}s")
        set_joint(system.model, q, name, value, what)
    return q


def resolve_targets(
    system: UnderactuatedSystem,
    targets: Sequence[tuple[float, Positions]],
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
    for time, positions in sorted(targets, key=lambda tp: float(tp[0])):
        time = float(time)
        if not np.isfinite(time):
            raise NonFiniteError(f"target time must be finite, got {time}", "time", time)
        q = set_actuated(system, q.copy(), positions, "target")
        out.append((time, q))
    return out


def actuated_vector(
    system: UnderactuatedSystem, gains: Gains, what: str, positive: bool = False
) -> np.ndarray:
    """Per actuated velocity coordinate (``system.actuated`` order), from a number or
    ``{actuated joint: value}`` (a joint with nv > 1 takes a number or nv numbers); every
    actuated joint must be named, and every value finite and ≥ 0 (> 0 with ``positive``)."""
    out = np.zeros(system.n_a)
    if isinstance(gains, Mapping):
        _fill_per_joint(system, out, gains, what)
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


def _fill_per_joint(
    system: UnderactuatedSystem, out: np.ndarray, gains: Mapping[str, Any], what: str
) -> None:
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


def q_shape_error(system: UnderactuatedSystem, shape: tuple[int, ...]) -> ShapeError:
    """The error for a q of the wrong shape; where nq ≠ nv, it says which joints have more
    coordinates than velocities, and how to build q."""
    err = ShapeError("q", (system.nq,), shape)
    if system.nq != system.nv:
        m = system.model
        joints = [
            f"{n} ({j.nq} numbers for {j.nv} velocit{'y' if j.nv == 1 else 'ies'})"
            for n in system.joint_names
            if (j := m.joints[m.getJointId(n)]).nq != j.nv
        ]
        err.args = (
            f"{err.args[0]}; q has more coordinates (nq = {system.nq}) than v (nv = "
            f"{system.nv}): {', '.join(joints)}; a continuous joint takes (cos, sin), "
            "so build q with system.configuration({joint: angle, ...})",
        )
    return err


def finite_vector(name: str, value: Any, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ShapeError(name, (n,), arr.shape)
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} must be finite, got {value}", name, value)
    return arr


def non_finite(x: np.ndarray, what: str, names: Sequence[str], rule: str) -> NonFiniteError:
    """The error for a vector with a NaN or infinite element: it names the first such
    element, by index and coordinate name, and how many there are."""
    bad = np.nonzero(~np.isfinite(x))[0]
    i = int(bad[0])
    more = f" (and {bad.size - 1} more)" if bad.size > 1 else ""
    return NonFiniteError(f"{what}[{i}] ({names[i]}) is {x[i]}{more}: {rule}", what, float(x[i]))


def random_configuration(model: pin.Model, rng: np.random.Generator, spread: float) -> np.ndarray:
    """A configuration drawn from ``rng`` (``pin.randomConfiguration`` draws from Pinocchio's
    own generator, which no seed of ours reaches): the neutral one moved by a tangent
    displacement uniform in [−spread, spread] per velocity coordinate."""
    return pin.integrate(model, pin.neutral(model), rng.uniform(-spread, spread, model.nv))
