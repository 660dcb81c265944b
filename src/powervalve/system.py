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
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from .exceptions import (
    NonFiniteError,
    ShapeError,
    SingularInertiaError,
    UnknownJointError,
)
from .isolation import coupling_scale, isolating_solution
from .linalg import negated_solver
from .partition import (
    Index,
    as_index,
    block_index,
    configuration_indices,
    split_joints,
    velocity_indices,
)
from .urdf import build_model, read_urdf

FloatArray = np.ndarray


@dataclass(frozen=True)
class PartitionedDynamics:
    """The partitioned dynamics at one state (copies; safe to keep).

    Blocks follow the order of ``system.actuated`` (a) and ``system.unactuated`` (u).
    Units are SI: M in [kg] or [kg m] or [kg m²], C in M's units per [s], g in [N] or [N m].
    """

    M_aa: FloatArray
    M_au: FloatArray
    M_ua: FloatArray
    M_uu: FloatArray
    C_aa: FloatArray
    C_au: FloatArray
    C_ua: FloatArray
    C_uu: FloatArray
    g_a: FloatArray
    g_u: FloatArray
    nle_a: FloatArray
    nle_u: FloatArray
    energy: float
    """E_u [J], eq. (3) generalised (docs/design.md §2)."""
    gravity_power: float
    """P_g = v_aᵀ (g_a(q) − g_a(q_a, q_u⁰)) [W]; zero when U separates."""
    w: FloatArray
    """P_u = wᵀ a_a + b: w = −M_uaᵀ v_u [W s²/m or W s²/rad]."""
    b: float
    """P_u = wᵀ a_a + b: b = −v_uᵀ C_ua v_a + P_g [W]."""


