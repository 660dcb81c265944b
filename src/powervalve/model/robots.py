"""example-robot-data's URDFs (version 6 ships data only, no Python loaders).

from powervalve.model import robots
robots.urdf_path("ur5")
system = robots.load("talos", unactuated=["root_joint"], free_flyer=True)
"""

from __future__ import annotations

import site
import sys
import sysconfig
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..exceptions import ModelError, did_you_mean
from .system import UnderactuatedSystem

#: Known robots: name → (path under ``robots/``, needs mimic="independent").
ROBOTS: dict[str, tuple[str, bool]] = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", False),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", False),
    "panda": ("panda_description/urdf/panda.urdf", False),
    "solo12": ("solo_description/robots/solo12.urdf", False),
    "talos": ("talos_data/robots/talos_reduced.urdf", True),
    "talos_full": ("talos_data/robots/talos_full_v2.urdf", True),
    "romeo": ("romeo_description/urdf/romeo.urdf", True),
    "tiago_dual": ("tiago_description/robots/tiago_dual.urdf", False),
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", False),
}


def robots_dir() -> Path:
    """The ``robots/`` folder of the installed example-robot-data.

    Raises:
        ModelError: example-robot-data is not installed.
    """
    candidates = [sysconfig.get_paths()["platlib"], sysconfig.get_paths()["purelib"], *sys.path]
    try:
        candidates += site.getsitepackages()
    except AttributeError:  # virtualenv's old site module
        pass
    for base in candidates:
        p = Path(base) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if p.is_dir():
            return p
    raise ModelError("example-robot-data is not installed: pip install example-robot-data")


def urdf_path(name: str) -> Path:
    """The URDF of a known robot (see :data:`ROBOTS`), or of ``"folder/.../file.urdf"``."""
    rel = ROBOTS[name][0] if name in ROBOTS else name
    if name not in ROBOTS and not name.endswith(".urdf"):
        raise ModelError(
            f"unknown robot '{name}'{did_you_mean(name, ROBOTS)}; robots are: {', '.join(ROBOTS)}"
        )
    p = robots_dir() / rel
    if not p.is_file():
        raise ModelError(f"example-robot-data has no '{rel}'")
    return p


def package_dirs(name: str) -> list[str]:
    """Folders that resolve its ``package://`` mesh URIs (two levels above ``robots``)."""
    return [str(robots_dir().parents[1]), str(robots_dir())]


def load(
    name: str, unactuated: Sequence[str], *, free_flyer: bool = False, **kwargs: Any
) -> UnderactuatedSystem:
    """An :class:`UnderactuatedSystem` of a known robot. Robots with mimic joints (talos'
    grippers) are loaded with each mimic joint independent."""
    mimic = "independent" if name in ROBOTS and ROBOTS[name][1] else "reject"
    kwargs.setdefault("mimic", mimic)
    return UnderactuatedSystem.from_urdf(
        urdf_path(name), unactuated, free_flyer=free_flyer, **kwargs
    )
