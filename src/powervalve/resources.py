"""Files that ship with powervalve: the bundled tower crane and the paper's scenario.

One copy of each: ``urdf/tower_crane.urdf`` and ``examples/tower_crane_paper.toml`` at the
repository's top; the package's ``data/`` holds symbolic links to them, which a wheel
turns into copies of the same bytes.
"""

from __future__ import annotations

from pathlib import Path

_HERE = Path(__file__).resolve().parent


def bundled_scenario() -> Path:
    """The paper's scenario: the repository's ``examples/`` when run from a checkout,
    else the copy installed with the package."""
    repo = _HERE.parents[1] / "examples" / "tower_crane_paper.toml"
    if repo.is_file():
        return repo
    return _HERE / "data" / "examples" / "tower_crane_paper.toml"


def bundled_urdf() -> Path:
    """The bundled tower crane (joints ``slew``, ``trolley``, ``swing_radial``,
    ``swing_tangential``)."""
    return bundled_scenario().parent.parent / "urdf" / "tower_crane.urdf"
