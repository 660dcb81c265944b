"""Shared fixtures: the bundled crane and small inline URDFs."""

from __future__ import annotations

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


@pytest.fixture(scope="session")
def paper_runs() -> dict[str, pv.Trajectory]:
    """The paper's scenario, unfiltered and with each valve (simulated once per session)."""
    scenario = pv.load_scenario(PAPER_TOML)
    return {mode: pv.simulate(scenario, mode=mode) for mode in ("none", "paper", "predictive")}


def random_state(system: pv.UnderactuatedSystem, rng: np.random.Generator, scale: float = 1.0):
    import pinocchio as pin

    q = pin.integrate(system.model, system.neutral(), rng.uniform(-scale, scale, system.nv))
    v = rng.uniform(-scale, scale, system.nv)
    return q, v
