"""The planner's inputs, checked: limits, periods, targets within the joints' limits."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError, PlanError
from ..references import actuated_vector
from ..system import UnderactuatedSystem

#: A limit: one number for every actuated coordinate, ``{joint: value}``, or an array of n_a.
Limit = float | Mapping[str, float] | Sequence[float] | np.ndarray


def check_within_limits(system: UnderactuatedSystem, q: np.ndarray) -> None:
    """The target's actuated coordinates within the model's (the URDF's) position limits,
    where those are finite; continuous joints have none."""
    m = system.model
    for name in system.actuated:
        j = m.joints[m.getJointId(name)]
        sl = slice(j.idx_q, j.idx_q + j.nq)
        lo, hi, x = m.lowerPositionLimit[sl], m.upperPositionLimit[sl], q[sl]
        if j.nq != j.nv:  # (cos, sin) and quaternions: no position limits
            continue
        bad = (np.isfinite(lo) & (x < lo - 1e-12)) | (np.isfinite(hi) & (x > hi + 1e-12))
        if np.any(bad):
            raise PlanError(
                f"the target {name} = {', '.join(f'{v:g}' for v in x)} lies outside the joint's limits "
                f"[{', '.join(f'{v:g}' for v in lo)}, {', '.join(f'{v:g}' for v in hi)}]"
            )


def fastest_period(system: UnderactuatedSystem, q: np.ndarray) -> float:
    """2π / the largest swing frequency at q with the actuated joints held:
    eig(M_uu⁻¹ ∂g_u/∂q_u); infinite where gravity does not hold the unactuated joints."""
    m, d = system.model, system.data
    M = pin.crba(m, d, q)[system.ix_uu]
    K = pin.computeGeneralizedGravityDerivatives(m, d, q)[system.ix_uu]
    w2 = np.linalg.eigvals(np.linalg.solve(M, K)).real
    top = float(np.max(w2, initial=0.0))
    return 2.0 * math.pi / math.sqrt(top) if top > 0.0 else math.inf


def checked_limit(
    system: UnderactuatedSystem, value: Limit | None, name: str, unit: str
) -> np.ndarray | None:
    if value is None:
        return None
    if isinstance(value, (np.ndarray, list, tuple)):  # one per actuated velocity coordinate
        out = np.asarray(value, dtype=float)
        if out.shape != (system.n_a,):
            from ..exceptions import ShapeError

            raise ShapeError(name, (system.n_a,), out.shape)
        if not np.all(np.isfinite(out)):
            raise ConfigurationError(f"{name} must be finite [{unit}], got {value!r}", name, value)
    else:
        out = actuated_vector(system, value, name, positive=True)  # type: ignore[arg-type]
    if not np.all(out > 0.0):
        raise ConfigurationError(f"{name} must be positive [{unit}], got {value!r}", name, value)
    return out
