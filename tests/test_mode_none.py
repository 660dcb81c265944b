"""Mode "none", the unfiltered baseline, in the ValveMode form: it passes the reference
through and reports E_u and P_u from the system's own (allocating) formulas; and the
extension point itself: a mode defined anywhere registers and runs."""

from __future__ import annotations

import numpy as np
import pytest

import powervalve as pv
from powervalve.valve.modes import base

from .conftest import CRANE_UNACTUATED, CRANE_URDF


@pytest.fixture(scope="module")
def crane():
    return pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)


def test_none_passes_the_reference_through_and_reports_energy_and_power(crane):
    valve = pv.PowerValve(crane, 0.025, 0.005, mode="none")
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = crane.configuration({"trolley": 0.3, "swing_radial": rng.uniform(-0.3, 0.3)})
        v, a_ref = rng.normal(size=crane.nv), rng.normal(size=crane.n_a)
        out = valve.filter(q, v, a_ref)
        np.testing.assert_array_equal(out.acceleration, a_ref)
        assert out.acceleration is not a_ref and not out.active and out.beta == 1.0
        assert out.energy == pytest.approx(crane.energy(q, v), rel=1e-12)
        assert out.power == pytest.approx(crane.power(q, v, a_ref), rel=1e-9, abs=1e-12)
        assert out.power_limit == pytest.approx((0.025 - out.energy) / 0.005)
        assert out.status is pv.ValveStatus.OK


def test_none_honours_no_option_and_says_which_mode_does(crane):
    with pytest.raises(
        pv.ValveModeError, match="acceleration_limit works with mode 'predictive' only"
    ):
        pv.PowerValve(crane, 0.025, 0.005, mode="none", acceleration_limit=1.0)
    assert pv.MODES == ("predictive", "paper", "none")


def test_a_mode_defined_elsewhere_registers_and_runs(crane):
    class Halving(base.ValveMode):
        """Halves the reference (a toy, for the test)."""

        name = "halving_for_test"
        order = 99

        def step(self, q, v, a_ref, certified=False):
            e = self._ev.energy_power(q, v, 0.5 * a_ref)
            return pv.ValveOutput(acceleration=0.5 * a_ref, beta=0.5, power=e.P_ref,
                                  power_limit=(self.energy_limit - e.E) / self.dt,
                                  energy=e.E, active=True, reference_power=e.P_ref)  # fmt: skip

    try:
        assert "halving_for_test" in base.registered()
        valve = pv.PowerValve(crane, 0.025, 0.005, mode="halving_for_test")
        q = crane.configuration({"trolley": 0.2})
        out = valve.filter(q, np.zeros(crane.nv), np.array([0.4, -0.2]))
        np.testing.assert_array_equal(out.acceleration, [0.2, -0.1])
    finally:
        del base._REGISTRY["halving_for_test"]
    with pytest.raises(pv.ValveModeError, match="unknown valve mode 'halving_for_test'"):
        pv.PowerValve(crane, 0.025, 0.005, mode="halving_for_test")
