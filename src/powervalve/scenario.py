"""Scenario files (TOML; the README's "Scenario file"). Paths are relative to the file; SI units, radians.

Required keys: ``urdf``, ``unactuated``, ``dt``, ``duration``, ``energy_limit``.
Optional: ``gravity``, ``substeps``, ``free_flyer``, ``[initial]``, ``[rest]``,
``[reference]`` (``type`` = "pd" or "planned", ``kp``, ``kd``, ``objective`` =
"minimum_time" or "fixed_horizon", ``horizon``, ``[[reference.targets]]``), ``[limits]``
(``acceleration``, ``velocity``: a number, or a table per actuated joint), ``[valve]``
(``mode``), ``[uncertainty.<link>]`` (``mass``, ``com_scale``, ``inertia_scale``: ranges
[low, high]; the valve holds the bound for every plant in the box).
Unknown keys are rejected with a "did you mean" hint.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import PowerValveError, ScenarioError, did_you_mean
from .integrate import DEFAULT_SUBSTEPS
from .references import PDReference, Reference
from .system import UnderactuatedSystem
from .uncertainty import ParameterBox, UncertaintyError
from .valve import MODES, PowerValve

_TOP = {
    "urdf": True, "unactuated": True, "dt": True, "duration": True, "energy_limit": True,
    "gravity": False, "substeps": False, "free_flyer": False, "initial": False,
    "rest": False, "reference": False, "valve": False, "limits": False, "uncertainty": False,
}  # fmt: skip
_REFERENCE = {"kp", "kd", "targets", "type", "objective", "horizon", "node_dt"}
_REFERENCE_TYPES = ("pd", "planned")
_OBJECTIVES = ("minimum_time", "fixed_horizon")
_LIMITS = {"acceleration", "velocity"}
_VALVE = {"mode"}

Positions = dict[str, float | list[float]]


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario. Build its parts with :meth:`system`, :meth:`valve`,
    :meth:`reference` and :meth:`initial_configuration`, or run it with
    :func:`powervalve.simulate`."""

    urdf: Path
    unactuated: list[str]
    dt: float
    duration: float
    energy_limit: float
    gravity: list[float] | None = None
    substeps: int = DEFAULT_SUBSTEPS
    free_flyer: bool = False
    initial: Positions = field(default_factory=dict)
    rest: Positions = field(default_factory=dict)
    kp: float | dict[str, float] = 2.0
    kd: float | dict[str, float] = 2.5
    targets: list[tuple[float, Positions]] = field(default_factory=list)
    mode: str | None = None
    path: Path | None = None
    reference_type: str = "pd"
    """``"pd"`` (eqs. 15–16) or ``"planned"`` (:class:`powervalve.PlannedReference`)."""
    objective: str = "minimum_time"
    horizon: float | None = None
    """Planned, ``objective = "fixed_horizon"``: each move's duration [s]."""
    node_dt: float | None = None
    """Planned: the planner's node spacing [s] (default: from the swing period)."""
    acceleration_limit: float | dict[str, float] | None = None
    """``[limits] acceleration`` [m/s², rad/s²]: honoured by the planner and the default valve."""
    velocity_limit: float | dict[str, float] | None = None
    """``[limits] velocity`` [m/s, rad/s]: honoured by the planner, and by the default valve
    where an acceleration limit is given."""
    uncertainty: ParameterBox | None = None
    """``[uncertainty.<link>]``: the box of link parameters the valve holds the bound for
    (mode "predictive"), and that :func:`powervalve.montecarlo` draws plants from."""

    def system(self) -> UnderactuatedSystem:
        return self._wrap(
            lambda: UnderactuatedSystem.from_urdf(
                self.urdf, self.unactuated, rest=self.rest or None, gravity=self.gravity,
                free_flyer=self.free_flyer,
            )
        )  # fmt: skip

    def valve(self, system: UnderactuatedSystem, mode: str | None = None) -> PowerValve:
        """The valve; ``mode=None`` takes the scenario's mode (or the library default). The
        ``[limits]`` and the ``[uncertainty]`` box go to mode "predictive"; the paper's valve
        and "none" know only the nominal model, and no limits."""
        mode = mode if mode is not None else self.mode
        if mode not in (None, "predictive"):
            return self._wrap(lambda: PowerValve(system, self.energy_limit, self.dt, mode))
        accel = self.acceleration_limit
        return self._wrap(lambda: PowerValve(
            system, self.energy_limit, self.dt, mode, acceleration_limit=accel,
            velocity_limit=self.velocity_limit if accel is not None else None,
            uncertainty=self.uncertainty,
        ))  # fmt: skip

    def initial_configuration(self, system: UnderactuatedSystem) -> np.ndarray:
        return self._wrap(lambda: system.configuration(self.initial))

    def reference(self, system: UnderactuatedSystem) -> Reference:
        """The PD reference, or, with ``type = "planned"``, the planner's."""
        q0 = self.initial_configuration(system)
        if self.reference_type == "planned":
            from .plan import PlannedReference

            return self._wrap(lambda: PlannedReference(
                system, self.targets, energy_limit=self.energy_limit,
                acceleration_limit=self.acceleration_limit, velocity_limit=self.velocity_limit,
                horizon=self.horizon if self.objective == "fixed_horizon" else None, dt=self.dt,
                start=q0, kp=self.kp, kd=self.kd, node_dt=self.node_dt, substeps=self.substeps,
            ))  # fmt: skip
        return self._wrap(lambda: PDReference(system, self.targets, self.kp, self.kd, start=q0))

    def _wrap(self, build: Any) -> Any:
        """Prefix errors about the scenario's content with the scenario's path."""
        try:
            return build()
        except ScenarioError:
            raise
        except PowerValveError as exc:
            if self.path is None:
                raise
            raise ScenarioError(str(exc), str(self.path)) from exc


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read and validate a scenario file.

    Raises:
        ScenarioError: Missing file, not TOML, a missing, unknown or ill-typed key.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ScenarioError(f"scenario file not found: '{p}'") from None
    except IsADirectoryError:
        raise ScenarioError(f"scenario path is a directory: '{p}'") from None
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file '{p}': {exc.strerror}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ScenarioError("not UTF-8 text", str(p)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML: {exc}", str(p)) from None
    return parse_scenario(data, base=p.parent, path=p)


def parse_scenario(
    data: Mapping[str, Any], base: Path | None = None, path: Path | None = None
) -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML)."""
    where = str(path) if path else None

    def fail(msg: str, key: str | None = None) -> ScenarioError:
        return ScenarioError(msg, where, key)

    _known_keys(data, set(_TOP), "", fail)
    for key, required in _TOP.items():
        if required and key not in data:
            raise fail(f"missing required key '{key}'", key)
    ref = _table(data, "reference", _REFERENCE, fail)
    limits = _table(data, "limits", _LIMITS, fail)
    valve = _table(data, "valve", _VALVE, fail)
    planning = _planning(ref, fail)
    acceleration_limit = _limit(limits.get("acceleration"), "limits.acceleration", fail)
    if (
        planning["reference_type"] == "planned"
        and planning["objective"] == "minimum_time"
        and acceleration_limit is None
    ):
        raise fail("a minimum-time plan needs [limits] acceleration (a number, or one per actuated joint)",
                   "limits.acceleration")  # fmt: skip
    mode = valve.get("mode")
    if mode is not None and mode not in MODES:
        raise fail(
            f"unknown valve mode '{mode}'{did_you_mean(str(mode), MODES)}; modes are: {', '.join(MODES)}",
            "valve.mode",
        )
    return Scenario(
        **_model_keys(data, base, fail), dt=_positive(data, "dt", fail),
        duration=_positive(data, "duration", fail), energy_limit=_positive(data, "energy_limit", fail),
        initial=_positions(data.get("initial", {}), "initial", fail),
        rest=_positions(data.get("rest", {}), "rest", fail),
        kp=_gain(ref.get("kp", 2.0), "reference.kp", fail), kd=_gain(ref.get("kd", 2.5), "reference.kd", fail),
        targets=_targets(ref, fail), mode=mode, path=path, **planning,
        acceleration_limit=acceleration_limit,
        velocity_limit=_limit(limits.get("velocity"), "limits.velocity", fail),
        uncertainty=_uncertainty(data.get("uncertainty"), fail),
    )  # fmt: skip


def _table(data: Mapping[str, Any], key: str, known: set[str], fail: Any) -> Mapping[str, Any]:
    table = data.get(key, {})
    if not isinstance(table, Mapping):
        raise fail(f"[{key}] must be a table", key)
    _known_keys(table, known, key + ".", fail)
    return table


def _model_keys(data: Mapping[str, Any], base: Path | None, fail: Any) -> dict[str, Any]:
    """urdf, unactuated, gravity, substeps, free_flyer."""
    urdf = data["urdf"]
    if not isinstance(urdf, str) or not urdf:
        raise fail("'urdf' must be a path string", "urdf")
    urdf_path = Path(urdf)
    if not urdf_path.is_absolute():
        urdf_path = (base or Path(".")) / urdf_path
    unactuated = data["unactuated"]
    if isinstance(unactuated, str):
        unactuated = [unactuated]
    if not isinstance(unactuated, list) or not all(isinstance(n, str) for n in unactuated):
        raise fail("'unactuated' must be a list of joint names", "unactuated")
    gravity = None
    if "gravity" in data:
        g = data["gravity"]
        if not (isinstance(g, list) and len(g) == 3 and all(_is_number(x) for x in g)):
            raise fail("'gravity' must be a list of 3 numbers [m/s²]", "gravity")
        if not all(math.isfinite(float(x)) for x in g):
            raise fail(f"'gravity' must be finite, got {g}", "gravity")
        gravity = [float(x) for x in g]
    substeps = data.get("substeps", DEFAULT_SUBSTEPS)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise fail(f"'substeps' must be an integer ≥ 1, got {substeps!r}", "substeps")
    free_flyer = data.get("free_flyer", False)
    if not isinstance(free_flyer, bool):
        raise fail("'free_flyer' must be true or false", "free_flyer")
    return {"urdf": urdf_path, "unactuated": list(unactuated), "gravity": gravity,
            "substeps": substeps, "free_flyer": free_flyer}  # fmt: skip


def _targets(ref: Mapping[str, Any], fail: Any) -> list[tuple[float, Positions]]:
    targets: list[tuple[float, Positions]] = []
    raw_targets = ref.get("targets", [])
    if not isinstance(raw_targets, list):
        raise fail("[[reference.targets]] must be an array of tables", "reference.targets")
    for i, tgt in enumerate(raw_targets):
        key = f"reference.targets[{i}]"
        if not isinstance(tgt, Mapping):
            raise fail(f"{key} must be a table", key)
        if "time" not in tgt:
            raise fail(f"{key} is missing 'time'", key + ".time")
        time = tgt["time"]
        if not _is_number(time) or not math.isfinite(float(time)) or float(time) < 0:
            raise fail(f"{key}.time must be a finite number ≥ 0 [s], got {time!r}", key + ".time")
        targets.append(
            (float(time), _positions({k: v for k, v in tgt.items() if k != "time"}, key, fail))
        )
    return targets


def _planning(ref: Mapping[str, Any], fail: Any) -> dict[str, Any]:
    """reference.type, objective, horizon, node_dt."""
    kind = ref.get("type", "pd")
    if kind not in _REFERENCE_TYPES:
        raise fail(
            f"reference.type must be one of: {', '.join(_REFERENCE_TYPES)}; got {kind!r}",
            "reference.type",
        )
    objective = ref.get("objective", "minimum_time")
    if objective not in _OBJECTIVES:
        raise fail(f"reference.objective must be one of: {', '.join(_OBJECTIVES)}; got {objective!r}",
                   "reference.objective")  # fmt: skip
    for key in ("objective", "horizon", "node_dt"):
        if key in ref and kind != "planned":
            raise fail(f'reference.{key} goes with reference.type = "planned"', f"reference.{key}")
    horizon = _positive(ref, "horizon", fail, "reference.horizon") if "horizon" in ref else None
    if objective == "fixed_horizon" and horizon is None:
        raise fail(
            'reference.objective = "fixed_horizon" needs reference.horizon [s]', "reference.horizon"
        )
    if objective == "minimum_time" and horizon is not None:
        raise fail(
            'reference.horizon goes with reference.objective = "fixed_horizon"', "reference.horizon"
        )
    node_dt = _positive(ref, "node_dt", fail, "reference.node_dt") if "node_dt" in ref else None
    return {"reference_type": kind, "objective": objective, "horizon": horizon, "node_dt": node_dt}


def _uncertainty(table: Any, fail: Any) -> ParameterBox | None:
    """[uncertainty.<link>]: ranges of link parameters (links are checked against the URDF
    when the valve is built)."""
    if table is None:
        return None
    try:
        return ParameterBox.from_mapping(table)
    except UncertaintyError as exc:
        raise fail(str(exc), exc.name) from None


def _known_keys(table: Mapping[str, Any], known: set[str], prefix: str, fail: Any) -> None:
    for key in table:
        if key not in known:
            raise fail(
                f"unknown key '{prefix}{key}'{did_you_mean(key, known)}; "
                f"known keys{' of [' + prefix.rstrip('.') + ']' if prefix else ''}: "
                f"{', '.join(sorted(known))}",
                prefix + key,
            )


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _positive(data: Mapping[str, Any], key: str, fail: Any, name: str | None = None) -> float:
    x = data[key]
    if not _is_number(x) or not math.isfinite(float(x)) or float(x) <= 0:
        raise fail(f"'{name or key}' must be a positive finite number, got {x!r}", name or key)
    return float(x)


def _limit(value: Any, key: str, fail: Any) -> float | dict[str, float] | None:
    """A limit: absent, a positive number, or a table of positive numbers per joint."""
    if value is None:
        return None
    if isinstance(value, Mapping):
        return {str(name): _positive(value, name, fail, f"{key}.{name}") for name in value}
    return _positive({key: value}, key, fail)


def _positions(table: Any, key: str, fail: Any) -> Positions:
    if not isinstance(table, Mapping):
        raise fail(f"[{key}] must be a table of joint = position", key)
    out: Positions = {}
    for name, value in table.items():
        vals = value if isinstance(value, list) else [value]
        if not vals or not all(_is_number(x) for x in vals):
            raise fail(
                f"{key}.{name} must be a number or a list of numbers, got {value!r}",
                f"{key}.{name}",
            )
        if not all(math.isfinite(float(x)) for x in vals):
            raise fail(f"{key}.{name} must be finite, got {value!r}", f"{key}.{name}")
        out[name] = [float(x) for x in value] if isinstance(value, list) else float(value)
    return out


def _gain(value: Any, key: str, fail: Any) -> float | dict[str, float]:
    if _is_number(value):
        if not math.isfinite(float(value)) or float(value) < 0:
            raise fail(f"{key} must be a finite number ≥ 0, got {value!r}", key)
        return float(value)
    if isinstance(value, Mapping):
        out = {}
        for name, g in value.items():
            if not _is_number(g) or not math.isfinite(float(g)) or float(g) < 0:
                raise fail(f"{key}.{name} must be a finite number ≥ 0, got {g!r}", f"{key}.{name}")
            out[name] = float(g)
        return out
    raise fail(f"{key} must be a number or a table per actuated joint, got {value!r}", key)
