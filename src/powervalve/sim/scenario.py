"""A scenario (the README's "Scenario file"): :class:`Scenario`, which builds the system,
the valve and the reference it describes. :mod:`~powervalve.sim.scenario_file` reads and
validates the TOML file."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import PowerValveError, ScenarioError, ValveModeError
from ..model.equilibrium import DEFAULT_REFERENCE
from ..model.integrate import DEFAULT_SUBSTEPS
from ..model.joint_values import DEFAULT_KD, DEFAULT_KP
from ..model.system import UnderactuatedSystem
from ..model.uncertainty import ParameterBox
from ..plan.objectives import OBJECTIVES
from ..valve import DEFAULT_MODE, PowerValve
from ..valve.modes import ValveMode, honouring, mode_class
from . import checks
from .references import PDReference, Reference

Positions = dict[str, float | list[float]]


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario. Build its parts with :meth:`system`, :meth:`valve`,
    :meth:`reference` and :meth:`initial_configuration`, or run it with
    :func:`powervalve.sim.rollout`."""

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
    kp: float | dict[str, float] = DEFAULT_KP
    kd: float | dict[str, float] = DEFAULT_KD
    targets: list[tuple[float, Positions]] = field(default_factory=list)
    mode: str | None = None
    energy_reference: str = DEFAULT_REFERENCE
    """``[valve] energy_reference``: "rest", "equilibrium" or "auto" (the default; see
    :class:`powervalve.UnderactuatedSystem`)."""
    path: Path | None = None
    reference_type: str = "pd"
    """``"pd"`` (eqs. 15–16) or ``"planned"`` (:class:`powervalve.PlannedReference`)."""
    objective: str = "minimum_time"
    horizon: float | None = None
    """Planned, ``objective = "fixed_horizon"``: each move's duration [s]."""
    node_dt: float | None = None
    """Planned: the planner's node spacing [s] (default: from the swing period)."""
    replan: float | None = None
    """Planned: replan from the measured state at most this often [s] (see
    :class:`powervalve.PlannedReference`); with ``[uncertainty]``, the box's model that best
    explains the measured motion is identified (``identify``): the first move is planned
    robust over the box, the later ones and the replans on the identified model."""
    iterations: int | None = None
    """Planned, with ``replan``: SQP iterations per model-predictive replan."""
    certify_tolerance: float | None = None
    """Planned: how near its plan's state the measured one must be for the plan to certify
    its continuation (see :class:`powervalve.PlannedReference`; None: 1e-6)."""
    acceleration_limit: float | dict[str, float] | None = None
    """``[limits] acceleration`` [m/s², rad/s²]: honoured by the planner and the default valve."""
    velocity_limit: float | dict[str, float] | str | None = None
    """``[limits] velocity`` [m/s, rad/s]: honoured by the planner, and by the default valve
    where an acceleration limit is given."""
    uncertainty: ParameterBox | None = None
    """``[uncertainty.<link>]``: the box of link parameters the valve holds the bound for
    (mode "predictive"), and that :func:`powervalve.apps.montecarlo` draws plants from."""

    def system(self) -> UnderactuatedSystem:
        return self._wrap(
            lambda: UnderactuatedSystem.from_urdf(
                self.urdf, self.unactuated, rest=self.rest or None, gravity=self.gravity,
                free_flyer=self.free_flyer, energy_reference=self.energy_reference,
            )
        )  # fmt: skip

    def valve(self, system: UnderactuatedSystem, mode: str | None = None) -> PowerValve:
        """The valve; ``mode=None`` takes the scenario's mode (or the library default).

        ``[limits]`` and ``[uncertainty]`` go to the modes that honour them. A mode that
        would ignore them is refused (:class:`~powervalve.ValveModeError`), except mode
        "none", the unfiltered baseline, to which they do not apply: that is logged
        (logger ``powervalve``, WARNING) and the run goes on."""
        mode = mode if mode is not None else self.mode
        kind = self._wrap(lambda: mode_class(DEFAULT_MODE if mode is None else mode))
        ignored = _ignored(self, kind)
        if ignored and kind.name == "none":
            checks.report(
                [f"{' and '.join(ignored)} do not apply to the unfiltered run (mode 'none')"]
            )
        elif ignored:
            raise ignoring(kind, ignored, self.path)
        options: dict[str, Any] = {}
        if "acceleration_limit" in kind.options and self.acceleration_limit is not None:
            options["acceleration_limit"] = self.acceleration_limit
            options["velocity_limit"] = self.velocity_limit
        if "uncertainty" in kind.options:
            options["uncertainty"] = self.uncertainty
        return self._wrap(
            lambda: PowerValve(system, self.energy_limit, self.dt, kind.name, **options)
        )

    def initial_configuration(self, system: UnderactuatedSystem) -> np.ndarray:
        return self._wrap(lambda: system.configuration(self.initial))

    def reference(self, system: UnderactuatedSystem) -> Reference:
        """The PD reference, or, with ``type = "planned"``, the planner's."""
        q0 = self.initial_configuration(system)
        if self.reference_type == "planned":
            from .planned_reference import PlannedReference

            return self._wrap(lambda: PlannedReference(
                system, self.targets, energy_limit=self.energy_limit,
                acceleration_limit=self.acceleration_limit, velocity_limit=self.velocity_limit,
                horizon=self.horizon if OBJECTIVES[self.objective].needs_horizon else None, dt=self.dt,
                start=q0, kp=self.kp, kd=self.kd, node_dt=self.node_dt, substeps=self.substeps,
                replan=self.replan, iterations=self.iterations,
                identify=self.uncertainty if self.replan is not None else None,
                uncertainty=self.uncertainty, certify_tolerance=self.certify_tolerance,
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


#: The scenario's tables and the PowerValve option that honours each.
_OPTION_OF = {"limits": "acceleration_limit", "uncertainty": "uncertainty"}


def honours(kind: type[ValveMode], table: str) -> bool:
    return _OPTION_OF[table] in kind.options


def _ignored(scenario: Scenario, kind: type[ValveMode]) -> list[str]:
    """The scenario's tables that the mode would ignore."""
    given = {"limits": scenario.acceleration_limit is not None or scenario.velocity_limit is not None,
             "uncertainty": scenario.uncertainty is not None}  # fmt: skip
    return [f"[{t}]" for t, g in given.items() if g and not honours(kind, t)]


def ignoring(kind: type[ValveMode], ignored: list[str], path: Path | None) -> ValveModeError:
    """The one-line error for a mode that would drop ``ignored`` without a word."""
    them = " and ".join(ignored)
    modes = " or ".join(f"'{m}'" for m in honouring(_OPTION_OF[ignored[0].strip("[]")]))
    where = f"{path}: " if path is not None else ""
    return ValveModeError(
        f"{where}valve mode '{kind.name}' would ignore {them}; mode {modes} honours "
        f"{'them' if len(ignored) > 1 else 'it'} (set [valve] mode, or remove {them})",
        "mode",
        kind.name,
    )
