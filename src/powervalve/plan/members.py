"""The models a plan holds the bound on: the planner's model alone, or, for a robust plan,
that model and every vertex model of an uncertainty box (:class:`Members`).

A robust plan is one actuated motion for all of them at once. Its state stacks each
member's state: x = (q⁰, …, q^{K−1}, v⁰, …, v^{K−1}), the state of one Pinocchio model
made of the K members side by side (:func:`stacked_model`, joints renamed ``m<k>/…``), so
that crocoddyl's multibody state and its C++ dynamics carry the members as one tree with
K independent branches. Every member starts from the measured state and is driven by the
same control a_a; their actuated parts stay equal (each holds a_a), their unactuated parts
each follow their own member's eq. (7).

The bound is judged as the valve over the box judges it (:mod:`powervalve.valve.robust_kernel`):
E_u at a state is the largest over the box's vertex models (the *judges*), so a robust
plan keeps that worst case within the bound along every member's motion, and the robust
valve passes it through on any of them. A plan on one model is judged by that model.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..model.held_dynamics import HeldDynamics
from ..model.integrate import FineGrid
from ..model.joint_values import random_configuration
from ..model.system import UnderactuatedSystem
from ..model.uncertainty import ParameterBox, perturbed_system

if TYPE_CHECKING:
    from .resimulation import FineGridRun


def stacked_model(models: list[pin.Model]) -> pin.Model:
    """One model of ``models`` side by side under the world, member k's joints and frames
    renamed ``m<k>/<name>``; its q and v are the members' in order. One model: itself."""
    if len(models) == 1:
        return models[0]
    out: pin.Model | None = None
    for k, model in enumerate(models):
        named = pin.Model(model)
        for j in range(1, named.njoints):
            named.names[j] = f"m{k}/{named.names[j]}"
        for i in range(len(named.frames)):
            frame = named.frames[i]
            frame.name = f"m{k}/{frame.name}"
            named.frames[i] = frame
        out = named if out is None else pin.appendModel(out, named, 0, pin.SE3.Identity())
    assert out is not None
    out.gravity = models[0].gravity
    return out


