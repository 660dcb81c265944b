"""The isolating acceleration a_iso (M_ua a_iso = −C_ua v_a, so F_u = 0: the actuated
motion does no work on the unactuated subsystem), damped so that it stays bounded where
M_ua is singular or not square (docs/design.md §4)."""

from __future__ import annotations

import numpy as np

from .linalg import negated_solver, solve

#: Damping of the isolating acceleration, relative to the largest coupling the inertia
#: allows (see isolating_solution).
ISOLATION_DAMPING = 1e-3


_NEGATED_SOLVERS = {1: negated_solver(1), 2: negated_solver(2)}  # −A⁻¹ r for the SPD A below


def coupling_scale(M_uu: np.ndarray, M_aa: np.ndarray) -> float:
    """tr(M_uu) tr(M_aa): it bounds |M_ua|_F² (|M_ij|² ≤ M_ii M_jj for an SPD M), the
    scale of a full coupling (see :func:`isolating_solution`)."""
    return float(np.trace(M_uu)) * float(np.trace(M_aa))


def isolating_solution(M_ua: np.ndarray, C_ua_va: np.ndarray, coupling2: float) -> np.ndarray:
    """Damped least squares for M_ua a = −C_ua v_a:

        a_iso = argmin |M_ua a + C_ua v_a|² + λ² |a|²,   λ² = ISOLATION_DAMPING² · coupling2

    ``coupling2`` = tr(M_uu) tr(M_aa) bounds |M_ua|_F² (|M_ij|² ≤ M_ii M_jj for an SPD
    M): the scale of a full coupling. It is the exact isolating acceleration where M_ua is
    well conditioned on that scale, the minimum-norm compromise where M_ua is not square,
    and stays bounded (|a_iso| ≤ |C_ua v_a| / 2λ) where M_ua is singular, as on the crane
    with the payload above the slew axis, or vanishes while C_ua v_a does not, as on a
    chain whose unactuated joint the actuated one drives only centrifugally: there,
    isolating exactly would take an unbounded acceleration (damping relative to |M_ua|_F
    itself gives no bound there).
    """
    n_u, n = M_ua.shape
    lam2 = ISOLATION_DAMPING**2 * coupling2
    if not lam2 > 0.0:
        return np.zeros(n)
    if n <= n_u:
        A = M_ua.T.dot(M_ua)
        A[np.diag_indices(n)] += lam2
        return (
            _NEGATED_SOLVERS[n](A, M_ua.T.dot(C_ua_va))
            if n <= 2
            else -solve(A, M_ua.T.dot(C_ua_va))
        )
    # the same solution from the smaller system: (AᵀA + λ²I)⁻¹ Aᵀ = Aᵀ (AAᵀ + λ²I)⁻¹
    B = M_ua.dot(M_ua.T)
    B[np.diag_indices(n_u)] += lam2
    return -(M_ua.T.dot(solve(B, C_ua_va)))
