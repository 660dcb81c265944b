"""Small dense solves on the hot path.

``numpy.linalg.solve`` spends about 3 µs in its Python wrapper (argument checks, error
state) on the 2×2 to 6×6 blocks the valve solves, several times the LAPACK call itself.
:func:`solve` calls numpy's LAPACK gufunc directly, and falls back to the public
``numpy.linalg.solve`` (which raises ``LinAlgError``) when the gufunc is missing or its
result is not finite, as for a singular matrix.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

_solve_vector: Any
_solve_matrix: Any
try:  # numpy's own gufuncs, behind numpy.linalg.solve since numpy 1.8
    from numpy.linalg import _umath_linalg as _gufuncs

    _solve_vector = _gufuncs.solve1
    _solve_matrix = _gufuncs.solve
except (ImportError, AttributeError):  # pragma: no cover - other numpy builds
    _solve_vector = _solve_matrix = None


def solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A⁻¹ b for a square float64 A and b of shape (n,) or (n, k).

    Raises:
        numpy.linalg.LinAlgError: A is singular.
    """
    fn = _solve_vector if b.ndim == 1 else _solve_matrix
    if fn is not None:
        try:
            x = fn(A, b)
        except RuntimeWarning:  # warnings raised as errors: A is singular
            pass
        else:
            if math.isfinite(float(np.vdot(x, x))):  # NaN or inf: singular A
                return x
    return np.linalg.solve(A, b)


def negated_solver(n: int) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """x = −A⁻¹ r for the small SPD block M_uu (n × n): closed form for n ≤ 2 (numpy's
    solve costs microseconds of overhead there), LAPACK otherwise."""
    if n == 1:
        return lambda A, r: -r / A[0, 0]
    if n == 2:

        def solve2(A: np.ndarray, r: np.ndarray) -> np.ndarray:
            (a, b), (c, e) = A.tolist()  # Python floats: numpy scalars cost more here
            r0, r1 = r.tolist()
            det = a * e - b * c
            return np.array([(b * r1 - e * r0) / det, (c * r0 - a * r1) / det])

        return solve2
    return lambda A, r: -solve(A, r)


def negated_matrix_solver(n: int) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """X = −A⁻¹ R for a small n × n block A and a matrix R: closed form for n ≤ 2, LAPACK
    otherwise (as :func:`negated_solver`)."""
    if n == 1:
        return lambda A, R: R * (-1.0 / float(A[0, 0]))
    if n == 2:

        def solve2(A: np.ndarray, R: np.ndarray) -> np.ndarray:
            (a, b), (c, e) = A.tolist()
            det = a * e - b * c
            return np.array([[-e, b], [c, -a]]).dot(R) * (1.0 / det)

        return solve2
    return lambda A, R: -np.linalg.solve(A, R)


def norm(x: np.ndarray) -> float:
    """|x| of a 1-D float array: what ``numpy.linalg.norm`` computes (sqrt of x·x, the same
    bits), without its Python-level dispatch (about a microsecond a call)."""
    return math.sqrt(float(x.dot(x)))
