"""Which model of an uncertainty box explains a measured motion best (what the motion makes
observable, such as a rope length from the swing's frequency).

Over a sample of dt with the actuated acceleration held, the measured velocities give
a_a = Δv_a / dt exactly and the mean unactuated acceleration Δv_u / dt; a candidate model
predicts the latter by eq. (7) at the sample's midpoint (to O(dt²)). Both are averaged over
windows of WINDOW samples, which divides what velocity noise does to them. :func:`identify` picks
the point of the box whose predictions miss the measurements least, in the least-squares
sense, one range at a time (a grid, then a golden-section search about its best point).
A range the motion does not observe (the payload's mass under prescribed accelerations
scales M_ua, M_uu and g_u alike, so eq. (7) does not see it) leaves the residual flat:
that range takes the end at which the recorded motion carries more energy (the worst case,
so that a plan on the identified model keeps the bound for every value the motion cannot
tell apart), and keeps its prior value where the record is at rest.

:func:`identification` also gives the box of values the record cannot tell from the point:
along each observed range, the interval about the fit where the residual stays within a
likelihood ratio of its least (r ≤ r* (1 + Z² / (n − 1)), n the residual's components: the
misfit r* / n estimates the noise's variance), at least the search's own resolution; an
unobserved range keeps its whole range. A plan on the point, checked on that box, ends near
rest on every model the record cannot rule out (:class:`powervalve.PlannedReference` with
``identify``). The interval is taken range by range, the others at the fit: where two
ranges enter the motion together, it spans motions, not parameters.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .held_dynamics import HeldDynamics
from .system import UnderactuatedSystem
from .uncertainty import ParameterBox, Parameters, perturbed_system

#: Samples per window over which the measured and the predicted accelerations are averaged.
WINDOW = 10
#: Grid points per range before the golden-section refinement about the best one.
GRID = 7
#: Golden-section steps about the grid's best point (each shrinks the bracket by 0.618).
REFINE = 8
#: A range whose residual varies by less than this fraction over the grid is not observed
#: by the motion: it keeps the box's centre.
FLAT = 1e-6
#: The likelihood ratio's width in standard deviations (3: about 99.7 % of a Gaussian fit).
Z = 3.0
#: The search's resolution along a range (its last golden-section bracket, a fraction of
#: the range): an observed range's interval reaches at least this far each side of the fit.
RESOLUTION = (1.0 / (GRID - 1)) * ((math.sqrt(5.0) - 1.0) / 2.0) ** REFINE
#: Bisection steps to each end of an observed range's interval.
INTERVAL_STEPS = 8
#: A record whose measured accelerations (actuated and unactuated, per window) all stay
#: below this [m/s² or rad/s²] is at rest: it observes nothing (round-off alone).
REST_ACCELERATION = 1e-7


class MotionRecord:
    """The last ``samples`` measured states, one per valve sample of ``dt``."""

    def __init__(self, dt: float, samples: int) -> None:
        self.dt = float(dt)
        self.states: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=int(samples) + 1)

    def add(self, q: np.ndarray, v: np.ndarray) -> None:
        self.states.append((np.array(q, dtype=float), np.array(v, dtype=float)))


@dataclass(frozen=True)
class Identification:
    """What a record identifies: the best ``point`` of the box, and the ``box`` of values it
    cannot tell from the point (see the module)."""

    point: Parameters
    box: ParameterBox


def prediction_residual(system: UnderactuatedSystem, record: MotionRecord) -> float:
    """Σ over windows of WINDOW samples of |Δv_u / (WINDOW dt) − the mean of a_u over the
    window|², a_u by eq. (7) at each sample's midpoint under its measured a_a = Δv_a / dt
    [(m/s² or rad/s²)²]. Over a window, noise in the measured velocities enters the measured
    mean as noise / (WINDOW dt) instead of noise / dt."""
    held, m, dt = HeldDynamics(system), system.model, record.dt
    sa, su = system.sa, system.su
    states = list(record.states)
    total = 0.0
    for k in range(0, len(states) - WINDOW, WINDOW):
        predicted = np.zeros(system.n_u)
        for (q0, v0), (q1, v1) in zip(states[k : k + WINDOW], states[k + 1 : k + WINDOW + 1],
                                      strict=True):  # fmt: skip
            held.hold((v1[sa] - v0[sa]) / dt)
            mid = pin.interpolate(m, q0, q1, 0.5)
            predicted += held.acceleration(mid, 0.5 * (v0 + v1))[su]
        measured = (states[k + WINDOW][1][su] - states[k][1][su]) / (WINDOW * dt)
        e = measured - predicted / WINDOW
        total += float(e.dot(e))
    return total


def at_rest(record: MotionRecord) -> bool:
    """Whether every window's measured mean acceleration, actuated and unactuated, is below
    REST_ACCELERATION (the record observes nothing)."""
    states, n = list(record.states), WINDOW * record.dt
    return all(float(np.max(np.abs(states[k + WINDOW][1] - states[k][1]))) / n < REST_ACCELERATION
               for k in range(0, len(states) - WINDOW, WINDOW))  # fmt: skip


def identify(
    system: UnderactuatedSystem, box: ParameterBox, record: MotionRecord,
    prior: Parameters | None = None,
) -> Parameters:  # fmt: skip
    """The box point whose eq. (7) best predicts the recorded motion (see the module);
    ``prior``: where to start, and what a record at rest keeps (default: the centre)."""
    return identification(system, box, record, prior).point


def identification(
    system: UnderactuatedSystem, box: ParameterBox, record: MotionRecord,
    prior: Parameters | None = None, prior_box: ParameterBox | None = None,
) -> Identification:  # fmt: skip
    """The best point of the box and the box of values the record cannot tell from it (see
    the module); ``prior`` (default: the centre) and ``prior_box`` (default: ``box``): what a
    record at rest keeps."""
    fractions = np.full(len(box.names), 0.5) if prior is None else _fractions(box, prior)
    if len(record.states) <= WINDOW or at_rest(record):
        return Identification(box.at(fractions), box if prior_box is None else prior_box)

    def residual(f: np.ndarray) -> float:
        return prediction_residual(perturbed_system(system, box.at(f)), record)

    flat: list[int] = []
    for i in range(fractions.size):

        def along(x: float, i: int = i) -> float:
            f = fractions.copy()
            f[i] = x
            return residual(f)

        x = _minimise(along)
        if x is None:
            flat.append(i)
        else:
            fractions[i] = x
    for i in flat:  # the end of the range where the recorded motion carries more energy
        ends = []
        for x in (0.0, 1.0):
            f = fractions.copy()
            f[i] = x
            s = perturbed_system(system, box.at(f))
            ends.append(sum(s.energy(q, v) for q, v in record.states))
        if ends[0] != ends[1]:
            fractions[i] = 0.0 if ends[0] > ends[1] else 1.0
    return Identification(box.at(fractions), _interval_box(box, fractions, flat, residual,
                                                           len(record.states), system.n_u))  # fmt: skip


def _interval_box(box: ParameterBox, fractions: np.ndarray, flat: list[int],
                  residual: Callable[[np.ndarray], float], samples: int, n_u: int) -> ParameterBox:  # fmt: skip
    """Along each observed range, the interval about ``fractions`` where the residual is
    within the likelihood ratio of its value there (at least RESOLUTION); flat ranges whole."""
    best = residual(fractions)
    windows = max((samples - 1) // WINDOW, 1)
    limit = best * (1.0 + Z * Z / max(windows * n_u - 1, 1))
    ranges: dict[str, dict[str, tuple[float, float]]] = {}
    for i, (link, p) in enumerate(box.names):
        lo, hi = box.ranges[link][p]
        if i in flat:
            ranges.setdefault(link, {})[p] = (lo, hi)
            continue
        x = fractions[i]
        ends = [_reach(residual, fractions, i, side, limit) for side in (-1.0, 1.0)]
        a = max(0.0, min(ends[0], x - RESOLUTION))
        b = min(1.0, max(ends[1], x + RESOLUTION))
        ranges.setdefault(link, {})[p] = (float(lo + a * (hi - lo)), float(lo + b * (hi - lo)))
    return ParameterBox(ranges)


def _reach(residual: Callable[[np.ndarray], float], fractions: np.ndarray, i: int, side: float,
           limit: float) -> float:  # fmt: skip
    """How far from fractions[i] toward ``side`` the residual stays within ``limit`` (to the
    range's end), by bisection."""
    f = fractions.copy()
    inside, end = float(fractions[i]), 1.0 if side > 0 else 0.0
    f[i] = end
    if residual(f) <= limit:
        return end
    outside = end
    for _ in range(INTERVAL_STEPS):
        f[i] = 0.5 * (inside + outside)
        if residual(f) <= limit:
            inside = f[i]
        else:
            outside = f[i]
    return outside


def _fractions(box: ParameterBox, point: Parameters) -> np.ndarray:
    """Where ``point`` lies along each of the box's ranges, in [0, 1]."""
    out = []
    for link, p in box.names:
        lo, hi = box.ranges[link][p]
        out.append(0.5 if hi == lo else (point[link][p] - lo) / (hi - lo))
    return np.clip(np.array(out, dtype=float), 0.0, 1.0)


def _minimise(f: Callable[[float], float]) -> float | None:
    """The minimiser of f on [0, 1]: the best of GRID points, refined by golden section in
    the bracket about it; None where f is flat on the grid."""
    xs = np.linspace(0.0, 1.0, GRID)
    ys = np.array([f(x) for x in xs])
    if not np.all(np.isfinite(ys)) or ys.max() - ys.min() <= FLAT * max(ys.max(), 1e-300):
        return None
    k = int(np.argmin(ys))
    lo, hi = xs[max(k - 1, 0)], xs[min(k + 1, GRID - 1)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = f(c), f(d)
    for _ in range(REFINE):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = f(c)
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = f(d)
    best = min((ys[k], xs[k]), (fc, c), (fd, d))
    return float(best[1])
