"""powervalve: trajectory filtering for underactuated mechanisms under a limit on their
unactuated mechanical energy, after "Trajectory Planning for Underactuated Mechatronic
Systems With Unactuated Mechanical Energy Limits: A Power Regulation Perspective".

    import powervalve as pv
    system = pv.UnderactuatedSystem.from_urdf("urdf/tower_crane.urdf",
                                              unactuated=["swing_radial", "swing_tangential"])
    valve = pv.PowerValve(system, energy_limit=0.025, dt=0.005)
    out = valve.filter(q, v, a_ref)
"""

from . import urdf
from .exceptions import (
    ConfigurationError,
    FixedJointError,
    JointError,
    MimicJointError,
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
from .montecarlo import MonteCarloResult, montecarlo
from .mujoco_plant import MujocoPlant
from .plant import ModelPlant, Plant, Sensors
from .references import CallableReference, PDReference, Reference, SampledReference
from .scenario import Scenario, load_scenario, parse_scenario
from .simulate import rollout, simulate
from .system import PartitionedDynamics, UnderactuatedSystem
from .trajectory import Trajectory
from .uncertainty import ParameterBox, UncertaintyError, perturbed_system
from .valve import DEFAULT_MODE, MODES, PowerValve, ValveOutput, ValveStatus

__version__ = "0.1.0"

#: The move planner's names, imported on first use: crocoddyl takes about a second to
#: import, and filtering alone does not need it.
_PLANNER = ("Plan", "PlanReference", "PlanStatus", "PlannedReference", "plan_move")


def __getattr__(name: str) -> object:
    if name in _PLANNER:
        from . import plan

        return getattr(plan, name)
    raise AttributeError(f"module 'powervalve' has no attribute '{name}'")


__all__ = [
    "DEFAULT_MODE",
    "MODES",
    "CallableReference",
    "ConfigurationError",
    "FixedJointError",
    "JointError",
    "MimicJointError",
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
