"""Splitting a model's moving joints into actuated and unactuated ones, the index sets of
each (from ``idx_v``/``nv`` for velocities, never ``idx_q``), and the check that the
unactuated part has mass (M_uu positive definite)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..exceptions import FixedJointError, PartitionError, SingularInertiaError, UnknownJointError
from .joint_values import random_configuration

if TYPE_CHECKING:
    from .system import UnderactuatedSystem

#: Index into a v-vector: a slice when the joints are contiguous (a view), else an array.
Index = slice | np.ndarray


def moving_joints(model: pin.Model) -> list[str]:
    """Every joint with at least one degree of freedom, in model order."""
    return [model.names[j] for j in range(1, model.njoints) if model.joints[j].nv > 0]


def split_joints(
    model: pin.Model, unactuated: Sequence[str] | str
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(actuated, unactuated), each in model order.

    Raises:
        UnknownJointError: A name is not a joint of the model (the message lists them).
        FixedJointError: A name is a fixed joint.
        PartitionError: A name twice, no joint, or every joint unactuated.
    """
    moving = moving_joints(model)
    names = [unactuated] if isinstance(unactuated, str) else list(unactuated)
    for name in names:
        if not isinstance(name, str) or not model.existJointName(name):
            if isinstance(name, str) and model.existFrame(name):
                frame = model.frames[model.getFrameId(name)]
                if frame.type == pin.FrameType.FIXED_JOINT:
                    raise FixedJointError(name, moving)
            raise UnknownJointError(str(name), moving, "unactuated")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise PartitionError(f"joint(s) named twice in unactuated: {', '.join(dup)}")
    if not names:
        raise PartitionError("no joint is unactuated; name at least one of: " + ", ".join(moving))
    if set(names) >= set(moving):
        raise PartitionError(
            "every joint is unactuated, so nothing can be planned; leave at least one "
            "of these actuated: " + ", ".join(moving)
        )
    wanted = set(names)
    return tuple(n for n in moving if n not in wanted), tuple(n for n in moving if n in wanted)


def velocity_indices(model: pin.Model, joints: Iterable[str]) -> np.ndarray:
    out: list[int] = []
    for n in joints:
        j = model.joints[model.getJointId(n)]
        out.extend(range(j.idx_v, j.idx_v + j.nv))
    return np.asarray(out, dtype=np.intp)


def configuration_indices(model: pin.Model, joints: Iterable[str]) -> np.ndarray:
    out: list[int] = []
    for n in joints:
        j = model.joints[model.getJointId(n)]
        out.extend(range(j.idx_q, j.idx_q + j.nq))
    return np.asarray(out, dtype=np.intp)


def as_index(idx: np.ndarray) -> Index:
    """A slice when idx is a contiguous ascending range (so blocks are views)."""
    if idx.size and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


def block_index(rows: np.ndarray, cols: np.ndarray) -> Any:
    """An index for X[rows, cols] as a block: two slices (a view) when both are ranges."""
    r, c = as_index(rows), as_index(cols)
    if isinstance(r, slice) and isinstance(c, slice):
        return (r, c)
    return np.ix_(rows, cols)


def check_unactuated_inertia(system: UnderactuatedSystem, q: np.ndarray) -> None:
    """Raise SingularInertiaError, naming the joints at fault, where M_uu is not positive
    definite at q (a massless subtree, a free-flyer on a massless base)."""
    M = pin.crba(system.model, system.data, q)
    if not np.all(np.isfinite(M)):
        raise SingularInertiaError(system.unactuated, float("nan"))
    Muu = M[system.ix_uu]
    Muu = 0.5 * (Muu + Muu.T)
    eig, vec = np.linalg.eigh(Muu)
    scale = max(float(np.max(np.abs(np.diag(M)))), 1e-300)
    if eig[0] <= 1e-12 * scale:
        weak = np.abs(vec[:, 0]) > 1e-3
        bad: list[str] = []
        offset = 0
        for name in system.unactuated:
            nv = system.model.joints[system.model.getJointId(name)].nv
            if np.any(weak[offset : offset + nv]):
                bad.append(name)
            offset += nv
        raise SingularInertiaError(bad or system.unactuated, float(eig[0]))


#: The random configurations at which separability of U is checked are drawn with this seed
#: (the check is deterministic).
SEPARABILITY_SEED = 12345


def potential_separates(system: UnderactuatedSystem, samples: int = 6) -> bool:
    """True when g_a does not depend on q_u (U = U_a(q_a) + U_u(q_u)): checked at random
    configurations, to 1e-12 of the gravity scale."""
    m, d = system.model, system.data
    rng = np.random.default_rng(SEPARABILITY_SEED)
    for _ in range(samples):
        q = random_configuration(m, rng, np.pi)
        g = pin.computeGeneralizedGravity(m, d, q)
        scale = 1e-12 * max(1.0, float(np.max(np.abs(g[system.sa]), initial=0.0)))
        if np.max(np.abs(system.gravity_difference(q, g)), initial=0.0) > scale:
            return False
    return True
