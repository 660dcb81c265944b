"""Figures for any chain: continuous joints as angles, no empty panel, P_umax explained."""

from __future__ import annotations

import matplotlib
import numpy as np

import powervalve as pv
from powervalve.apps.plot import coordinate_series, figure, figure2

from .conftest import cart_pendulum_urdf, write

matplotlib.use("Agg")


def _cart_pendulum_runs(tmp_path):
    system = pv.UnderactuatedSystem.from_urdf(write(tmp_path, cart_pendulum_urdf()), ["pendulum"])
    q0 = system.configuration({"cart": 0.0})

    def push(t, q_a, v_a):
        return np.array([2.0 if t < 0.5 else -2.0 if t < 1.0 else 0.0])

    runs = [
        pv.rollout(pv.PowerValve(system, 0.01, 0.005, mode=m), push, q0, duration=2.0)
        for m in ("none", None)
    ]
    return system, runs


def test_continuous_joint_is_plotted_as_its_angle(tmp_path):
    system, (original, planned) = _cart_pendulum_runs(tmp_path)
    assert "pendulum:0" in planned.q_names  # stored as (cos, sin)
    angle = coordinate_series(planned, "pendulum")
    c, s = planned.q[:, 1], planned.q[:, 2]
    np.testing.assert_allclose(np.cos(np.radians(angle)), c, atol=1e-12)
    np.testing.assert_allclose(np.sin(np.radians(angle)), s, atol=1e-12)
    assert np.ptp(angle) > 1.0  # it swings (degrees)
    fig = figure(original, planned)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["cart [m]", "pendulum [deg]", "$P_u$ [W]", "$E_u$ [J]"]  # no empty panel
    for ax in fig.axes:
        assert ax.lines and all(
            np.isfinite(np.asarray(line.get_ydata(), float)).any() for line in ax.lines
        )
    power = fig.axes[2]
    assert any("P_{u\\max}" in t.get_text() for t in power.get_legend().get_texts())
    lo, hi = power.get_ylim()
    limit = [line for line in power.lines if "P_{u\\max}" in line.get_label()][0]
    y = np.asarray(limit.get_ydata(), float)
    assert np.all(
        (y[np.isfinite(y)] >= lo) & (y[np.isfinite(y)] <= hi)
    )  # drawn only within the panel
    figure2(original, planned, tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 10_000


def test_crane_figure_keeps_its_six_panels(crane):
    q0 = crane.configuration({"trolley": 0.1})
    runs = [
        pv.rollout(
            pv.PowerValve(crane, 0.025, 0.005, mode=m),
            lambda t, qa, va: np.array([0.3, 0.2]),
            q0,
            duration=1.0,
        )
        for m in ("none", None)
    ]
    labels = [ax.get_ylabel() for ax in figure(*runs).axes]
    assert labels == [
        "slew [deg]",
        "trolley [m]",
        "swing_radial [deg]",
        "swing_tangential [deg]",
        "$P_u$ [W]",
        "$E_u$ [J]",
    ]
