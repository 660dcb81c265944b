"""Scenario files (TOML; the README's "Scenario file"). Paths are relative to the file; SI units, radians.

Required keys: ``urdf``, ``unactuated``, ``dt``, ``duration``, ``energy_limit``.
Optional: ``gravity``, ``substeps``, ``free_flyer``, ``[initial]``, ``[rest]``,
``[reference]`` (``type`` = "pd" or "planned", ``kp``, ``kd``, ``objective`` =
"minimum_time" or "fixed_horizon", ``horizon``, ``[[reference.targets]]``), ``[limits]``
(``acceleration``, ``velocity``: a number, a table per actuated joint, or "urdf" for the
velocity), ``[valve]`` (``mode``, ``energy_reference``), ``[uncertainty.<link>]`` (``mass``, ``com_scale``, ``inertia_scale``: ranges
[low, high]; the valve holds the bound for every plant in the box).
Unknown keys are rejected with a "did you mean" hint.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..exceptions import PlanError, ScenarioError, ValveModeError, did_you_mean
from ..model.equilibrium import DEFAULT_REFERENCE, REFERENCES
from ..model.integrate import DEFAULT_SUBSTEPS
from ..model.joint_values import DEFAULT_KD, DEFAULT_KP
from ..model.uncertainty import ParameterBox, UncertaintyError
from ..plan.objectives import OBJECTIVES
from ..valve.modes import mode_class
from .scenario import Positions, Scenario, honours, ignoring

_TOP = {
    "urdf": True, "unactuated": True, "dt": True, "duration": True, "energy_limit": True,
    "gravity": False, "substeps": False, "free_flyer": False, "initial": False,
    "rest": False, "reference": False, "valve": False, "limits": False, "uncertainty": False,
}  # fmt: skip
_REFERENCE = {"kp", "kd", "targets", "type", "objective", "horizon", "node_dt", "replan",
              "iterations", "certify_tolerance"}  # fmt: skip
_REFERENCE_TYPES = ("pd", "planned")
_LIMITS = {"acceleration", "velocity"}
_VALVE = {"mode", "energy_reference"}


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
    if isinstance(acceleration_limit, str):
        raise fail(
            "'limits.acceleration' must be a number or a table per joint", "limits.acceleration"
        )
    if planning["reference_type"] == "planned":
        try:
            OBJECTIVES[planning["objective"]].check(acceleration_limit, planning["horizon"])
        except PlanError as exc:
            raise fail(str(exc), "limits.acceleration") from None
    mode = valve.get("mode")
    if mode is not None:
        try:
            kind = mode_class(mode)
        except ValveModeError as exc:
            raise fail(str(exc), "valve.mode") from None
        present = {"limits": bool(limits), "uncertainty": data.get("uncertainty") is not None}
        ignored = [f"[{key}]" for key, given in present.items() if given and not honours(kind, key)]
        if ignored:
            raise ignoring(kind, ignored, path)
    reference = valve.get("energy_reference", DEFAULT_REFERENCE)
    if reference not in REFERENCES:
        raise fail(f"valve.energy_reference must be one of: {', '.join(REFERENCES)}; got {reference!r}",
                   "valve.energy_reference")  # fmt: skip
    return Scenario(
        **_model_keys(data, base, fail), dt=_positive(data, "dt", fail),
        duration=_positive(data, "duration", fail), energy_limit=_positive(data, "energy_limit", fail),
        initial=_positions(data.get("initial", {}), "initial", fail),
        rest=_positions(data.get("rest", {}), "rest", fail),
        kp=_gain(ref.get("kp", DEFAULT_KP), "reference.kp", fail),
        kd=_gain(ref.get("kd", DEFAULT_KD), "reference.kd", fail),
        targets=_targets(ref, fail), mode=mode, energy_reference=reference, path=path, **planning,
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
    """reference.type, objective, horizon, node_dt, replan, iterations, certify_tolerance."""
    kind = ref.get("type", "pd")
    if kind not in _REFERENCE_TYPES:
        raise fail(
            f"reference.type must be one of: {', '.join(_REFERENCE_TYPES)}; got {kind!r}",
            "reference.type",
        )
    objective = ref.get("objective", "minimum_time")
    if objective not in OBJECTIVES:
        raise fail(f"reference.objective must be one of: {', '.join(OBJECTIVES)}; got {objective!r}",
                   "reference.objective")  # fmt: skip
    for key in ("objective", "horizon", "node_dt", "replan", "iterations", "certify_tolerance"):
        if key in ref and kind != "planned":
            raise fail(f'reference.{key} goes with reference.type = "planned"', f"reference.{key}")
    horizon = _positive(ref, "horizon", fail, "reference.horizon") if "horizon" in ref else None
    needs = [n for n, kind_ in OBJECTIVES.items() if kind_.needs_horizon]
    if OBJECTIVES[objective].needs_horizon and horizon is None:
        raise fail(
            f'reference.objective = "{objective}" needs reference.horizon [s]', "reference.horizon"
        )
    if not OBJECTIVES[objective].needs_horizon and horizon is not None:
        raise fail(
            f"reference.horizon goes with reference.objective = {' or '.join(repr(n) for n in needs)}",
            "reference.horizon",
        )
    node_dt = _positive(ref, "node_dt", fail, "reference.node_dt") if "node_dt" in ref else None
    replan = _positive(ref, "replan", fail, "reference.replan") if "replan" in ref else None
    iterations = ref.get("iterations")
    if iterations is not None and (not isinstance(iterations, int) or isinstance(iterations, bool)
                                   or iterations < 1):  # fmt: skip
        raise fail(f"reference.iterations must be an integer ≥ 1, got {iterations!r}",
                   "reference.iterations")  # fmt: skip
    if iterations is not None and replan is None:
        raise fail("reference.iterations goes with reference.replan [s]", "reference.iterations")
    tolerance = "certify_tolerance"
    certify = (
        _positive(ref, tolerance, fail, f"reference.{tolerance}") if tolerance in ref else None
    )
    return {"reference_type": kind, "objective": objective, "horizon": horizon, "node_dt": node_dt,
            "replan": replan, "iterations": iterations, "certify_tolerance": certify}  # fmt: skip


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


def _limit(value: Any, key: str, fail: Any) -> float | dict[str, float] | str | None:
    """A limit: absent, a positive number, a table of positive numbers per joint, or (the
    velocity) "urdf"."""
    if value is None:
        return None
    if value == "urdf" and key == "limits.velocity":
        return "urdf"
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
