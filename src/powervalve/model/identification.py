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
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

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


class MotionRecord:
    """The last ``samples`` measured states, one per valve sample of ``dt``."""

    def __init__(self, dt: float, samples: int) -> None:
        self.dt = float(dt)
        self.states: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=int(samples) + 1)

    def add(self, q: np.ndarray, v: np.ndarray) -> None:
        self.states.append((np.array(q, dtype=float), np.array(v, dtype=float)))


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


def identify(
    system: UnderactuatedSystem, box: ParameterBox, record: MotionRecord,
    prior: Parameters | None = None,
) -> Parameters:  # fmt: skip
    """The box point whose eq. (7) best predicts the recorded motion (see the module);
    ``prior``: where to start, and what a record at rest keeps (default: the centre)."""
    fractions = np.full(len(box.names), 0.5) if prior is None else _fractions(box, prior)

    def residual(f: np.ndarray) -> float:
        return prediction_residual(perturbed_system(system, box.at(f)), record)

    flat = []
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
    return box.at(fractions)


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
