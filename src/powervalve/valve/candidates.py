"""The default valve's candidate search (docs/design.md §4): the acceleration nearest the
reference whose one-sample prediction fits under the target, along the segments reference →
isolating → extracting, else by a Gauss-Newton projection within the admissible region."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..model.linalg import norm
from .admissible import Region
from .kernel import Prediction, State
from .regula_falsi import regula_falsi
from .tuning import INSIDE_FRACTION, PROJECTION_MARGIN, PROJECTION_STEP, SPAN_TOLERANCE

#: predict(a_a, P_u(0), dt) -> Prediction, with the step's settings bound.
Predict = Callable[[np.ndarray, float, float], Prediction]

#: What a candidate is: the reference (β = 1), the isolating acceleration (0), the
#: extracting one (−1), or a projection's point.
REFERENCE, ISOLATING, EXTRACTING, PROJECTED = "reference", "isolating", "extracting", "projected"


class Candidate(NamedTuple):
    """A candidate acceleration of the search, with its prediction."""

    f: float
    """Its prediction f [J] (see :class:`~powervalve.valve.kernel.Prediction`)."""
    beta: float
    """Its place on the path reference (1) → isolating (0) → extracting (−1)."""
    a: np.ndarray
    P: float
    """P_u at the sample [W]."""
    peak: float
    kind: str = PROJECTED


def first(c: Candidate) -> float:
    return c.f


def search(predict: Predict, st: State, a_ref: np.ndarray, cands: list[Candidate], region: Region,
            target: float, dt: float) -> Candidate | None:  # fmt: skip
    """The acceleration nearest the reference whose prediction f fits under ``target``.

    ``cands`` holds the reference, the isolating acceleration and, when it exists, the
    extracting one. Tried in order:
    0. the reference itself (above the limit it may already come down fast enough);
    1. the segment isolating → reference (the paper's idea with beta in [0, 1]);
    2. the segment extracting → isolating;
    3. a Gauss-Newton projection of a_ref onto {f ≤ target} within the admissible region.
    Returns None when none fits. A failed projection's points join ``cands``.
    """
    ref, iso = cands[0], cands[1]
    if ref.f <= target:  # above the limit, the reference itself already comes down
        return ref
    if iso.f <= target:
        s_, a, P, pk = _largest_feasible(predict, st.E, iso, ref, target, dt)
        return Candidate(target, s_, a, P, pk)
    if len(cands) > 2 and cands[2].kind == EXTRACTING:
        ext = cands[2]
        if ext.f <= target:
            s_, a, P, pk = _largest_feasible(predict, st.E, ext, iso, target, dt)
            return Candidate(target, -(1.0 - s_), a, P, pk)
    if region.radius > 0.0:
        best = _project(predict, st, a_ref, region, target, dt, min(cands, key=first))
        if best.f <= target:
            return best
        cands.append(best)
    return None


def _largest_feasible(predict: Predict, E0: float, lo: Candidate, hi: Candidate, target: float, dt: float,
                      iterations: int = 4) -> tuple[float, np.ndarray, float, float]:  # fmt: skip
    """Largest s in [0, 1] with f(a_lo + s (a_hi − a_lo)) ≤ target, given f_lo ≤ target
    < f_hi: the regula falsi on the nearly affine f(s) (P_u is affine in a; the rest is
    O(dt²)), Illinois variant, a hair inside. Returns (s, a, P_u, predicted peak), always
    a point that was checked."""
    d = hi.a - lo.a
    dP = hi.P - lo.P
    span = hi.f - lo.f

    def excess(s: float) -> tuple[float, float]:
        f, pk, _ = predict(lo.a + s * d, lo.P + s * dP, dt)
        return f - target, pk

    s, pk = regula_falsi(excess, lo.f - target, hi.f - target, aim=0.0, accept=0.0,
                         done=lambda g: g > -SPAN_TOLERANCE * span, iterations=iterations,
                         inside=INSIDE_FRACTION, illinois=True)  # fmt: skip
    if pk is None:
        pk = max(lo.f, E0)  # predict() gives peak = max(f, E0)
    return s, lo.a + s * d, lo.P + s * dP, pk


def _project(predict: Predict, st: State, a_ref: np.ndarray, region: Region, target: float, dt: float,
             best: Candidate, iterations: int = 4) -> Candidate:  # fmt: skip
    """Gauss-Newton projection of a_ref onto {a : f(a) ≤ target, a in the region}.

    Linearises the prediction f at the current point (finite differences), projects a_ref
    onto that half-space, then onto the ball; repeats. Returns the feasible point nearest
    a_ref that was found, else the point with the lowest f.
    """
    w, b = st.w, st.b
    n = a_ref.size
    a = np.array(best.a, dtype=float)
    f = best.f
    feasible: Candidate | None = None
    h = PROJECTION_STEP * region.radius
    for _ in range(iterations):
        grad = np.empty(n)
        for i in range(n):
            x = a.copy()
            x[i] += h
            grad[i] = (predict(x, float(w.dot(x)) + b, dt).f - f) / h
        gn2 = float(grad.dot(grad))
        if not gn2 > 0.0:
            break
        # project a_ref onto {x : f + grad·(x − a) ≤ target − margin}
        margin = PROJECTION_MARGIN * max(f - target, 0.0)
        viol = f + float(grad.dot(a_ref - a)) - (target - margin)
        x = a_ref - (max(viol, 0.0) / gn2) * grad
        if not region.contains(x):
            # the half-space misses the region's near side: descend as steeply as allowed
            x = region.pull_in(x) if viol <= 0.0 else region.lowest(grad)
        P = float(w.dot(x)) + b
        fx, pk, _ = predict(x, P, dt)
        if fx <= target:
            if feasible is None or norm(x - a_ref) < norm(feasible.a - a_ref):
                feasible = Candidate(fx, -1.0, x, P, pk)
            break
        if fx < best.f:
            best = Candidate(fx, -1.0, x, P, pk)
        a, f = x, fx
    return feasible if feasible is not None else best
