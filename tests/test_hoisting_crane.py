"""The hoisting tower crane: the rope length is an actuated joint. The default valve and the
planner work on it unchanged (its M, C and g are checked in test_lagrangian_oracles)."""

from __future__ import annotations

import numpy as np
import pytest

import powervalve as pv

from .conftest import ROOT


def test_default_valve_holds_the_bound_on_the_fine_grid_while_hoisting():
    scenario = pv.load_scenario(ROOT / "examples" / "hoisting_crane.toml")
    free = pv.simulate(scenario, mode="none")
    tr = pv.simulate(scenario)
    hoist = tr.coordinate("hoist")
    k_slew = np.argmax(np.abs(tr.coordinate("slew") - 0.4363) < 0.02)  # the slew nearly done
    assert hoist[k_slew] > 0.25  # the payload was lowered by most of 0.3 m during the slew
    assert free.energy_peak.max() > 1.3 * scenario.energy_limit  # a case the valve must act on
    assert tr.energy_peak.max() <= scenario.energy_limit
    assert tr.active.any() and not np.isin(tr.status, [int(pv.ValveStatus.CANNOT_HOLD)]).any()
    np.testing.assert_allclose(tr.q[-1][[0, 1, 4]], 0.0, atol=1e-3)  # slew, trolley, hoist


@pytest.mark.slow
def test_planner_moves_the_hoisting_crane_to_rest_within_the_bound():
    scenario = pv.load_scenario(ROOT / "examples" / "hoisting_crane_planned.toml")
    tr = pv.simulate(scenario)
    assert tr.energy_peak.max() <= scenario.energy_limit
    assert tr.energy[-1] < 1e-6
    assert np.max(tr.coordinate("hoist")) == pytest.approx(0.3, abs=1e-3)
    np.testing.assert_allclose(tr.q[-1][[0, 1, 4]], 0.0, atol=1e-3)
