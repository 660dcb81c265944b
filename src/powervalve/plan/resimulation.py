"""The plan on the fine grid: the planner's acceptance test.

A plan's accelerations, held per valve sample, are run on the same fine grid as the
simulator's (:class:`powervalve.model.integrate.FineGrid`: RK4 substeps, E_u after each),
and the plan is only called feasible when that run keeps E_u ≤ E_umax and ends at the
target at rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.integrate import FineGrid, fine_grid_peak
from ..model.system import UnderactuatedSystem


@dataclass(frozen=True, repr=False)
class FineGridRun:
    """Held accelerations run on the fine grid. K samples, K + 1 states.

    Attributes:
        t: Sample times [s], (K+1,).
        q, v: States at the samples, (K+1, nq), (K+1, nv).
        a: Full accelerations at each sample's start (a_a held, a_u from eq. 7), (K, nv).
        energy: E_u at the samples [J], (K+1,).
        energy_peak: The largest E_u on the fine grid within each sample [J], (K,).
        energy_limit: E_umax [J].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    energy: np.ndarray
    energy_peak: np.ndarray
    energy_limit: float

    def __repr__(self) -> str:
        return (
            f"FineGridRun({self.a.shape[0]} samples, peak E_u {self.peak_energy:.4g} J = "
            f"{self.peak_ratio:.4f} x E_umax)"
        )

    @property
    def peak_energy(self) -> float:
        """The largest E_u on the fine grid over the whole run [J]."""
        return fine_grid_peak(self.energy, self.energy_peak)

    @property
    def peak_ratio(self) -> float:
        """peak_energy / energy_limit."""
        return self.peak_energy / self.energy_limit


def resimulate(
    system: UnderactuatedSystem, q0: np.ndarray, v0: np.ndarray, accelerations: np.ndarray,
    dt: float, substeps: int, energy_limit: float,
) -> FineGridRun | None:  # fmt: skip
    """Run ``accelerations`` (K, n_a), each held for one sample of dt [s], from (q0, v0);
    None where the motion diverges (a non-finite state)."""
    K = accelerations.shape[0]
    grid = FineGrid(system, substeps)
    Q, V = np.empty((K + 1, system.nq)), np.empty((K + 1, system.nv))
    A, E, peak = np.empty((K, system.nv)), np.empty(K + 1), np.empty(K)
    q, v = q0.copy(), v0.copy()
    Q[0], V[0], E[0] = q, v, system.energy(q, v)
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(K):
            q, v, A[k], e_peak, e = grid.sample(q, v, accelerations[k], dt)
            if not math.isfinite(q.dot(q) + v.dot(v)):
                return None
            Q[k + 1], V[k + 1], E[k + 1] = q, v, e
            peak[k] = max(e_peak, e, E[k])
    return FineGridRun(np.arange(K + 1) * dt, Q, V, A, E, peak, energy_limit)
