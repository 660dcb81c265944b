"""When the braking guard may skip its lookahead (docs/design.md §5): for a few samples
after a check that left headroom, at the rate its peak drifts."""

from __future__ import annotations

import math

from .tuning import RADIUS_DRIFT


class LookaheadGate:
    """When the braking lookahead may be skipped: after a check that left headroom H below
    the target, for as many samples as an eighth of H lasts at the rate its peak drifted
    between the last two checks (at most MAX_SKIP); never while the valve is active, above
    the limit, engaged, or when the brake's radius moved by more than 5 %."""

    MAX_SKIP = 8
    SAFETY = 8.0

    def __init__(self) -> None:
        self.G = math.nan  # the peak of the last check
        self.radius = math.nan
        self.gap = 0  # samples since it
        self.left = 0  # samples that may still be skipped
        self.drift = math.inf  # per-sample change of the peak, last estimate

    def skip(self, radius: float, busy: bool) -> bool:
        self.gap += 1
        if busy or self.left <= 0 or not math.isfinite(radius):
            return False
        if not abs(radius - self.radius) <= RADIUS_DRIFT * self.radius:
            return False
        self.left -= 1
        return True

    def checked(self, G: float, target: float, radius: float, engaged: bool) -> None:
        drift = abs(G - self.G) / self.gap if math.isfinite(self.G) else math.inf
        if self.left == 0 and self.gap == 1:  # consecutive checks: the freshest estimate
            self.drift = drift
        else:  # after skipping: the drift may have grown, never trust less than before
            self.drift = drift = max(drift, self.drift)
        headroom = target - G
        self.left = 0
        if not engaged and drift > 0.0 and headroom > 0.0:
            self.left = int(min(self.MAX_SKIP, headroom / (self.SAFETY * drift)))
        self.G, self.radius, self.gap = G, radius, 0
