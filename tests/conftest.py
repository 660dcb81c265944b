"""Shared fixtures: the bundled crane and small inline URDFs."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

import powervalve as pv

ROOT = Path(__file__).resolve().parents[1]
CRANE_URDF = ROOT / "urdf" / "tower_crane.urdf"
PAPER_TOML = ROOT / "examples" / "tower_crane_paper.toml"
CRANE_UNACTUATED = ["swing_radial", "swing_tangential"]


def inertial(mass: float, xyz: str = "0 0 0", i: float | tuple[float, float, float] = 1e-3) -> str:
    ixx, iyy, izz = (i, i, i) if isinstance(i, float) else i
    return (
        f'<inertial><origin xyz="{xyz}"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>'
    )


def joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    axis: str = "0 0 1",
    xyz: str = "0 0 0",
    effort: float = 10.0,
) -> str:
    limit = (
        ""
        if kind in ("continuous", "fixed", "floating", "planar")
        else (f'<limit lower="-10" upper="10" effort="{effort}" velocity="10"/>')
    )
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>{limit}</joint>'
    )


def cart_pendulum_urdf(
    cart_mass: float = 2.0,
    mass: float = 0.7,
    lc: float = 0.4,
    inertia: float = 0.02,
    kind: str = "continuous",
) -> str:
    """A cart on x, a pendulum about y whose COM is lc below the pivot, inertia about it."""
    return (
        '<robot name="cart_pendulum"><link name="rail"/>'
        + joint("cart", "prismatic", "rail", "cart_link", axis="1 0 0")
        + f'<link name="cart_link">{inertial(cart_mass)}</link>'
        + joint("pendulum", kind, "cart_link", "pole", axis="0 1 0", effort=0.0)
        + f'<link name="pole">{inertial(mass, f"0 0 {-lc}", (inertia, inertia, 1e-4))}</link>'
        + "</robot>"
    )


def write(tmp_path: Path, text: str, name: str = "robot.urdf") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture(scope="session")
def crane() -> pv.UnderactuatedSystem:
    return pv.UnderactuatedSystem.from_urdf(CRANE_URDF, unactuated=CRANE_UNACTUATED)


#: Session fixtures too expensive to compute on both xdist workers: the tests that use one
#: share an xdist group (pyproject's --dist loadgroup), so that one worker computes it.
SHARED_FIXTURE_GROUPS = {"paper_runs": "paper_runs"}


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Group the users of a shared fixture; and put the slow tests first, so that xdist
    hands them out (after the groups) while the quick ones can still fill the other
    worker: the suite ends when its last long test does."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable
    for item in items:
        for fixture, group in SHARED_FIXTURE_GROUPS.items():
            if fixture in getattr(item, "fixturenames", ()) and not item.get_closest_marker(
                "xdist_group"
            ):
                item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(scope="session")
def paper_runs() -> dict[str, pv.Trajectory]:
    """The paper's scenario, unfiltered and with each valve (simulated once per session)."""
    scenario = pv.load_scenario(PAPER_TOML)
    return {mode: pv.simulate(scenario, mode=mode) for mode in ("none", "paper", "predictive")}


@functools.cache
def default_run(path: Path) -> tuple[pv.Scenario, pv.Trajectory]:
    """The scenario at ``path`` and its run under its own valve, simulated once per worker:
    tests of several modules that share one also share an xdist group (the battery's)."""
    scenario = pv.load_scenario(path)
    return scenario, pv.simulate(scenario)


def random_state(system: pv.UnderactuatedSystem, rng: np.random.Generator, scale: float = 1.0):
    import pinocchio as pin

    q = pin.integrate(system.model, system.neutral(), rng.uniform(-scale, scale, system.nv))
    v = rng.uniform(-scale, scale, system.nv)
    return q, v