class UnderactuatedSystem:
    """A Pinocchio model with a set of unactuated joints.

    Args:
        model: The Pinocchio model. It is copied; the caller's model is never modified.
        unactuated: Names of the unactuated joints. Every other moving joint is actuated.
        rest: Rest configuration q_u⁰ of unactuated joints, as ``{joint: position}``
            (a number for 1-coordinate joints, a sequence of nq numbers otherwise).
            Missing joints rest at Pinocchio's neutral configuration. U_u is measured
            from it.
        gravity: Gravity vector [m/s²]. Defaults to the model's (Pinocchio: [0, 0, −9.81]).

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
    ) -> None:
        self.model: pin.Model = pin.Model(model)
        if gravity is not None:
            g = _finite_vector("gravity", gravity, 3)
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
            self._set_joint(q0, name, value, "rest")
        self.q_rest_u: np.ndarray = q0[self.squ].copy()
        """Rest configuration q_u⁰ of the unactuated coordinates."""
        self._qr = q0.copy()  # scratch (q_a, q_u⁰): its u-part always holds q_u⁰
        self._separates: bool | None = None
        self._fixed: tuple[np.ndarray, float] | None = None  # (q_a*, q_u) buffer, U(q_a*, q_u⁰)
        self._neg_solve = negated_solver(self.n_u)  # −M_uu⁻¹ r, closed form for n_u ≤ 2
        self._check_inertia(pin.neutral(m))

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
    ) -> UnderactuatedSystem:
        """Load a URDF file and mark ``unactuated`` joints.

        Args:
            path: The URDF file.
            unactuated: Joint names, or ``"auto"`` to take the joints with
                ``effort="0"`` (or, when the URDF has transmissions, those without one);
                the pick is logged (logger ``powervalve``, level INFO) and is
                ``system.unactuated``.
            rest: As in the constructor.
            gravity: As in the constructor.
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
        system = cls(model, unactuated, rest=rest, gravity=gravity)
        system.urdf_path = os.path.abspath(os.fspath(path))
        return system

    urdf_path: str | None = None
    """The URDF the system was loaded from, if any (for visualisation)."""

    def with_model(self, model: pin.Model) -> UnderactuatedSystem:
        """The same joints, rest configuration and gravity on another model of the same
        kinematics (a plant whose link parameters differ: :mod:`powervalve.uncertainty`)."""
        other = type(self)(model, self.unactuated, gravity=self.gravity.tolist())
        other.q_rest_u = self.q_rest_u.copy()
        other._qr[other.squ] = self.q_rest_u
        other.urdf_path = self.urdf_path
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
            self._set_joint(q, name, value, "initial")
        return q

    def _set_joint(self, q: np.ndarray, name: str, value: Any, what: str) -> None:
        j = self.model.joints[self.model.getJointId(name)]
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        if not np.all(np.isfinite(arr)):
            raise NonFiniteError(
                f"{what} position of joint '{name}' is not finite: {value}", name, value
            )
        if j.nq == 2 and j.nv == 1 and arr.size == 1:  # continuous joint: an angle
            q[j.idx_q : j.idx_q + 2] = [np.cos(arr[0]), np.sin(arr[0])]
            return
        if arr.size != j.nq:
            raise ShapeError(f"{what} position of joint '{name}'", (j.nq,), arr.shape)
        q[j.idx_q : j.idx_q + j.nq] = arr

    def _check_inertia(self, q: np.ndarray) -> None:
        M = pin.crba(self.model, self.data, q)
        if not np.all(np.isfinite(M)):
            raise SingularInertiaError(self.unactuated, float("nan"))
        Muu = M[self.ix_uu]
        Muu = 0.5 * (Muu + Muu.T)
        eig, vec = np.linalg.eigh(Muu)
        scale = max(float(np.max(np.abs(np.diag(M)))), 1e-300)
        if eig[0] <= 1e-12 * scale:
            weak = np.abs(vec[:, 0]) > 1e-3
            bad: list[str] = []
            offset = 0
            for name in self.unactuated:
                nv = self.model.joints[self.model.getJointId(name)].nv
                if np.any(weak[offset : offset + nv]):
                    bad.append(name)
                offset += nv
            raise SingularInertiaError(bad or self.unactuated, float(eig[0]))

    # ------------------------------------------------------------------ input checks
    def check_state(self, q: FloatArray, v: FloatArray) -> tuple[np.ndarray, np.ndarray]:
        """Return q, v as float arrays, or raise ShapeError / NonFiniteError."""
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.nq,):
            err = ShapeError("q", (self.nq,), q.shape)
            if self.nq != self.nv:
                joints = [
                    f"{n} ({j.nq} numbers for {j.nv} velocit{'y' if j.nv == 1 else 'ies'})"
                    for n in self.joint_names
                    if (j := self.model.joints[self.model.getJointId(n)]).nq != j.nv
                ]
                err.args = (
                    f"{err.args[0]}; q has more coordinates (nq = {self.nq}) than v (nv = "
                    f"{self.nv}): {', '.join(joints)}; a continuous joint takes (cos, sin), "
                    "so build q with system.configuration({joint: angle, ...})",
                )
            raise err
        if v.shape != (self.nv,):
            raise ShapeError("v", (self.nv,), v.shape)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise NonFiniteError("q and v must be finite", "q/v")
        return q, v

    def check_actuated(self, a_a: FloatArray, name: str = "a_ref") -> np.ndarray:
        a = np.asarray(a_a, dtype=float)
        if a.shape != (self.n_a,):
            raise ShapeError(name, (self.n_a,), a.shape)
        if not np.all(np.isfinite(a)):
            raise NonFiniteError(f"{name} must be finite", name)
        return a

    # ------------------------------------------------------------------ physics
    def rest_configuration(self, q: FloatArray) -> np.ndarray:
        """(q_a, q_u⁰): a copy of q with the unactuated joints at rest."""
        return self._rest_scratch(q).copy()

    def _rest_scratch(self, q: FloatArray) -> np.ndarray:
        """(q_a, q_u⁰) in the system's scratch buffer, valid until the next call (the hot
        paths' form of :meth:`rest_configuration`)."""
        qr = self._qr
        qr[self.sqa] = np.asarray(q, dtype=float)[self.sqa]
        return qr

    @property
    def gravity_separates(self) -> bool:
        """True when g_a does not depend on q_u (U = U_a(q_a) + U_u(q_u)), so P_g ≡ 0.
        Checked once, at random configurations, to 1e-12 of the gravity scale."""
        if self._separates is None:
            self._separates = self._check_separation()
        return self._separates

    def _check_separation(self, samples: int = 6) -> bool:
        m, d = self.model, self.data
        rng = np.random.default_rng(SEPARABILITY_SEED)
        for _ in range(samples):
            q = pin.randomConfiguration(m, -np.pi * np.ones(m.nq), np.pi * np.ones(m.nq))
            if not np.all(np.isfinite(q)):  # infinite joint limits
                q = pin.integrate(m, pin.neutral(m), rng.uniform(-1.0, 1.0, m.nv))
            g = pin.computeGeneralizedGravity(m, d, q)
            scale = 1e-12 * max(1.0, float(np.max(np.abs(g[self.sa]), initial=0.0)))
            if np.max(np.abs(self.gravity_difference(q, g)), initial=0.0) > scale:
                return False
        return True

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

    def energy(self, q: FloatArray, v: FloatArray, M: FloatArray | None = None) -> float:
        """E_u [J] = ½ v_uᵀ M_uu v_u + U(q) − U(q_a, q_u⁰)  (eq. 3, docs/design.md §2).

        Args:
            M: The mass matrix at q, if already computed (saves a CRBA).
        """
        if M is None:
            M = pin.crba(self.model, self.data, q)
        vu = v[self.su]
        return self.energy_from(0.5 * float(vu.dot(M[self.ix_uu].dot(vu))), q)

    def energy_from(self, kinetic: float, q: np.ndarray, placed: bool = False) -> float:
        """E_u [J] = kinetic + U(q) − U(q_a, q_u⁰) from its kinetic part ½ v_uᵀ M_uu v_u:
        the one place E_u's potential part is computed (the valve's fast paths get the
        kinetic part from the blocks they already have; :meth:`energy_from_separated` is its
        one-pass form where U separates).

        Args:
            placed: ``self.data`` already holds the joint placements at q (as a CRBA in the
                WORLD convention leaves them): U(q) without a kinematics pass.
        """
        m, d = self.model, self.data
        U = pin.computePotentialEnergy(m, d) if placed else pin.computePotentialEnergy(m, d, q)
        return kinetic + U - pin.computePotentialEnergy(m, d, self._rest_scratch(q))

    def energy_from_separated(self, kinetic: float, q: np.ndarray) -> float:
        """:meth:`energy_from` where U separates (:attr:`gravity_separates`; not checked
        here): U(q) − U(q_a, q_u⁰) = U(q_a*, q_u) − U(q_a*, q_u⁰) for one fixed q_a* (the
        neutral one), one potential-energy pass instead of two."""
        m, d = self.model, self.data
        if self._fixed is None:
            qf = self.rest_configuration(pin.neutral(m))
            self._fixed = qf, float(pin.computePotentialEnergy(m, d, qf))
        qf, U_rest = self._fixed
        qf[self.squ] = q[self.squ]
        return kinetic + pin.computePotentialEnergy(m, d, qf) - U_rest

    def gravity_difference(self, q: FloatArray, g: FloatArray | None = None) -> np.ndarray:
        """Δg_a = g_a(q) − g_a(q_a, q_u⁰) (zero when U separates), from g = g(q) if given."""
        m, d = self.model, self.data
        if g is None:
            g = pin.computeGeneralizedGravity(m, d, q)  # a new array (not a view of data)
        ga = np.array(g[self.sa], dtype=float)
        ga -= pin.computeGeneralizedGravity(m, d, self._rest_scratch(q))[self.sa]
        return ga

    def gravity_power(self, q: FloatArray, v: FloatArray, g: FloatArray | None = None) -> float:
        """P_g = v_aᵀ (g_a(q) − g_a(q_a, q_u⁰)) [W]; zero when U separates."""
        return float(np.asarray(v, dtype=float)[self.sa].dot(self.gravity_difference(q, g)))

    def dynamics(self, q: FloatArray, v: FloatArray) -> PartitionedDynamics:
        """Every partitioned quantity at (q, v). Allocates; for analysis, not the hot path."""
        q, v = self.check_state(q, v)
        m, d = self.model, self.data
        M = pin.crba(m, d, q).copy()
        C = pin.computeCoriolisMatrix(m, d, q, v).copy()
        g = pin.computeGeneralizedGravity(m, d, q).copy()
        nle = C @ v + g
        a, u = self.idx_a, self.idx_u
        Pg = self.gravity_power(q, v, g)
        M_ua, C_ua = M[self.ix_ua].copy(), C[self.ix_ua].copy()
        va, vu = v[a], v[u]
        return PartitionedDynamics(
            M_aa=M[self.ix_aa].copy(), M_au=M[self.ix_au].copy(), M_ua=M_ua,
            M_uu=M[self.ix_uu].copy(),
            C_aa=C[self.ix_aa].copy(), C_au=C[self.ix_au].copy(), C_ua=C_ua,
            C_uu=C[self.ix_uu].copy(),
            g_a=g[a].copy(), g_u=g[u].copy(), nle_a=nle[a], nle_u=nle[u],
            energy=self.energy(q, v, M), gravity_power=Pg,
            w=-(M_ua.T @ vu), b=float(-(vu @ C_ua @ va)) + Pg,
        )  # fmt: skip

    def virtual_force(self, q: FloatArray, v: FloatArray, a_a: FloatArray) -> np.ndarray:
        """F_u = −M_ua a_a − C_ua v_a  (eq. 9)."""
        dyn = self.dynamics(q, v)
        a_a = self.check_actuated(a_a, "a_a")
        return -(dyn.M_ua @ a_a) - dyn.C_ua @ np.asarray(v, dtype=float)[self.idx_a]

    def power(self, q: FloatArray, v: FloatArray, a_a: FloatArray) -> float:
        """P_u = dE_u/dt = v_uᵀ F_u + P_g [W] for actuated acceleration a_a."""
        dyn = self.dynamics(q, v)
        return float(dyn.w @ self.check_actuated(a_a, "a_a") + dyn.b)

    def unactuated_acceleration(self, q: FloatArray, v: FloatArray, a_a: FloatArray) -> np.ndarray:
        """a_u = −M_uu⁻¹ (M_ua a_a + nle_u)  (eq. 7)."""
        q, v = self.check_state(q, v)
        a_a = self.check_actuated(a_a, "a_a")
        return self._unactuated_acceleration(q, v, a_a)

    def _unactuated_acceleration(self, q: np.ndarray, v: np.ndarray, a_a: np.ndarray) -> np.ndarray:
        a = np.zeros(self.nv)
        a[self.sa] = a_a
        return self.unactuated_response(q, v, a)[0]

    def acceleration(self, q: FloatArray, v: FloatArray, a_a: FloatArray) -> np.ndarray:
        """The full acceleration [a_a, a_u] (in v order) for actuated acceleration a_a."""
        q, v = self.check_state(q, v)
        a_a = self.check_actuated(a_a, "a_a")
        a = np.zeros(self.nv)
        a[self.sa] = a_a
        a[self.su] = self._unactuated_acceleration(q, v, a_a)
        return a

    def isolating_acceleration(self, q: FloatArray, v: FloatArray) -> np.ndarray:
        """a_iso: the isolating acceleration, M_ua a_iso = −C_ua v_a (F_u = 0).

        With a_a = a_iso the actuated motion does no work on the unactuated subsystem, so
        E_u is conserved (when U separates). See :func:`isolating_solution` for how a
        singular or non-square M_ua is handled.
        """
        dyn = self.dynamics(q, v)
        C_ua_va = dyn.C_ua @ np.asarray(v, dtype=float)[self.idx_a]
        return isolating_solution(dyn.M_ua, C_ua_va, coupling_scale(dyn.M_uu, dyn.M_aa))

    def __repr__(self) -> str:
        return (
            f"UnderactuatedSystem(nq={self.nq}, nv={self.nv}, actuated={list(self.actuated)}, "
            f"unactuated={list(self.unactuated)})"
        )


#: The random configurations at which separability of U is checked are drawn with this seed
#: (the check is deterministic).
SEPARABILITY_SEED = 12345


def _finite_vector(name: str, value: Any, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ShapeError(name, (n,), arr.shape)
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} must be finite, got {value}", name, value)
    return arr
