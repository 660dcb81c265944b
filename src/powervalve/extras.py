"""The optional parts and the extras that bring them: a missing one is a one-line
:class:`~powervalve.exceptions.MissingExtraError` that names the extra to install."""

from __future__ import annotations

import importlib.util

from .exceptions import MissingExtraError

#: extra → (what it enables, the modules it brings)
EXTRAS: dict[str, tuple[str, tuple[str, ...]]] = {
    "plan": ("the move planner (powervalve.plan)", ("crocoddyl", "mim_solvers")),
    "montecarlo": ("Monte Carlo (powervalve montecarlo)", ("dask", "distributed")),
    "viz": ("the 3-D viewer", ("meshcat",)),
    "plot": ("plotting", ("matplotlib",)),
    "mujoco": ("the MuJoCo plant", ("mujoco",)),
}


def require(extra: str) -> None:
    """Raise MissingExtraError unless every module of ``extra`` can be imported."""
    what, modules = EXTRAS[extra]
    for module in modules:
        if importlib.util.find_spec(module) is None:
            raise MissingExtraError(extra, module, what)


def available(extra: str) -> bool:
    """Whether every module of ``extra`` can be imported."""
    return all(importlib.util.find_spec(m) is not None for m in EXTRAS[extra][1])
