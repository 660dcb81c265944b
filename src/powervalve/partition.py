"""Splitting a model's moving joints into actuated and unactuated ones, and the index sets
of each (from ``idx_v``/``nv`` for velocities, never ``idx_q``)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from .exceptions import FixedJointError, PartitionError, UnknownJointError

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
