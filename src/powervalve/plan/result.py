"""What planning a move gives: a :class:`Plan` and its :class:`PlanStatus`; an
:class:`Attempt` is one solve on the way."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ..exceptions import PlanError
from ..model.joint_values import DEFAULT_KD, DEFAULT_KP, Gains
from ..model.system import UnderactuatedSystem
from .resimulation import FineGridRun

if TYPE_CHECKING:
    from .tracking import PlanReference


class PlanStatus(enum.Enum):
    """How planning a move ended."""

    CONVERGED = "converged"
    """The plan meets every constraint on the fine grid and ends at the target at rest."""
    INFEASIBLE = "infeasible"
    """No horizon up to the search's cap gave a feasible plan (minimum time)."""
    ITERATION_LIMIT = "iteration limit"
    """The solver stopped before the plan met the constraints (fixed horizon)."""
    FAILED = "failed"
    """The model could not be evaluated (a NaN, or an error inside the model)."""


class Seed(NamedTuple):
    """An initial guess for :func:`powervalve.plan_move`: actuated accelerations held over
    equal intervals of ``duration`` [s] (a :class:`Plan` serves as one too)."""

    a: np.ndarray
    duration: float


@dataclass(frozen=True)
class Plan:
    """A planned move (times from the move's start).

    Attributes:
        t: Node times [s], (N+1,).
        q: Planned configurations at the nodes, (N+1, nq).
        v: Planned velocities at the nodes, (N+1, nv).
        a: Actuated accelerations held over each node interval, (N, n_a) [m/s², rad/s²].
        energy: E_u at the nodes [J], (N+1,).
        duration: N · node_dt [s].
        status: :class:`PlanStatus`.
        iterations: SQP iterations, over every try of the search.
        solve_time: Wall time of planning [s], search and re-simulation included.
        energy_limit: E_umax [J].
        energy_peak: The largest E_u of the fine-grid re-simulation [J].
        residual_energy: E_u at the end less the rest posture's [J].
        goal: The rest posture the move ends in, (nq,).
        sample_dt: The valve's sampling period [s]; node_dt is a whole number of it.
        resimulated: The fine-grid run that decided feasibility (:class:`~powervalve.plan.resimulation.FineGridRun`).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    energy: np.ndarray
    duration: float
    status: PlanStatus
    iterations: int
    solve_time: float
    energy_limit: float
    energy_peak: float
    residual_energy: float
    goal: np.ndarray
    sample_dt: float
    resimulated: FineGridRun = field(repr=False)
    system: UnderactuatedSystem = field(repr=False)
    problem: Any = field(default=None, repr=False)
    """The crocoddyl ``ShootingProblem`` of the solve that gave this plan (its running models
    are :class:`~powervalve.plan.held_node.HeldAccelerationNode`)."""
    solver: Any = field(default=None, repr=False)
    """The mim-solvers ``SolverCSQP`` that solved it (``solver.us``, ``solver.iter``, ...).
    Read its states as ``list(solver.xs)``: with mim-solvers 0.3.0, ``solver.xs[k]`` indexes
    a temporary copy and returns wrong values (``q``, ``v``: the plan's own rollout)."""
    lower_bound: float = 0.0
    """Minimum time: the shortest move the acceleration (and velocity) limits allow from
    rest [s], which no plan can beat (0 for a fixed horizon, or from a moving start)."""
    longest_failed: float = 0.0
    """Minimum time: the longest horizon [s] the search tried without finding a feasible plan
    (0 if it tried none below ``duration``). The shortest feasible move lies between it and
    ``duration`` as far as the solver can tell: a failed solve is not a proof."""
    judges: tuple[UnderactuatedSystem, ...] = field(default=(), repr=False)
    """The models whose E_u the plan keeps within the bound: its system, or a robust plan's
    vertex models, or those of ``judged_over`` (empty: its system)."""
    member_runs: tuple[FineGridRun, ...] = field(default=(), repr=False)
    """A robust plan (``plan_move(..., uncertainty=box)``), or one checked on other models
    (``checked_over``): the plan on each such model's fine grid, the planner's model first,
    then the box's vertex models, then the checked ones (empty otherwise); ``energy_peak``
    and ``residual_energy`` are the worst over them."""

    @property
    def feasible(self) -> bool:
        return self.status is PlanStatus.CONVERGED

    @property
    def node_dt(self) -> float:
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else self.sample_dt

    def sampled_acceleration(self) -> np.ndarray:
        """a_a per valve sample, (K, n_a): each node's held over its samples."""
        per = int(round(self.node_dt / self.sample_dt))
        return np.repeat(self.a, per, axis=0)

    def reference(
        self, start_time: float = 0.0, kp: Gains = DEFAULT_KP, kd: Gains = DEFAULT_KD,
        certify_tolerance: float | None = None,
    ) -> PlanReference:  # fmt: skip
        """A reference for :func:`powervalve.rollout`: the plan's acceleration per sample
        from ``start_time`` on, with tracking of its states (gains kp [1/s²], kd [1/s];
        zero error on the model), then the goal at rest (PD with the same gains).
        ``certify_tolerance``: how near the plan's state the measured one must be for the
        plan to certify its continuation (default CERTIFY_TOLERANCE, 1e-6; with noisy
        sensors, a few times their noise: :meth:`PlanReference.certified_limit`).

        Raises:
            PlanError: The plan is not feasible.
        """
        from .tracking import CERTIFY_TOLERANCE, PlanReference

        if not self.feasible:
            raise PlanError(f"the plan is not feasible ({self.status.value})", self.status)
        tolerance = CERTIFY_TOLERANCE if certify_tolerance is None else certify_tolerance
        return PlanReference(self, start_time, kp, kd, tolerance)


@dataclass
class Attempt:
    """One solve of the problem for a node count: the accelerations and how it ended."""

    nodes: int
    us: list[np.ndarray]
    status: PlanStatus
    iterations: int
    trajectory: FineGridRun | None = None
    residual: float = math.inf
    problem: Any = None
    """The crocoddyl ShootingProblem of this solve."""
    solver: Any = None
    """The mim-solvers SolverCSQP that solved it."""
    lower_bound: float = 0.0
    """Minimum time: the limits' own lower bound on the duration [s] (see :class:`Plan`)."""
    longest_failed: float = 0.0
    """Minimum time: the longest horizon tried without a feasible plan [s]."""
    runs: list[FineGridRun] = field(default_factory=list)
    """The fine-grid run on each member (:attr:`trajectory` is the first's)."""
    judged_peak: float = -math.inf
    """A robust plan: the judges' largest E_u at the members' samples [J]."""

    @property
    def worst_peak(self) -> float:
        """The largest E_u on the members' fine grids, or as the judges measure it [J]."""
        return max(self.judged_peak, max(tr.peak_energy for tr in self.runs))
