"""Where a solve starts: a quintic from the measured state to the goal at rest, or an
earlier plan's accelerations stretched in time."""

from __future__ import annotations

import numpy as np


def quintic(delta: np.ndarray, v0: np.ndarray, nodes: int, node_dt: float,
            limit: np.ndarray | None) -> list[np.ndarray]:  # fmt: skip
    """The accelerations at the nodes' midpoints of a quintic from velocity ``v0`` over the
    travel ``delta`` (actuated coordinates) to rest, with zero acceleration at both ends,
    clipped to ``limit``."""
    T = nodes * node_dt
    v0 = v0 * T
    # q(τ) = v0 τ + c3 τ³ + c4 τ⁴ + c5 τ⁵ with q(1) = Δ, q'(1) = q''(1) = 0, q''(0) = 0
    A = np.array([[1.0, 1.0, 1.0], [3.0, 4.0, 5.0], [6.0, 12.0, 20.0]])
    c = np.linalg.solve(A, np.vstack([delta - v0, -v0, np.zeros_like(v0)]))
    tau = (np.arange(nodes) + 0.5) / nodes
    acc = (
        6.0 * np.outer(tau, c[0]) + 12.0 * np.outer(tau**2, c[1]) + 20.0 * np.outer(tau**3, c[2])
    ) / T**2
    if limit is not None:
        acc = np.clip(acc, -limit, limit)
    return [a.copy() for a in acc]


def stretched(
    old: np.ndarray, ratio: float, nodes: int, limit: np.ndarray | None
) -> list[np.ndarray]:
    """Accelerations held over len(old) equal intervals, stretched in time to ``nodes``
    nodes: ``ratio`` is the old duration over the new one (the accelerations scale by its
    square, so that the same path is travelled), clipped to ``limit``."""
    n_old = old.shape[0]
    src = (np.arange(nodes) + 0.5) * (n_old / nodes) - 0.5
    out = np.stack(
        [np.interp(src, np.arange(n_old), old[:, j]) for j in range(old.shape[1])], axis=1
    )
    out *= ratio**2
    if limit is not None:
        out = np.clip(out, -limit, limit)
    return [a.copy() for a in out]
