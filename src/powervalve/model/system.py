"""An underactuated mechanism: a Pinocchio model split into actuated and unactuated joints.

The system owns its ``pin.Data``, resolves joint names to velocity indices once (from
``idx_v``/``nv``, never ``idx_q``), and computes the partitioned quantities of the paper
for any chain (docs/design.md §2):

- the blocks M_aa, M_au, M_ua, M_uu (CRBA), C_ua, C_uu (``computeCoriolisMatrix``),
  g_a, g_u (``computeGeneralizedGravity``) and nle = C v + g;
- the unactuated energy E_u = ½ v_uᵀ M_uu v_u + U(q) − U(q_a, q_u⁰)  (eq. 3);
- the virtual force F_u = −M_ua a_a − C_ua v_a  (eq. 9) and the power
  P_u = Ė_u = v_uᵀ F_u + P_g = wᵀ a_a + b, with P_g = v_aᵀ (g_a(q) − g_a(q_a, q_u⁰));
- the unactuated acceleration a_u = −M_uu⁻¹ (M_ua a_a + nle_u)  (eq. 7).

The checked, allocating forms for analysis (:meth:`dynamics` and the quantities built on
it) come from :class:`~powervalve.model.analysis.Analysis`.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np
import pinocchio as pin

from ..exceptions import ShapeError, UnknownJointError
from .analysis import Analysis, FloatArray
from .energy import Energy
from .equilibrium import DEFAULT_REFERENCE, FOLLOW_TOLERANCE, EquilibriumTracker, choose_reference
from .joint_values import finite_vector, non_finite, q_shape_error, set_joint
from .linalg import negated_solver
from .partition import (
    Index,
    as_index,
    block_index,
    check_unactuated_inertia,
    configuration_indices,
    potential_separates,
    split_joints,
    velocity_indices,
)
from .urdf import build_model, read_urdf


class UnderactuatedSystem(Energy, Analysis):
    """A Pinocchio model with a set of unactuated joints.

    Args:
        model: The Pinocchio model. It is copied; the caller's model is never modified.
        unactuated: Names of the unactuated joints. Every other moving joint is actuated.
        rest: Rest configuration q_u⁰ of unactuated joints, as ``{joint: position}``
            (a number for 1-coordinate joints, a sequence of nq numbers otherwise).
            Missing joints rest at Pinocchio's neutral configuration. U_u is measured
            from it.
        gravity: Gravity vector [m/s²]. Defaults to the model's (Pinocchio: [0, 0, −9.81]).
        energy_reference: Where E_u's potential is measured from: ``"rest"`` (U(q_a, q_u⁰)),
            ``"equilibrium"`` (U(q_a, q_u*(q_a)), the stable static equilibrium of the
            unactuated joints at the actuated posture: the energy of the swing, zero at rest
            in any posture), or ``"auto"`` (the equilibrium where gravity couples q_a and q_u
            and a stable one exists, else rest; the default). Resolved in
            ``energy_reference``, with the reason in ``energy_reference_why``. With the
            equilibrium, q_u⁰ (``q_rest_u``, :meth:`neutral`) is where the unactuated joints
            hang at the neutral actuated posture; "rest" measures from ``rest`` as given.

    Raises:
        UnknownJointError: A name is not a joint of the model (the message lists them).
        FixedJointError: A name is a fixed joint.
        PartitionError: No joint, or every joint, is unactuated.
        SingularInertiaError: M_uu is singular at the neutral configuration.
    """

    def __init__(
        self,
        model: pin.Model,
        unactuated: Sequence[str],
        *,
        rest: Mapping[str, float | Sequence[float]] | None = None,
        gravity: Sequence[float] | None = None,
        energy_reference: str = DEFAULT_REFERENCE,
    ) -> None:
        self.model: pin.Model = pin.Model(model)
        if gravity is not None:
            g = finite_vector("gravity", gravity, 3)
            self.model.gravity = pin.Motion(np.concatenate([g, np.zeros(3)]))
        self.data: pin.Data = self.model.createData()
        m = self.model
        self.unactuated: tuple[str, ...]
        self.actuated: tuple[str, ...]
        self.actuated, self.unactuated = split_joints(m, unactuated)
        self.idx_a: np.ndarray = velocity_indices(m, self.actuated)
        """Velocity indices of the actuated joints, in model order."""
        self.idx_u: np.ndarray = velocity_indices(m, self.unactuated)
        """Velocity indices of the unactuated joints, in model order."""
        self.iq_a: np.ndarray = configuration_indices(m, self.actuated)
        """Configuration indices of the actuated joints."""
        self.iq_u: np.ndarray = configuration_indices(m, self.unactuated)
        """Configuration indices of the unactuated joints."""
        self.n_a: int = int(self.idx_a.size)
        self.n_u: int = int(self.idx_u.size)
        self.sa: Index = as_index(self.idx_a)
        self.su: Index = as_index(self.idx_u)
        self.sqa: Index = as_index(self.iq_a)
        self.squ: Index = as_index(self.iq_u)
        # Block indexers, built once: M[self.ix_ua] is M_ua (a view when contiguous).
        self.ix_aa = block_index(self.idx_a, self.idx_a)
        self.ix_au = block_index(self.idx_a, self.idx_u)
        self.ix_ua = block_index(self.idx_u, self.idx_a)
        self.ix_uu = block_index(self.idx_u, self.idx_u)
        wanted = set(self.unactuated)

        q0 = pin.neutral(m)
        for name, value in (rest or {}).items():
            if name not in wanted:
                raise UnknownJointError(name, self.unactuated, "rest (unactuated joints)")
            set_joint(m, q0, name, value, "rest")
        self.q_rest_u: np.ndarray = q0[self.squ].copy()
        """Rest configuration q_u⁰ of the unactuated coordinates (with the equilibrium
        reference, the stable equilibrium at the neutral actuated posture)."""
        self._given_rest_u = self.q_rest_u.copy()  # as given: what "rest" measures from
        self._qr = q0.copy()  # scratch (q_a, q_u⁰): its u-part always holds q_u⁰
        self._separates: bool | None = None
        self._fixed: tuple[np.ndarray, float] | None = None  # (q_a*, q_u) buffer, U(q_a*, q_u⁰)
        self._neg_solve = negated_solver(self.n_u)  # −M_uu⁻¹ r, closed form for n_u ≤ 2
        check_unactuated_inertia(self, pin.neutral(m))
        self._set_reference(energy_reference)

    def _set_reference(self, requested: str) -> None:
        """Resolve E_u's potential reference (:func:`~powervalve.model.equilibrium.choose_reference`)."""
        self._tracker: EquilibriumTracker | None = None
        self._place_rest(self._given_rest_u)
        self.energy_reference, self.energy_reference_why, self._tracker, rest = choose_reference(
            self, requested
        )
        if rest is not None:  # the unactuated joints at rest hang at their equilibrium
            self._place_rest(rest)

    def _place_rest(self, rest_u: np.ndarray) -> None:
        self.q_rest_u = np.array(rest_u, dtype=float)
        self._qr[self.squ] = rest_u

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike[str],
        unactuated: Sequence[str] | Literal["auto"],
        *,
        rest: Mapping[str, float | Sequence[float]] | None = None,
        gravity: Sequence[float] | None = None,
        free_flyer: bool = False,
        mimic: Literal["reject", "independent"] = "reject",
        energy_reference: str = DEFAULT_REFERENCE,
    ) -> UnderactuatedSystem:
        """Load a URDF file and mark ``unactuated`` joints.

        Args:
            path: The URDF file.
            unactuated: Joint names, or ``"auto"`` to take the joints with
                ``effort="0"`` (or, when the URDF has transmissions, those without one);
                the pick is logged (logger ``powervalve``, level INFO) and is
                ``system.unactuated``.
            rest, gravity, energy_reference: As in the constructor.
            free_flyer: Attach the root link with a free-flyer joint ``root_joint``.
            mimic: ``"reject"`` (default) refuses ``<mimic>`` joints, because Pinocchio's
                Coriolis matrix is wrong for mimic models; ``"independent"`` makes each
                an independent degree of freedom.

        Raises:
            URDFError: The file is missing, unreadable, malformed or rejected.
        """
        text = read_urdf(path, mimic)
        model = build_model(text, os.fspath(path), free_flyer=free_flyer, mimic=mimic)
        if isinstance(unactuated, str) and unactuated == "auto":
            from .urdf import suggest_unactuated

            unactuated = suggest_unactuated(text, os.fspath(path))
            logging.getLogger("powervalve").info(
                "unactuated='auto' picked %s in %s", ", ".join(unactuated), os.fspath(path)
            )
        system = cls(
            model, unactuated, rest=rest, gravity=gravity, energy_reference=energy_reference
        )
        system.urdf_path = os.path.abspath(os.fspath(path))
        return system

    urdf_path: str | None = None
    """The URDF the system was loaded from, if any (for visualisation)."""

    def with_model(self, model: pin.Model) -> UnderactuatedSystem:
        """The same joints, rest configuration and gravity on another model of the same
        kinematics (a plant whose link parameters differ: :mod:`powervalve.model.uncertainty`)."""
        other = type(self)(model, self.unactuated, gravity=self.gravity.tolist(),
                           energy_reference="rest")  # fmt: skip
        other._given_rest_u = self._given_rest_u.copy()
        other.urdf_path = self.urdf_path
        other._set_reference(self.energy_reference)  # its own equilibrium, from the same rest
        return other

    def with_energy_reference(self, reference: str) -> UnderactuatedSystem:
        """The same system, with E_u measured from another reference ("rest",
        "equilibrium", "auto")."""
        other = self.with_model(self.model)
        other._set_reference(reference)
        return other

    # ------------------------------------------------------------------ names & vectors
    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    @property
    def gravity(self) -> np.ndarray:
        """Gravity vector [m/s²]."""
        return np.array(self.model.gravity.linear)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Every moving joint, in model order."""
        return tuple(
            n for n in self.model.names[1:] if self.model.joints[self.model.getJointId(n)].nv > 0
        )

    def prismatic_joints(self) -> list[str]:
        """Moving joints whose coordinate is a length [m] (prismatic)."""
        out = []
        for name in self.joint_names:
            short = self.model.joints[self.model.getJointId(name)].shortname()
            if short.startswith("JointModelP") and "Planar" not in short:
                out.append(name)
        return out

    def coordinate_names(self, kind: Literal["q", "v"] = "q") -> list[str]:
        """Names of the q (or v) coordinates: a 1-coordinate joint's own name, else
        ``name:0``, ``name:1``, …"""
        out: list[str] = []
        for name in self.joint_names:
            j = self.model.joints[self.model.getJointId(name)]
            n = j.nq if kind == "q" else j.nv
            out.extend([name] if n == 1 else [f"{name}:{i}" for i in range(n)])
        return out

    def neutral(self) -> np.ndarray:
        """Pinocchio's neutral configuration, with the unactuated joints at rest."""
        q = pin.neutral(self.model)
        q[self.squ] = self.q_rest_u
        return q

    def configuration(
        self, positions: Mapping[str, float | Sequence[float]] | None = None
    ) -> np.ndarray:
        """A configuration vector from ``{joint: position}``; others at :meth:`neutral`.

        A continuous joint takes its angle [rad]; a joint with nq > 1 otherwise takes nq
        numbers.
        """
        q = self.neutral()
        for name, value in (positions or {}).items():
            if not self.model.existJointName(name):
                raise UnknownJointError(name, self.joint_names, "initial positions")
            set_joint(self.model, q, name, value, "initial")
        return q

    # ------------------------------------------------------------------ input checks
    def check_state(self, q: FloatArray, v: FloatArray) -> tuple[np.ndarray, np.ndarray]:
        """Return q, v as float arrays, or raise ShapeError / NonFiniteError."""
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.nq,):
            raise q_shape_error(self, q.shape)
        if v.shape != (self.nv,):
            raise ShapeError("v", (self.nv,), v.shape)
        if not np.all(np.isfinite(q)):
            raise non_finite(q, "q", self.coordinate_names("q"), "q and v must be finite")
        if not np.all(np.isfinite(v)):
            raise non_finite(v, "v", self.coordinate_names("v"), "q and v must be finite")
        return q, v

    def check_actuated(self, a_a: FloatArray, name: str = "a_ref") -> np.ndarray:
        a = np.asarray(a_a, dtype=float)
        if a.shape != (self.n_a,):
            raise ShapeError(name, (self.n_a,), a.shape)
        if not np.all(np.isfinite(a)):
            names = [self.coordinate_names("v")[i] for i in self.idx_a]
            raise non_finite(a, name, names, f"{name} must be finite")
        return a

    # ------------------------------------------------------------------ physics
    def rest_configuration(self, q: FloatArray) -> np.ndarray:
        """(q_a, q_u⁰): a copy of q with the unactuated joints at rest."""
        return self._rest_scratch(q).copy()

    def _rest_scratch(self, q: FloatArray) -> np.ndarray:
        """(q_a, q_u⁰) in the system's scratch buffer, valid until the next call (the hot
        paths' form of :meth:`rest_configuration`)."""
        if self._tracker is not None:  # the moving equilibrium (q_a, q_u*(q_a))
            return self._tracker.posture(np.asarray(q, dtype=float))
        qr = self._qr
        qr[self.sqa] = np.asarray(q, dtype=float)[self.sqa]
        return qr

    @property
    def equilibrium_moves(self) -> bool:
        """True where E_u is measured from an equilibrium that moves with q_a (tracked)."""
        return self._tracker is not None

    def restart_equilibrium(self) -> None:
        """Follow a moving equilibrium afresh from the one found at construction: its well
        depends on the path q_a took, so each run starts here (``PowerValve.reset``)."""
        if self._tracker is not None:
            self._tracker.restart()

    def equilibrium_follower(self, tolerance: float = FOLLOW_TOLERANCE) -> EquilibriumTracker | None:  # fmt: skip
        """Where E_u is measured from a moving equilibrium: a tracker of q_u*(q_a), to
        ``tolerance``, for rollouts from the state the system tracks (else None)."""
        return None if self._tracker is None else self._tracker.follower(tolerance)

    @property
    def gravity_separates(self) -> bool:
        """True when g_a does not depend on q_u (U = U_a(q_a) + U_u(q_u)), so P_g ≡ 0.
        Checked once, at random configurations, to 1e-12 of the gravity scale."""
        if self._separates is None:
            self._separates = potential_separates(self)
        return self._separates

    def unactuated_response(self, q: np.ndarray, v: np.ndarray, acc: np.ndarray, M: np.ndarray | None = None,
                            data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """Eq. (7), the one kernel: a_u = −M_uu⁻¹ (M_ua a_a + nle_u) for ``acc`` = [a_a; 0]
        (zero in the unactuated coordinates), from one RNEA pass (its u-rows are
        M_ua a_a + nle_u) and M(q) (computed after it when not given). Returns (a_u, M).

        Args:
            data: The ``pin.Data`` to use (default: the system's own).
        """
        m = self.model
        d = self.data if data is None else data
        rhs = pin.rnea(m, d, q, v, acc)[self.su]
        if M is None:
            M = pin.crba(m, d, q)
        return self._neg_solve(M[self.ix_uu], rhs), M

    def __repr__(self) -> str:
        joints = f"actuated={list(self.actuated)}, unactuated={list(self.unactuated)}"
        return f"UnderactuatedSystem(nq={self.nq}, nv={self.nv}, {joints})"
