"""The one regula falsi of the default valve: along a segment a(s) = a_0 + s (a_1 − a_0),
s ∈ [0, 1], where g(0) is accepted and g(1) is not, find the largest accepted s that the
iteration reaches. The segment search and the blend toward the brake both use it."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def regula_falsi(
    evaluate: Callable[[float], tuple[float, Any]],
    g_lo: float,
    g_hi: float,
    *,
    aim: float,
    accept: float,
    done: Callable[[float], bool],
    iterations: int,
    inside: float | None = None,
    illinois: bool = False,
) -> tuple[float, Any]:
    """Regula falsi toward g(s) = ``aim``; a point is accepted where g ≤ ``accept``.

    Args:
        evaluate: s ↦ (g(s), payload).
        g_lo: g(0), accepted.
        g_hi: g(1), not accepted.
        aim: The value the secant aims at.
        accept: Points with g ≤ this are accepted (the low end moves there).
        done: Stop at an accepted g for which this is true.
        iterations: At most this many evaluations.
        inside: Step only this fraction of the way to the secant's estimate (a hair inside,
            so that the accepted side is reached), and stop where that makes no progress.
        illinois: Where the same end is kept twice, halve the other end's g (the Illinois
            variant: a bending g(s) does not creep in from one side).

    Returns:
        (s, payload) of the last accepted point; (0, None) when no evaluated point was.
    """
    s_lo, s_hi = 0.0, 1.0
    best: Any = None
    side = 0  # +1: the last point replaced the low end, −1: the high end (0: none yet)
    for _ in range(iterations):
        s = s_lo + (s_hi - s_lo) * max(aim - g_lo, 0.0) / (g_hi - g_lo)
        if inside is not None:
            s = s_lo + inside * (s - s_lo)
            if s <= s_lo:
                break
        g, payload = evaluate(s)
        if g <= accept:
            s_lo, g_lo, best = s, g, payload
            if done(g):
                break
            if illinois and side == 1:
                g_hi *= 0.5
            side = 1
        else:
            s_hi, g_hi = s, g
            if illinois and side == -1:
                g_lo *= 0.5
            side = -1
    return s_lo, best
