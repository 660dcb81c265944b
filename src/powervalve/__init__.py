"""powervalve: trajectory filtering for underactuated mechanisms under a limit on their
unactuated mechanical energy, after "Trajectory Planning for Underactuated Mechatronic
Systems With Unactuated Mechanical Energy Limits: A Power Regulation Perspective".

    import powervalve as pv
    system = pv.UnderactuatedSystem.from_urdf("urdf/tower_crane.urdf",
                                              unactuated=["swing_radial", "swing_tangential"])
    valve = pv.PowerValve(system, energy_limit=0.025, dt=0.005)
    out = valve.filter(q, v, a_ref)
"""

from typing import TYPE_CHECKING

from .exceptions import (
    ConfigurationError,
    FixedJointError,
    JointError,
    MimicJointError,
    MissingExtraError,
    ModelError,
    NonFiniteError,
    OutputError,
    PartitionError,
    PlanError,
    PowerValveError,
    ScenarioError,
    ShapeError,
    SingularInertiaError,
    UnknownJointError,
    URDFError,
    ValveModeError,
)
from .model import urdf
from .model.analysis import PartitionedDynamics
from .model.system import UnderactuatedSystem
from .model.uncertainty import ParameterBox, UncertaintyError, perturbed_system
from .sim.plants import ModelPlant, Plant, Sensors
from .sim.references import (
    BaseReference,
    CallableReference,
    PDReference,
    Reference,
    SampledReference,
)
from .sim.rollout import rollout
from .sim.run import simulate
from .sim.scenario import Scenario
from .sim.scenario_file import load_scenario, parse_scenario
from .sim.trajectory import Trajectory
from .valve import DEFAULT_MODE, MODES, PowerValve, ValveMode, ValveOutput, ValveStatus
from .version import __version__

if TYPE_CHECKING:
    from .apps.montecarlo import MonteCarloResult, montecarlo
    from .plan.planner import plan_move
    from .plan.result import Plan, PlanStatus
    from .plan.tracking import PlanReference
    from .sim.mujoco_plant import MujocoPlant
    from .sim.planned_reference import PlannedReference

#: Names whose modules need an extra (crocoddyl, MuJoCo, Dask) or are slow to import: each
#: is imported on first use, so that filtering alone needs only the core.
_LAZY = {
    "Plan": "powervalve.plan.result", "PlanReference": "powervalve.plan.tracking",
    "PlanStatus": "powervalve.plan.result", "plan_move": "powervalve.plan.planner",
    "PlannedReference": "powervalve.sim.planned_reference",
    "MujocoPlant": "powervalve.sim.mujoco_plant",
    "MonteCarloResult": "powervalve.apps.montecarlo", "montecarlo": "powervalve.apps.montecarlo",
}  # fmt: skip


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'powervalve' has no attribute '{name}'")


__all__ = [
    "DEFAULT_MODE",
    "MODES",
    "BaseReference",
    "CallableReference",
    "ConfigurationError",
    "FixedJointError",
    "JointError",
    "MimicJointError",
    "MissingExtraError",
    "ModelError",
    "ModelPlant",
    "MonteCarloResult",
    "MujocoPlant",
    "NonFiniteError",
    "OutputError",
    "PDReference",
    "ParameterBox",
    "PartitionError",
    "PartitionedDynamics",
    "Plan",
    "Plant",
    "PlanError",
    "PlanReference",
    "PlanStatus",
    "PlannedReference",
    "PowerValve",
    "PowerValveError",
    "Reference",
    "SampledReference",
    "Scenario",
    "ScenarioError",
    "Sensors",
    "ShapeError",
    "SingularInertiaError",
    "Trajectory",
    "URDFError",
    "UncertaintyError",
    "UnderactuatedSystem",
    "UnknownJointError",
    "ValveMode",
    "ValveModeError",
    "ValveOutput",
    "ValveStatus",
    "__version__",
    "load_scenario",
    "montecarlo",
    "parse_scenario",
    "perturbed_system",
    "plan_move",
    "rollout",
    "simulate",
    "urdf",
]
