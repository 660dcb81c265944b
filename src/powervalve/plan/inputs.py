"""The planner's inputs, checked: limits, periods, targets within the joints' limits."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..exceptions import PlanError
from ..model.limits import Limit, checked_limit
from ..model.system import UnderactuatedSystem

__all__ = ["Limit", "check_within_limits", "checked_limit", "fastest_period", "slowest_period",
           "swing_periods"]  # fmt: skip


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


def swing_periods(system: UnderactuatedSystem, q: np.ndarray) -> np.ndarray:
    """2π / the swing frequencies at q with the actuated joints held, ascending periods:
    eig(M_uu⁻¹ ∂g_u/∂q_u); the modes that gravity does not hold are left out."""
    m, d = system.model, system.data
    M = pin.crba(m, d, q)[system.ix_uu]
    K = pin.computeGeneralizedGravityDerivatives(m, d, q)[system.ix_uu]
    w2 = np.linalg.eigvals(np.linalg.solve(M, K)).real
    return np.sort(2.0 * math.pi / np.sqrt(w2[w2 > 0.0]))


def fastest_period(system: UnderactuatedSystem, q: np.ndarray) -> float:
    """The shortest of :func:`swing_periods`; infinite where gravity holds no unactuated
    joint."""
    periods = swing_periods(system, q)
    return float(periods[0]) if periods.size else math.inf


def slowest_period(system: UnderactuatedSystem, q: np.ndarray) -> float:
    """The longest of :func:`swing_periods`; infinite where gravity holds no unactuated
    joint."""
    periods = swing_periods(system, q)
    return float(periods[-1]) if periods.size else math.inf