class Members:
    """The members of a plan and the layout of their stacked state.

    Args:
        systems: The members, the planner's model first; all of one kinematics.
        judges: The models whose largest E_u at a state is the bound's measure
            (default: the members).
    """

    def __init__(
        self, systems: list[UnderactuatedSystem], judges: list[UnderactuatedSystem] | None = None,
        checked: list[UnderactuatedSystem] | None = None,
    ) -> None:  # fmt: skip
        self.systems = list(systems)
        self.judges = self.systems if judges is None else list(judges)
        #: the models the plan is run on, on the fine grid, and checked on: the members,
        #: then ``checked``'s models that move as none of them does (checked, not planned for)
        self.checks = list(self.systems)
        for model in checked or []:
            if not any(same_motion(model, m) for m in self.checks):
                self.checks.append(model)
        #: E_u(q, v) of each judge: the system's own where it judges itself, the fast
        #: kernel's (eq. 3 without M, to 1e-10) for a box's many rows
        self.energies = (
            [j.energy for j in self.judges]
            if judges is None
            else [HeldDynamics(j).energy for j in self.judges]
        )
        self.count = len(self.systems)
        first = self.systems[0]
        self.nq, self.nv = first.nq, first.nv
        self.model = stacked_model([s.model for s in self.systems])
        K = self.count
        #: per member: its actuated velocity coordinates in the stacked v
        self.actuated = [np.asarray(first.idx_a) + k * self.nv for k in range(K)]
        self._grids: list[list[tuple[FineGrid, list[Callable[..., float]]]]] | None = None

    @classmethod
    def of(
        cls, system: UnderactuatedSystem, box: ParameterBox | None = None,
        judged_over: ParameterBox | None = None, checked_over: ParameterBox | None = None,
        base: UnderactuatedSystem | None = None,
    ) -> Members:  # fmt: skip
        """``system`` alone, or ``system`` and the box's vertex models, judged by the
        vertex models; a vertex that moves as an earlier member does (a point payload's
        mass: :func:`same_motion`) is judged but not simulated twice. ``judged_over``: the
        judges are that box's vertex models instead (the valve's box, where the members
        are a model identified within it); ``checked_over``: that box's vertex models are
        checked as well. ``base``: the model the boxes' parameters change (default:
        ``system``; the nominal model, where ``system`` is a point of its boxes)."""
        base = system if base is None else base
        judges = None if judged_over is None else _vertices(base, judged_over)
        checked = None if checked_over is None else _vertices(base, checked_over)
        if box is None:
            return cls([system], judges, checked)
        vertices = _vertices(base, box)
        motions = [system]
        for vertex in vertices:
            if not any(same_motion(vertex, m) for m in motions):
                motions.append(vertex)
        return cls(motions, vertices if judges is None else judges, checked)

    @property
    def robust(self) -> bool:
        """More than one member: one motion for several models."""
        return self.count > 1

    @property
    def foreign_judges(self) -> bool:
        """Judges that are not the members (a box's vertex models)."""
        return self.judges is not self.systems

    @property
    def certifies_box(self) -> bool:
        """Checked on more than one model: the plan certifies any plant between them that
        follows its actuated motion (:meth:`powervalve.PlanReference.certified_limit`)."""
        return len(self.checks) > 1

    @property
    def rows(self) -> int:
        """Energy rows per node: one per member and judge."""
        return self.count * len(self.judges)

    def judged(self, q: np.ndarray, v: np.ndarray) -> float:
        """The bound's measure of E_u at (q, v) [J]: the judges' largest."""
        return max(energy(q, v) for energy in self.energies)

    def judged_peak(
        self, runs: Sequence[FineGridRun], accelerations: np.ndarray, dt: float
    ) -> float:
        """The bound's measure along the checked models' fine-grid ``runs`` of ``accelerations``
        (per sample, (K, n_a)) as the valve over the box predicts it [J]: at every sample
        state, E_u of each judge, and over the sample that follows, each judge's E_u under
        its *own* dynamics (one RK4 step of the sample from that state). The valve does not
        know which vertex the plant is, so it predicts each vertex's next sample from the
        measured state; a member's state is not on the other vertices' motions, and there
        a judge's E_u can rise faster than along any member's motion. A plan at the bound on
        the members alone was braked by the valve on a vertex plant (the paper's crane,
        mass 1.5 kg, rope x 0.8: the certificate lost at 0.993 E_umax, 80 CANNOT_HOLD
        samples after it, 0.34 E_umax of swing left)."""
        peak = max(self.judged(q, v) for tr in runs for q, v in zip(tr.q, tr.v, strict=True))
        if not self.foreign_judges:
            return peak
        if self._grids is None:
            self._grids = self._prediction_grids()
        for tr, grids in zip(runs, self._grids, strict=True):
            for k, a in enumerate(accelerations):
                q, v = tr.q[k], tr.v[k]
                for grid, energies in grids:
                    q1, v1 = grid.sample(q, v, a, dt)[:2]
                    peak = max(peak, max(energy(q1, v1) for energy in energies))
        return peak

    def _prediction_grids(self) -> list[list[tuple[FineGrid, list[Callable[..., float]]]]]:
        """Per checked model, one grid of one RK4 step per motion among the judges that do
        not move as that model does (on its own motion a judge's next sample is the run's
        next state, judged already), with the E_u of every judge that moves so: judges
        that move alike (a payload's masses) share the step."""
        motions: list[tuple[UnderactuatedSystem, list[Callable[..., float]]]] = []
        for judge, energy in zip(self.judges, self.energies, strict=True):
            alike = next((m for m in motions if same_motion(judge, m[0])), None)
            if alike is None:
                motions.append((judge, [energy]))
            else:
                alike[1].append(energy)
        grids = [(FineGrid(judge, 1), energies, judge) for judge, energies in motions]
        return [[(g, es) for g, es, judge in grids if not same_motion(judge, m)]
                for m in self.checks]  # fmt: skip

    def stack(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The stacked state with every member at (q, v)."""
        return np.concatenate([np.tile(q, self.count), np.tile(v, self.count)])

    def split(self, x: np.ndarray) -> Iterator[tuple[UnderactuatedSystem, np.ndarray, np.ndarray]]:
        """(member, its q, its v) for each member, from a stacked state (views)."""
        nq, nv, Q = self.nq, self.nv, self.count * self.nq
        for k, system in enumerate(self.systems):
            yield system, x[k * nq : (k + 1) * nq], x[Q + k * nv : Q + (k + 1) * nv]

    def energy_rows(self) -> list[tuple[int, Callable[..., float], UnderactuatedSystem, slice,
                                        slice, slice, slice]]:  # fmt: skip
        """The energy rows of a node, one per (member, judge): (row, the judge's E_u(q, v),
        the judge, the member's q and v slices of the stacked state, and its position and
        velocity directions in the stacked tangent space)."""
        nq, nv, Q = self.nq, self.nv, self.count * self.nq
        return [(k * len(self.judges) + i, energy, judge, slice(k * nq, (k + 1) * nq),
                 slice(Q + k * nv, Q + (k + 1) * nv), *self.tangent(k))
                for k in range(self.count)
                for i, (energy, judge) in enumerate(zip(self.energies, self.judges, strict=True))]  # fmt: skip

    def tangent(self, k: int) -> tuple[slice, slice]:
        """Member k's position and velocity directions in the stacked tangent space."""
        nv, V = self.nv, self.count * self.nv
        return slice(k * nv, (k + 1) * nv), slice(V + k * nv, V + (k + 1) * nv)


#: Two models move alike when eq. (7) agrees to this, relative, at SAME_MOTION_STATES
#: random states and actuated accelerations: far below what the planner's energy margin
#: (ENERGY_MARGIN) absorbs, and above the crane's massless helpers (a 1e-6 kg gimbal, 1e-12
#: kg m² inertias), which leave point payloads of other masses 3e-11 apart.
SAME_MOTION_TOLERANCE = 1e-9
SAME_MOTION_STATES = 4


def _vertices(system: UnderactuatedSystem, box: ParameterBox) -> list[UnderactuatedSystem]:
    return [perturbed_system(system, p) for p in box.vertices()]


def same_motion(a: UnderactuatedSystem, b: UnderactuatedSystem) -> bool:
    """Whether ``a`` and ``b`` (one kinematics) move alike under any held a_a: their a_u of
    eq. (7) agrees at random states (seeded: the answer is the same every time)."""
    rng = np.random.default_rng(0)
    for _ in range(SAME_MOTION_STATES):
        q = random_configuration(a.model, rng, 1.0)
        v, acc = rng.standard_normal(a.nv), np.zeros(a.nv)
        acc[a.idx_a] = rng.standard_normal(a.n_a)
        ua, ub = a.unactuated_response(q, v, acc)[0], b.unactuated_response(q, v, acc)[0]
        if np.max(np.abs(ua - ub)) > SAME_MOTION_TOLERANCE * max(np.max(np.abs(ua)), 1.0):
            return False
    return True
