"""What a valve step gives: :class:`ValveOutput` and its :class:`ValveStatus`
(docs/design.md §6). Trajectory code imports this, not the algorithms."""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

import numpy as np


class ValveStatus(enum.IntEnum):
    """What the valve could do at a step."""

    OK = 0
    """The bound is expected to hold over the coming sample."""
    RECOVERING = 1
    """E_u started above E_umax; the valve holds E_u from rising while it comes down."""
    CANNOT_HOLD = 2
    """No admissible acceleration keeps E_u within the bound over this sample (or, with the
    braking lookahead, over the brake to rest that would follow it); the valve applied the
    one with the lowest predicted energy."""
    SINGULAR_COUPLING = 3
    """Mode "paper": M_ua is singular here, so eq. (10) used the least-squares inverse."""
    UNBOUNDED_BETA = 4
    """Mode "paper": eq. (10)'s beta left [0, 1], where the paper's argument no longer holds
    (E_u above the limit, or P_u < 0 below P_umax); where P_u → 0 made it unbounded, it was
    clipped to ±1e6."""
    UNRESOLVED = 5
    """Mode "predictive": the motion is too fast for the sampling period (the Taylor and Heun
    predictions of the sample disagree by more than 1 % of E_umax), so the one-sample
    prediction cannot be trusted and the bound may not hold."""
    AT_FOLD = 6
    """Mode "predictive", E_u about a moving equilibrium: the valve stopped the actuated
    joints short of a fold of that equilibrium, past which E_u, measured from the next
    well, would exceed E_umax (:mod:`powervalve.valve.fold`). The bound holds; the
    reference is held back."""

    @property
    def reason(self) -> str:
        return _REASONS[self]


_REASONS = {
    ValveStatus.OK: "",
    ValveStatus.RECOVERING: "E_u is above E_umax; bringing it down",
    ValveStatus.CANNOT_HOLD: "no admissible acceleration keeps E_u within E_umax over this sample",
    ValveStatus.SINGULAR_COUPLING: "M_ua is singular; eq. (10) used its least-squares inverse",
    ValveStatus.UNBOUNDED_BETA: "eq. (10)'s beta left [0, 1] (clipped to +-1e6 where P_u -> 0)",
    ValveStatus.UNRESOLVED: "the motion is too fast for the sampling period; the one-sample prediction is unreliable",
    ValveStatus.AT_FOLD: "stopped short of a fold of the moving equilibrium, past which E_u would exceed E_umax",
}


class ValveOutput(NamedTuple):
    """The result of one valve step (an immutable, typed NamedTuple: cheap to build).

    Attributes:
        acceleration: Planned actuated acceleration a_a* (order of ``system.actuated``)
            [m/s² or rad/s²].
        beta: The valve's β. Mode "paper": eq. (10). Mode "predictive": the position on the
            path reference (1) → isolating (0) → extracting (−1); −2 is the braking
            lookahead's brake, and values between −2 and the one-sample β blend toward it.
        power: P_u = dE_u/dt after the valve, at the sample [W].
        power_limit: P_umax = (E_umax − E_u(k)) / T_s, eq. (11) [W].
        energy: E_u(k) at the sample [J].
        active: The valve changed the reference.
        reference_power: P_u the reference would have given [W].
        status: Whether the bound could be held; see :class:`ValveStatus`.
        predicted_peak: Mode "predictive": the predicted largest E_u over the coming sample
            [J] (far below the limit, a cheaper upper bound of it); NaN for other modes.
    """

    acceleration: np.ndarray
    beta: float
    power: float
    power_limit: float
    energy: float
    active: bool
    reference_power: float
    status: ValveStatus = ValveStatus.OK
    predicted_peak: float = math.nan

    @property
    def holds(self) -> bool:
        """True unless the valve reported that it could not hold the bound, or could not
        predict whether it holds (CANNOT_HOLD, UNRESOLVED)."""
        return (
            self.status is not ValveStatus.CANNOT_HOLD and self.status is not ValveStatus.UNRESOLVED
        )

    @property
    def reason(self) -> str:
        """Why the bound may not hold at this step (empty when it holds)."""
        return self.status.reason
