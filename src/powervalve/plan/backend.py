"""The planner's optimal-control back end, crocoddyl and mim-solvers (the ``[plan]``
extra), or a one-line :class:`~powervalve.exceptions.MissingExtraError` naming it.
crocoddyl comes without Pinocchio's other visualizers (:func:`~powervalve.extras.lean_import`).
"""

from typing import Any

from ..extras import lean_import, require

require("plan")
crocoddyl: Any = lean_import("crocoddyl")
import mim_solvers  # noqa: E402

__all__ = ["crocoddyl", "mim_solvers"]
