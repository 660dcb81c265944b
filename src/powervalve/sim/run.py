"""Run a scenario file's run: :func:`simulate`."""

from __future__ import annotations

from collections.abc import Callable

from ..model.joint_values import resolve_targets
from . import checks
from .rollout import rollout
from .scenario import Scenario
from .trajectory import Trajectory


def simulate(
    scenario: Scenario,
    mode: str | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> Trajectory:
    """Run a scenario.

    Args:
        scenario: From :func:`powervalve.load_scenario`.
        mode: Valve mode; ``None`` takes the scenario's ``[valve] mode`` (or the default).
        progress: Called as ``progress(k, N)`` after each sample (for progress bars).
    """
    system = scenario.system()
    valve = scenario.valve(system, mode)
    reference = scenario.reference(system)  # validates the targets
    q0 = scenario.initial_configuration(system)
    found = checks.outside_limits(system, q0, "initial position")
    for time, q in resolve_targets(system, scenario.targets, q0):
        found += checks.outside_limits(system, q, f"target at t = {time:g} s")
    checks.report(found + checks.coarse_period(system, q0, scenario.dt))
    trajectory = rollout(
        valve,
        reference,
        q0,
        duration=scenario.duration,
        substeps=scenario.substeps,
        progress=progress,
    )
    checks.report(checks.trajectory_warnings(system, trajectory))
    return trajectory
