"""mim-solvers' CSQP as the planner runs it: its settings (:func:`csqp`), and where a solve
that stopped may go on (:func:`tightened`)."""

from __future__ import annotations

from typing import Any

from .backend import mim_solvers
from .planner_tuning import (
    CHUNK,
    FILTER_LINE_SEARCH,
    MIN_TERMINATION_TOLERANCE,
    QP_ITERATIONS,
    QP_TOLERANCE,
    REPLAN_QP_ITERATIONS,
    TERMINATION_TOLERANCE,
    TIGHTENING,
)

__all__ = ["csqp", "tightened"]


def csqp(problem: Any, iterations: int, verbose: bool = False) -> mim_solvers.SolverCSQP:
    """CSQP on a crocoddyl shooting ``problem``, for a solve of at most ``iterations`` SQP
    iterations (``verbose``: print them, through mim-solvers' callback)."""
    solver = mim_solvers.SolverCSQP(problem)
    solver.use_filter_line_search = FILTER_LINE_SEARCH
    solver.termination_tolerance = TERMINATION_TOLERANCE
    solver.eps_abs = solver.eps_rel = QP_TOLERANCE
    # a solve of a few SQP iterations (a real-time replan) has no later iteration to
    # correct an inexact step
    solver.max_qp_iters = QP_ITERATIONS if iterations > CHUNK else REPLAN_QP_ITERATIONS
    if verbose:
        solver.setCallbacks([mim_solvers.CallbackVerbose()])
    return solver


def tightened(solver: mim_solvers.SolverCSQP) -> bool:
    """Where CSQP stopped at its KKT tolerance, divide the tolerance by TIGHTENING (down to
    MIN_TERMINATION_TOLERANCE) so that the next chunk goes on; False where it stopped
    otherwise (a failed line search) or the tolerance is at its floor."""
    tolerance = float(solver.termination_tolerance)
    if float(solver.KKT) > tolerance or tolerance <= MIN_TERMINATION_TOLERANCE:
        return False
    solver.termination_tolerance = max(tolerance / TIGHTENING, MIN_TERMINATION_TOLERANCE)
    return True
