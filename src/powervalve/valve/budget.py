"""Bounded work per active step of the braking guard (docs/design.md §5).

Every check that accepts an acceleration certifies, on the model, the rollout "this
sample, then the brake at radius r until v_a = 0": a :class:`Certificate`. At the next
sample the brake at r is the tail of that rollout (the brake is one constant deceleration
along −v_a over whole samples), so applying it needs no new rollout. The budget spends its
rollouts on the blend a_b + s (a − a_b) between the brake and the one-sample choice that the
last steps point to (a regula falsi spread over the samples), and falls back to the tail
where they all fail. A tail applied without a check is *stale*: the next step re-certifies
(the rollout the guard predicted from is one sample older than the state); where that step's
rollouts fail too, the full search runs whatever it costs, as it does where no certificate
exists (the first engaged step, or after a skipped check).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Rollouts per step of the braking guard once it holds a certificate (the default of
#: ``PowerValve(..., rollout_budget=)``): one re-certifies the step; None runs the full
#: search every step.
DEFAULT_ROLLOUT_BUDGET = 2
#: With a budget of two or more, a step tries the one-sample choice itself first, as the
#: full search does, but after it failed only every CHOICE_RETRY-th step (the blend the
#: slope points to first in between): where it keeps failing (tiago_dual's moves) a step
#: then costs one rollout, and where it holds again (the end of a move) the valve returns
#: to it within CHOICE_RETRY samples.
CHOICE_RETRY = 4


class Certificate(NamedTuple):
    """What the last accepted check certified, and where the next step starts its search."""

    radius: float
    """The brake's radius after the certified sample: the tail's [rad/s², m/s²]."""
    s: float
    """The blend the rollout certified (1: the one-sample choice itself)."""
    G: float
    """The certified rollout's peak E_u [J]."""
    next_s: float
    """The blend the next step tries first."""
    slope: float = 0.0
    """dG/ds, the rollout's peak along the blend, as last measured [J] (0: unknown)."""
    stale: bool = False
    """The tail was applied since, without a check."""
    drift: float = 0.0
    """How far the last step's peak at its first blend came above what this certificate's
    slope predicted for it [J] (≥ 0): the next blend aims that much lower."""
    misses: int = 0
    """Steps in a row at which the one-sample choice itself did not hold (tried or not): a
    step tries it first where this is a multiple of CHOICE_RETRY."""


class Backup(NamedTuple):
    """A backup the braking guard rolled out: the first sample's acceleration, the brake's
    radius after it, the rollout's peak and E_u after the first sample."""

    a: np.ndarray
    radius: float
    G: float
    first: float


def secant(s0: float, G0: float, s1: float, G1: float, slope: float) -> float:
    """dG/ds through two tried blends, or ``slope`` where they do not give a positive one."""
    if s1 == s0:
        return slope
    new = (G1 - G0) / (s1 - s0)
    return new if new > 0.0 else slope


def next_blend(s: float, G: float, slope: float, aim: float, accepted: bool) -> float:
    """The blend to try next, from the one just tried (s, its peak G): along the measured
    slope toward ``aim`` (the rollout's peak is nearly affine in s, since s moves only the
    first sample, and its slope changes slowly from sample to sample), kept in [s, 1] after
    an acceptance and below s after a failure; halfway there where no slope is known."""
    if accepted and s >= 1.0:
        return 1.0
    lo, hi = (s, 1.0) if accepted else (0.0, s)
    guess = s + (aim - G) / slope if slope > 0.0 else 0.5 * (lo + hi)
    guess = min(max(guess, lo), hi)
    return 0.5 * s if not accepted and guess >= s else guess
