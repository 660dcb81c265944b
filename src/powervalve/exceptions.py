"""Exceptions raised by powervalve.

Every error the library raises on bad input derives from :class:`PowerValveError`, and
carries the offending values as attributes. Errors raised by dependencies (Pinocchio's on a
malformed URDF, ``tomllib``'s on a malformed scenario) are caught and raised again as one
of these, so callers need a single ``except PowerValveError``.

Expected outcomes are not exceptions: a step where the valve cannot hold the energy bound
is reported in :class:`powervalve.ValveOutput`, never raised.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence


class PowerValveError(Exception):
    """Base class of every error raised by powervalve."""


class ModelError(PowerValveError):
    """A URDF or Pinocchio model cannot be used (missing, malformed, unsupported)."""


class URDFError(ModelError):
    """A URDF file is missing, unreadable, malformed, or rejected by Pinocchio.

    Attributes:
        path: The file, or ``None`` for an XML string.
    """

    def __init__(self, message: str, path: str | None = None) -> None:
        super().__init__(message)
        self.path = path


class MimicJointError(ModelError):
    """The model has mimic joints, which powervalve refuses (see the message)."""

    def __init__(self, joints: Sequence[str]) -> None:
        self.joints = tuple(joints)
        super().__init__(
            f"mimic joints are not supported: {', '.join(self.joints)}; Pinocchio's "
            "computeCoriolisMatrix is wrong for mimic models, so the valve's power would be "
            "wrong; load with mimic='independent' to make each mimic joint an independent "
            "degree of freedom, or remove the <mimic> tags"
        )


class SingularInertiaError(ModelError):
    """M_uu is not positive definite: some unactuated joints move no mass.

    Attributes:
        joints: Names of the unactuated joints at fault.
    """

    def __init__(self, joints: Sequence[str], min_eigenvalue: float) -> None:
        self.joints = tuple(joints)
        self.min_eigenvalue = float(min_eigenvalue)
        super().__init__(
            "the unactuated inertia M_uu is singular (smallest eigenvalue "
            f"{min_eigenvalue:.3g}): joint(s) {', '.join(self.joints)} move no mass; give "
            "their subtree a mass and inertia, or mark them actuated"
        )


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest choice, or an empty string."""
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


class JointError(PowerValveError):
    """A joint name is wrong for the role it is given.

    Attributes:
        joint: The offending name.
        valid: The names that would have been accepted.
    """

    def __init__(self, message: str, joint: str, valid: Sequence[str]) -> None:
        super().__init__(message)
        self.joint = joint
        self.valid = tuple(valid)


class UnknownJointError(JointError):
    """A joint name that the model does not have."""

    def __init__(self, joint: str, valid: Sequence[str], where: str = "") -> None:
        place = f" in {where}" if where else ""
        super().__init__(
            f"unknown joint '{joint}'{place}{did_you_mean(joint, valid)}; "
            f"joints are: {', '.join(valid)}",
            joint,
            valid,
        )


class FixedJointError(JointError):
    """A fixed joint (no degree of freedom) was named where a moving joint is needed."""

    def __init__(self, joint: str, valid: Sequence[str]) -> None:
        super().__init__(
            f"joint '{joint}' is fixed and has no degree of freedom, so it cannot be "
            f"unactuated; moving joints are: {', '.join(valid)}",
            joint,
            valid,
        )


class PartitionError(PowerValveError):
    """The unactuated set is empty, or covers every joint."""


class ConfigurationError(PowerValveError):
    """A parameter has an invalid value (non-positive limit, wrong mode, ...).

    Attributes:
        name: The parameter.
        value: The value given.
    """

    def __init__(self, message: str, name: str = "", value: object = None) -> None:
        super().__init__(message)
        self.name = name
        self.value = value


class ShapeError(ConfigurationError):
    """An array has the wrong shape; the message gives the expected and the actual one."""

    def __init__(self, name: str, expected: tuple[int, ...], actual: tuple[int, ...]) -> None:
        super().__init__(
            f"{name} must have shape {expected}, got {actual}", name=name, value=actual
        )
        self.expected = expected
        self.actual = actual


class NonFiniteError(ConfigurationError):
    """An input holds NaN or infinity."""


class ValveModeError(ConfigurationError):
    """The valve mode is unknown, or cannot work on this system (see the message)."""


class ScenarioError(PowerValveError):
    """A scenario file is missing, is not TOML, or has a wrong, missing or unknown key.

    Attributes:
        path: The scenario file, when there is one.
        key: The offending key (dotted), when there is one.
    """

    def __init__(self, message: str, path: str | None = None, key: str | None = None) -> None:
        prefix = f"{path}: " if path else ""
        super().__init__(prefix + message)
        self.path = path
        self.key = key


class OutputError(PowerValveError):
    """An output file cannot be written. Nothing partial is left behind."""

    def __init__(self, path: str, reason: str) -> None:
        super().__init__(f"cannot write '{path}': {reason}")
        self.path = path


class PlanError(PowerValveError):
    """The move planner cannot plan this move: a bad request (a horizon ≤ 0, no
    acceleration limit for a minimum-time plan), or no feasible plan (see ``status``).

    Attributes:
        status: The planner's :class:`powervalve.plan.PlanStatus`, when it ran.
    """

    def __init__(self, message: str, status: object = None) -> None:
        super().__init__(message)
        self.status = status


def check_positive(name: str, value: object, unit: str) -> float:
    """``value`` as a positive finite float, else a ConfigurationError that names it and its
    unit [unit]."""
    import math

    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigurationError(
            f"{name} must be a number [{unit}], got {value!r}", name, value
        ) from None
    if not math.isfinite(x) or x <= 0.0:
        raise ConfigurationError(
            f"{name} must be positive and finite [{unit}], got {value!r}", name, value
        )
    return x


def check_count(name: str, value: object) -> int | None:
    """``value`` as None or an int ≥ 1 (an integer type, not a bool), else a
    ConfigurationError that names it."""
    import numbers

    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) < 1:
        raise ConfigurationError(
            f"{name} must be None or an integer ≥ 1, got {value!r}", name, value
        )
    return int(value)


class MissingExtraError(PowerValveError):
    """A part of powervalve needs an optional dependency that is not installed.

    Attributes:
        extra: The extra that brings it (``pip install 'powervalve[extra]'``).
        module: The missing module.
    """

    def __init__(self, extra: str, module: str, what: str) -> None:
        super().__init__(
            f"{what} needs {module}, which is not installed: pip install 'powervalve[{extra}]'"
        )
        self.extra, self.module = extra, module
