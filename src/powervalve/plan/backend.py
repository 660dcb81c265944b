"""The planner's optimal-control back end, crocoddyl and mim-solvers (the ``[plan]``
extra), or a one-line :class:`~powervalve.exceptions.MissingExtraError` naming it."""

from ..extras import require

require("plan")
import crocoddyl  # noqa: E402
import mim_solvers  # noqa: E402

__all__ = ["crocoddyl", "mim_solvers"]
