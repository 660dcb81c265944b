"""The optional parts and the extras that bring them: a missing one is a one-line
:class:`~powervalve.exceptions.MissingExtraError` that names the extra to install; and
:func:`lean_import`, which imports crocoddyl and Pinocchio's Meshcat visualizer without
Pinocchio's other visualizers."""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types
from collections.abc import Iterator
from contextlib import contextmanager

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


_VISUALIZE = "pinocchio.visualize"
#: What crocoddyl's import takes from ``pinocchio.visualize``, and the module of each.
_NEEDED = {"MeshcatVisualizer": "meshcat_visualizer", "BaseVisualizer": "base_visualizer"}


def lean_import(module: str) -> types.ModuleType:
    """``importlib.import_module(module)`` with ``pinocchio.visualize`` giving its Meshcat
    visualizer alone (see :func:`_meshcat_visualizer_alone`); the usual import where that
    does not fit the installed Pinocchio. crocoddyl: 0.2 s instead of 0.85 s."""
    try:
        with _meshcat_visualizer_alone():
            return importlib.import_module(module)
    except (ImportError, AttributeError):  # it needed more of pinocchio.visualize
        return importlib.import_module(module)


@contextmanager
def _meshcat_visualizer_alone() -> Iterator[None]:
    """Within: ``pinocchio.visualize`` is a stand-in that gives Pinocchio's
    ``MeshcatVisualizer`` alone.

    The package's own ``__init__`` imports every visualizer of Pinocchio, viser's among
    them and with it trimesh, networkx and parts of scipy (about 0.6 s), where crocoddyl's
    import and the viewer need only Meshcat's. The stand-in lies on the real package's
    path and gives ``MeshcatVisualizer`` (and the ``BaseVisualizer`` it derives from) from
    their own modules; it is removed on leaving, so a later ``import pinocchio.visualize``
    loads the real package, which reuses those modules (the same classes). Where
    ``pinocchio.visualize`` was imported already, nothing changes; an import within that
    needs more of it raises ImportError (``from pinocchio.visualize import ...``) or
    AttributeError (``pinocchio.visualize.X``).
    """
    spec = None if _VISUALIZE in sys.modules else importlib.util.find_spec(_VISUALIZE)
    if spec is None or spec.submodule_search_locations is None:
        yield
        return
    import pinocchio

    stand_in = types.ModuleType(_VISUALIZE)
    stand_in.__path__ = list(spec.submodule_search_locations)

    def needed(name: str) -> object:
        if name in _NEEDED:
            return getattr(importlib.import_module(f"{_VISUALIZE}.{_NEEDED[name]}"), name)
        raise AttributeError(f"module {_VISUALIZE!r} (stand-in) has no attribute {name!r}")

    stand_in.__getattr__ = needed  # type: ignore[method-assign]
    sys.modules[_VISUALIZE] = stand_in
    try:
        yield
    finally:
        if sys.modules.get(_VISUALIZE) is stand_in:
            del sys.modules[_VISUALIZE]
        if getattr(pinocchio, "visualize", None) is stand_in:
            del pinocchio.visualize
