"""One move's optimal control problem, built apart from being solved.

:meth:`MoveProblem.build_problem` builds
a crocoddyl shooting problem of :class:`~powervalve.plan.held_node.HeldAccelerationNode`
nodes, each holding a_a for ``node_dt`` (a whole number of valve samples, so that the
plan sampled at the valve's rate is exactly the plan), integrated with RK4 in C++, and a
:class:`~powervalve.plan.action_models.TargetAtRestModel` terminal node; mim-solvers' CSQP
solves it (:meth:`MoveProblem.solve`).

Every plan is re-simulated on the simulator's fine grid (:mod:`powervalve.plan.resimulation`:
held a_a per sample, RK4 substeps, E_u on every substep), and is only called feasible when
that re-simulation keeps E_u ≤ E_umax and ends at the target at rest.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError, PlanError, check_positive
from ..model.integrate import checked_substeps
from ..model.joint_values import set_actuated
from ..model.system import UnderactuatedSystem
from .action_models import RobustTargetModel, TargetAtRestModel
from .backend import crocoddyl, mim_solvers
from .goal import rest_posture
from .held_node import HeldAccelerationNode
from .initial_guess import quintic, stretched
from .inputs import Limit, check_within_limits, checked_limit, fastest_period
from .members import Members
from .planner_tuning import (
    CHUNK,
    CONTROL_WEIGHT,
    MAX_NODE_DT,
    MIN_BOUND_FRACTION,
    NODES_PER_PERIOD,
    POSITION_TOLERANCE,
    RESIDUAL_FRACTION,
    ROBUST_RESIDUAL,
    ROBUST_WEIGHT,
    STALL,
    TERMINAL_SLACK,
)
from .resimulation import FineGridRun, resimulate
from .result import Attempt, Plan, PlanStatus, Seed
from .solver import csqp, tightened

_log = logging.getLogger("powervalve.plan")


class MoveProblem:
    """One move's problem: its models, their solution for a node count, and the checks."""

    def __init__(self, system: UnderactuatedSystem, q0: np.ndarray, v0: np.ndarray | None,
                 target: Mapping[str, float | Sequence[float]] | np.ndarray, *, energy_limit: float,
                 acceleration_limit: Limit | None, velocity_limit: Limit | None, sample_dt: float,
                 node_dt: float | None, substeps: int, margin: float,
                 members: Members | None = None) -> None:  # fmt: skip
        self.members = Members([system]) if members is None else members
        """The models the plan is made on (``system`` is their first), those that judge
        its bound, and those it is checked on."""
        system = self.system = self.members.systems[0]
        q0, v0 = system.check_state(q0, np.zeros(system.nv) if v0 is None else v0)
        self.q0, self.v0 = q0.copy(), v0.copy()
        self.energy_limit = check_positive("energy_limit", energy_limit, "J")
        self.sample_dt = check_positive("sample_dt", sample_dt, "s")
        self.substeps = checked_substeps(substeps)
        if not (0.0 <= float(margin) < 1.0):
            raise ConfigurationError(f"margin must lie in [0, 1), got {margin!r}", "margin", margin)
        self.margin = float(margin)
        self.acceleration_limit = checked_limit(
            system, acceleration_limit, "acceleration_limit", "m/s² or rad/s²"
        )
        self.velocity_limit = checked_limit(
            system, velocity_limit, "velocity_limit", "m/s or rad/s"
        )
        if isinstance(target, np.ndarray):
            q_target = system.check_state(target, np.zeros(system.nv))[0]
        else:
            q_target = set_actuated(system, q0.copy(), target, "target")
        check_within_limits(system, q_target)
        self.goal, held = rest_posture(system, q_target)
        self.travel = np.abs(pin.difference(system.model, q0, self.goal)[system.sa])
        self.node_dt = self._node_spacing(node_dt)
        self.state = crocoddyl.StateMultibody(self.members.model)
        checks = self.members.checks
        rests = [self.goal] + [rest_posture(m, q_target)[0] for m in checks[1:]]
        #: each checked model's E_u at rest at the target (the members' first)
        self.goal_energies = [m.energy(g, np.zeros(m.nv)) for m, g in zip(checks, rests, strict=True)]  # fmt: skip
        #: how far above its rest posture's E_u each member may end (a fraction of E_umax);
        #: a model checked but not planned for, ROBUST_RESIDUAL
        self.residual = ROBUST_RESIDUAL if self.members.robust else RESIDUAL_FRACTION
        self.terminal = self._terminal_node(rests[: self.members.count], held)
        self._terminal_rk = crocoddyl.IntegratedActionModelRK(
            self.terminal, crocoddyl.RKType.four, 0.0
        )
        scale = (
            self.acceleration_limit if self.acceleration_limit is not None else np.ones(system.n_a)
        )
        self._scale = scale
        self._running: dict[float, HeldAccelerationNode] = {}
        self._rollout_data: crocoddyl.ActionDataAbstract | None = None
        self.x0 = self.members.stack(self.q0, self.v0)
        self.seed: Plan | Seed | None = None
        """A previous plan to start from (``plan_move(..., initial_guess=...)``)."""
        self.verbose = False
        """Print the solver's iterations (mim-solvers' callbacks)."""

    # ------------------------------------------------------------------ building
    def _terminal_node(
        self, rests: list[np.ndarray], held: np.ndarray
    ) -> TargetAtRestModel | RobustTargetModel:
        """The terminal node: the target at rest, to :attr:`residual` on every member
        (``rests``: each member's rest posture at the target)."""
        if self.members.robust:
            slack = TERMINAL_SLACK * self.residual * self.energy_limit
            return RobustTargetModel(self.members, self.state, rests, self.goal_energies[: len(rests)],
                                     slack, self.energy_limit, ROBUST_WEIGHT)  # fmt: skip
        return TargetAtRestModel(self.system, self.state, self.goal, held)

    def _node_spacing(self, node_dt: float | None) -> float:
        dt = self.sample_dt
        if node_dt is not None:
            return max(1, round(check_positive("node_dt", node_dt, "s") / dt)) * dt
        period = fastest_period(self.system, self.goal)
        return max(1, math.floor(min(period / NODES_PER_PERIOD, MAX_NODE_DT) / dt + 1e-9)) * dt

    @property
    def node_bound(self) -> float:
        """The nodes' bound on E_u before any lowering: E_umax (1 − margin) [J]."""
        return self.energy_limit * (1.0 - self.margin)

    def running_model(self, bound: float) -> HeldAccelerationNode:
        if bound not in self._running:
            self._running[bound] = HeldAccelerationNode(self.members, self.state, self.node_dt, bound,
                                                        self.acceleration_limit, self.velocity_limit,
                                                        self._scale, CONTROL_WEIGHT)  # fmt: skip
        return self._running[bound]

    def rollout(self, us: list[np.ndarray]) -> list[np.ndarray]:
        """The node states under the accelerations ``us``, from x0: the nodes' C++ dynamics
        alone, on one data (a dynamics-only problem costs more to build than to roll out)."""
        node = self.running_model(self.energy_limit)
        integrator = node.integrator
        if self._rollout_data is None:
            self._rollout_data = integrator.createData()
        data = self._rollout_data
        x = self.x0
        xs = [x]
        for u in us:
            integrator.calc(data, x, node.torque(u))
            x = np.array(data.xnext)
            xs.append(x)
        return xs

    def build_problem(self, nodes: int, bound: float) -> crocoddyl.ShootingProblem:
        """The problem of ``nodes`` nodes under ``bound``; its node datas share the C++
        integrator's datas with the problems built before it (solved one after another)."""
        run = self.running_model(bound)
        run.reuse_datas()
        return crocoddyl.ShootingProblem(self.x0, [run] * nodes, self._terminal_rk)

    def initial_guess(self, nodes: int) -> list[np.ndarray]:
        """The seed plan's accelerations stretched to ``nodes`` nodes, where one was given
        (``plan_move(..., initial_guess=plan)``); else a quintic from (q0, v0) to the goal at
        rest in the actuated joints (:mod:`powervalve.plan.initial_guess`)."""
        if self.seed is not None and len(self.seed.a):
            ratio = self.seed.duration / (nodes * self.node_dt)
            return stretched(self.seed.a, ratio, nodes, self.acceleration_limit)
        delta = pin.difference(self.system.model, self.q0, self.goal)[self.system.sa]
        return quintic(delta, self.v0[self.system.sa], nodes, self.node_dt, self.acceleration_limit)

    def rescaled(self, attempt: Attempt, nodes: int) -> list[np.ndarray]:
        """An attempt's accelerations stretched in time to ``nodes`` nodes."""
        return stretched(
            np.array(attempt.us), attempt.nodes / nodes, nodes, self.acceleration_limit
        )

    # ------------------------------------------------------------------ solving
    def solve(
        self, nodes: int, guess: list[np.ndarray], iterations: int, fine: bool = True
    ) -> Attempt:
        """Solve with N = ``nodes`` in chunks of CHUNK iterations, checking the plan after
        each (:meth:`check`, on the nodes alone unless ``fine``); stop when it converges,
        when the solver makes no progress (a chunk that stops short of its iterations, or
        leaves the violation above STALL times the last chunk's), or after ``iterations``.
        Where the nodes hold the bound but the fine grid exceeds E_umax between them, lower
        the nodes' bound and go on."""
        bound = self.node_bound
        floor = self.energy_limit * MIN_BOUND_FRACTION
        attempt = Attempt(nodes, guess, PlanStatus.ITERATION_LIMIT, 0)
        solver, problem = self._solver(nodes, bound, iterations)
        xs, us = self.rollout(guess), list(guess)
        total, last = 0, math.inf
        while total < iterations:
            t0 = time.perf_counter()
            requested = min(CHUNK, iterations - total)
            solver.solve(xs, us, requested, False)
            done = int(solver.iter)
            total += done
            error = self.running_model(bound).error or self.terminal.error
            if error is not None:
                raise PlanError(
                    f"the planner's model failed: {type(error).__name__}: {error}",
                    PlanStatus.FAILED,
                )
            us = [np.array(u, dtype=float) for u in solver.us]
            if not all(np.all(np.isfinite(u)) for u in us):
                return Attempt(nodes, guess, PlanStatus.FAILED, total)
            if self.acceleration_limit is not None:
                us = [np.clip(u, -self.acceleration_limit, self.acceleration_limit) for u in us]
            violation = float(solver.constraint_norm) + float(solver.gap_norm)
            status = PlanStatus.ITERATION_LIMIT
            tried = Attempt(nodes, us, status, total, problem=problem, solver=solver)
            attempt = self.check(tried, bound, fine)
            _log.debug("N=%d bound=%.6g: %d iterations in %.3f s, violation %.3g, %s", nodes, bound, done,
                       time.perf_counter() - t0, violation, attempt.status.value)  # fmt: skip
            if attempt.status is PlanStatus.CONVERGED:
                return attempt
            tr = attempt.trajectory
            if tr is not None:  # nodes and target fine, the fine grid over the bound
                bound -= 2.0 * (attempt.worst_peak - self.energy_limit * (1.0 - 0.5 * self.margin))
                if bound < floor:
                    return attempt
                solver, problem = self._solver(nodes, bound, iterations)
                xs, last = self.rollout(us), math.inf
                continue
            # a chunk cut short at the KKT tolerance, on an iterate that is not yet the
            # plan (its end off the target, say): go on to a tighter tolerance; in a
            # failed line search, a new chunk from the same iterate takes no step either
            if done < requested and not tightened(solver):
                break
            if violation > STALL * last:
                break
            last = violation
            xs = list(solver.xs)
        attempt.iterations = total
        return attempt

    def _solver(
        self, nodes: int, bound: float, iterations: int
    ) -> tuple[mim_solvers.SolverCSQP, crocoddyl.ShootingProblem]:
        problem = self.build_problem(nodes, bound)
        return csqp(problem, iterations, self.verbose), problem

    def check(self, attempt: Attempt, bound: float, fine: bool = True) -> Attempt:
        """Converged when the plan ends at the target at rest and keeps E_u within E_umax
        (less half the margin), on every member: first on the nodes (cheap: their E_u
        within ``bound``), then re-simulated on the fine grid, which decides (without
        ``fine``, the nodes alone: converged but unverified, no ``trajectory``).
        ``attempt.trajectory`` is set only where the nodes pass."""
        xs = self.rollout(attempt.us)
        duration = attempt.nodes * self.node_dt
        if not all(self._at_target(k, q, v, duration)
                   for k, (_, q, v) in enumerate(self.members.split(xs[-1]))):  # fmt: skip
            return attempt
        tolerance = bound + RESIDUAL_FRACTION * self.energy_limit
        judged = self.members.judged
        if any(judged(q, v) > tolerance for x in xs for _, q, v in self.members.split(x)):
            return attempt
        if not fine:
            attempt.status = PlanStatus.CONVERGED
            return attempt
        runs = [self.resimulate(attempt.us, m) for m in self.members.checks]
        if any(tr is None for tr in runs):
            return attempt
        attempt.runs = [tr for tr in runs if tr is not None]
        attempt.trajectory = attempt.runs[0]
        if self.members.foreign_judges:  # their worst, as the valve over the box predicts it
            attempt.judged_peak = self.members.judged_peak(attempt.runs, self.sampled(attempt.us),
                                                           self.sample_dt)  # fmt: skip
        attempt.residual = max(float(tr.energy[-1]) - e
                               for tr, e in zip(attempt.runs, self.goal_energies, strict=True))  # fmt: skip
        within = attempt.worst_peak <= self.energy_limit * (1.0 - 0.5 * self.margin)
        if not all(self._at_target(k, tr.q[-1], tr.v[-1], tr.t[-1])
                   for k, tr in enumerate(attempt.runs)):  # fmt: skip
            attempt.trajectory = None  # the nodes' model and the fine grid disagree
        elif within:
            attempt.status = PlanStatus.CONVERGED
        return attempt

    def position_tolerance(self) -> np.ndarray:
        """How near its goal a move ends, per actuated coordinate [m or rad]: the one rule
        for "at the target"."""
        return POSITION_TOLERANCE * np.maximum(self.travel, 1e-3)

    def speed_tolerance(self, duration: float) -> np.ndarray:
        """How near rest a move of ``duration`` [s] ends (and a start counts as at rest),
        per actuated coordinate [m/s or rad/s]."""
        return self.position_tolerance() / max(duration, self.sample_dt)

    def _at_target(self, k: int, q: np.ndarray, v: np.ndarray, duration: float) -> bool:
        """Member k at the goal at rest: actuated joints within POSITION_TOLERANCE of the
        travel (speeds likewise, per duration), E_u within :attr:`residual` of E_umax
        above its rest posture's."""
        s = self.system
        scale = self.position_tolerance()
        err = np.abs(pin.difference(s.model, self.goal, q)[s.sa])
        if not (np.all(err <= scale) and np.all(np.abs(v[s.sa]) <= self.speed_tolerance(duration))):
            return False
        residual = self.residual if k < self.members.count else max(self.residual, ROBUST_RESIDUAL)
        energy = self.members.checks[k].energy(q, v)
        return energy - self.goal_energies[k] <= residual * self.energy_limit

    def resimulate(
        self, us: list[np.ndarray], member: UnderactuatedSystem | None = None
    ) -> FineGridRun | None:
        """The plan on the fine grid of ``member`` (default: the system), a_a held per
        sample (None where it diverges)."""
        return resimulate(member or self.system, self.q0, self.v0, self.sampled(us),
                          self.sample_dt, self.substeps, self.energy_limit)  # fmt: skip

    def sampled(self, us: list[np.ndarray]) -> np.ndarray:  # per valve sample, (K, n_a)
        return np.repeat(np.array(us), int(round(self.node_dt / self.sample_dt)), axis=0)

    # ------------------------------------------------------------------ result
    def to_plan(self, attempt: Attempt, elapsed: float) -> Plan:
        s = self.system
        N = len(attempt.us)
        if N:
            xs = np.array(self.rollout(attempt.us))
        else:
            xs = self.x0[None, :]
        q, v = xs[:, : s.nq], xs[:, self.members.count * s.nq :][:, : s.nv]
        energy = np.array([s.energy(qk, vk) for qk, vk in zip(q, v, strict=True)])
        tr = attempt.trajectory
        return Plan(
            t=np.arange(N + 1) * self.node_dt, q=q, v=v, a=np.array(attempt.us).reshape(N, s.n_a),
            energy=energy, duration=N * self.node_dt, status=attempt.status,
            iterations=attempt.iterations, solve_time=elapsed, energy_limit=self.energy_limit,
            energy_peak=attempt.worst_peak if tr is not None else math.nan,
            residual_energy=attempt.residual, goal=self.goal.copy(), sample_dt=self.sample_dt,
            resimulated=tr, system=s, problem=attempt.problem, solver=attempt.solver,  # type: ignore[arg-type]
            lower_bound=attempt.lower_bound, longest_failed=attempt.longest_failed,
            judges=tuple(self.members.judges),
            member_runs=tuple(attempt.runs) if self.members.certifies_box else (),
        )  # fmt: skip
