"""Figures of merit of a run: when each move settles."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .trajectory import Trajectory

#: A move has settled once every actuated coordinate stays within this fraction of the
#: move's travel of its goal.
SETTLE_BAND = 0.02


def settle_times(
    trajectory: Trajectory,
    targets: Sequence[tuple[float, Mapping[str, float]]],
    start: Mapping[str, float],
    band: float = SETTLE_BAND,
) -> list[float]:
    """Per move: the time after the move's start [s] until every actuated coordinate
    named in its target stays within ``band`` of the move's travel of its goal, until the
    next move starts; ``inf`` where it never does.

    Args:
        trajectory: The run.
        targets: ``[(time, {joint: position})]``, as in the scenario.
        start: The actuated positions before the first move, ``{joint: position}``.
    """
    tr = trajectory
    out = []
    prev = dict(start)
    switch = [t for t, _ in targets] + [tr.t[-1] + tr.dt]
    for i, (t0, goal) in enumerate(targets):
        k0, k1 = int(round(t0 / tr.dt)), min(int(round(switch[i + 1] / tr.dt)), len(tr.t))
        last_out = t0
        for j, g in goal.items():
            travel = abs(g - prev[j])
            if travel == 0:
                continue
            x = tr.coordinate(j)[k0:k1]
            bad = np.nonzero(np.abs(x - g) > band * travel)[0]
            if bad.size:
                last_out = max(last_out, tr.t[k0 + bad[-1]] + tr.dt)
        out.append(last_out - t0 if last_out < tr.t[min(k1, len(tr.t) - 1)] else float("inf"))
        prev.update(goal)
    return out


def move_settle_times(
    trajectory: Trajectory, targets: Sequence[tuple[float, Mapping[str, float | list[float]]]]
) -> list[float]:
    """:func:`settle_times` of a scenario's moves, from the run's first sample, on the
    actuated one-coordinate joints that the targets name."""
    tr = trajectory
    q0 = tr.q[0]
    start = {n: float(q0[tr.q_names.index(n)]) for n in tr.actuated if n in tr.q_names}
    moves = [(t, {j: float(x) for j, x in goal.items() if j in start}) for t, goal in targets]  # type: ignore[arg-type]
    return settle_times(tr, moves, start)
