"""Plan one move: from a measured state to a target at rest, under the energy bound and
the actuators' limits, in minimum time or over a fixed horizon.

The problem (:mod:`powervalve.plan.problem`) is a crocoddyl shooting problem of held
actuated accelerations, solved by mim-solvers' CSQP; minimum time is the search of
:mod:`powervalve.plan.search`. Every plan is re-simulated on the fine grid by
:func:`powervalve.rollout`, and is only called feasible when that re-simulation keeps
E_u ≤ E_umax and ends at the target at rest.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence

import numpy as np

from ..exceptions import PlanError
from ..system import UnderactuatedSystem
from .problem import Limit, MoveProblem
from .result import Plan
from .search import minimum_time
from .tuning import ENERGY_MARGIN, FIXED_ITERATIONS


def plan_move(
    system: UnderactuatedSystem,
    q0: np.ndarray,
    v0: np.ndarray | None,
    target: Mapping[str, float | Sequence[float]] | np.ndarray,
    *,
    energy_limit: float,
    acceleration_limit: Limit | None,
    velocity_limit: Limit | None = None,
    horizon: float | None = None,
    sample_dt: float = 0.005,
    node_dt: float | None = None,
    substeps: int = 3,
    margin: float = ENERGY_MARGIN,
    max_horizon: float | None = None,
) -> Plan:
    """Plan a move from (q0, v0) to ``target`` at rest, with E_u ≤ energy_limit throughout.

    Args:
        system: The mechanism.
        q0: The measured start configuration, shape (nq,).
        v0: The measured start velocity, shape (nv,) (None: at rest).
        target: ``{actuated joint: position}`` (others keep q0's), or a full q.
        energy_limit: E_umax [J].
        acceleration_limit: |a_j| bound [m/s², rad/s²]: a number, or one per actuated
            joint. Required for minimum time.
        velocity_limit: Optional |v_j| bound [m/s, rad/s], likewise.
        horizon: None for minimum time; else the move's duration [s] (rounded up to whole
            nodes).
        sample_dt: The valve's sampling period [s]; nodes are whole numbers of it.
        node_dt: Node spacing [s] (rounded to whole samples); default from the fastest
            swing period (see NODES_PER_PERIOD).
        substeps: RK4 substeps per sample of the fine-grid re-simulation.
        margin: Fraction of E_umax the nodes keep in reserve for the fine grid.
        max_horizon: Minimum time: the longest move the search tries [s] before it reports
            ``PlanStatus.INFEASIBLE`` (default: 20 times the limits' own lower bound, at most
            120 s).

    Returns:
        A :class:`Plan`; ``plan.status`` says whether it is feasible.

    Raises:
        PlanError: A bad request: horizon ≤ 0, minimum time without an acceleration limit,
            a target with no stable rest posture.
        ConfigurationError: A non-positive limit or period, a bad joint name or shape.
    """
    t_start = time.perf_counter()
    problem = MoveProblem(system, q0, v0, target, energy_limit=energy_limit,
                          acceleration_limit=acceleration_limit, velocity_limit=velocity_limit,
                          sample_dt=sample_dt, node_dt=node_dt, substeps=substeps, margin=margin)  # fmt: skip
    if horizon is None:
        if problem.acceleration_limit is None:
            raise PlanError(
                "a minimum-time plan needs an acceleration limit ([limits] acceleration)"
            )
        result = minimum_time(problem, max_horizon)
    else:
        h = float(horizon)
        if not math.isfinite(h) or h <= 0.0:
            raise PlanError(f"the horizon must be a positive finite time [s], got {horizon!r}")
        nodes = max(1, math.ceil(h / problem.node_dt - 1e-9))
        result = problem.solve(nodes, problem.initial_guess(nodes), FIXED_ITERATIONS)
    return problem.to_plan(result, time.perf_counter() - t_start)
