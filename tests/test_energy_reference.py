"""E_u about the moving equilibrium (energy_reference = "equilibrium"): the swing's energy
of a chain whose gravity couples q_a and q_u. Oracles: a cold Newton solve of g_u = 0, the
sign and the zero of the energy at equilibrium postures, P_u = dE_u/dt by finite
differences (the envelope theorem), and the crane's energy unchanged where U separates."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import powervalve as pv
from powervalve.model.equilibrium import solve_equilibrium

from .conftest import CRANE_UNACTUATED, CRANE_URDF, ROOT

#: The module's fixtures are expensive: its tests share one xdist worker (pyproject's
#: --dist loadgroup), so that they are computed once.
pytestmark = pytest.mark.xdist_group("energy_reference")

ARM = ROOT / "urdf" / "vertical_arm_3link.urdf"
PENDUBOT = ROOT / "urdf" / "pendubot.urdf"


@pytest.fixture(scope="module")
def arm():
    return pv.UnderactuatedSystem.from_urdf(ARM, ["elbow"], energy_reference="equilibrium")


def test_auto_takes_the_equilibrium_where_gravity_couples_and_rest_where_it_separates(arm):
    assert pv.UnderactuatedSystem.from_urdf(ARM, ["elbow"]).energy_reference == "rest"  # default
    auto = pv.UnderactuatedSystem.from_urdf(ARM, ["elbow"], energy_reference="auto")
    assert auto.energy_reference == "equilibrium" and "couples" in auto.energy_reference_why
    crane = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED, energy_reference="auto")
    assert crane.energy_reference == "rest" and "does not couple" in crane.energy_reference_why
    pendubot = pv.UnderactuatedSystem.from_urdf(PENDUBOT, ["elbow"], energy_reference="auto")
    assert pendubot.energy_reference == "equilibrium"


def test_free_flyer_in_gravity_has_no_equilibrium_and_keeps_rest():
    ff = pv.UnderactuatedSystem.from_urdf(PENDUBOT, ["root_joint"], free_flyer=True,
                                          energy_reference="auto")  # fmt: skip
    assert (
        ff.energy_reference == "rest" and "no stable static equilibrium" in ff.energy_reference_why
    )
    with pytest.raises(pv.ConfigurationError, match="no stable static equilibrium"):
        pv.UnderactuatedSystem.from_urdf(PENDUBOT, ["root_joint"], free_flyer=True,
                                         energy_reference="equilibrium")  # fmt: skip
    with pytest.raises(pv.ConfigurationError, match="did you mean 'equilibrium'"):
        pv.UnderactuatedSystem.from_urdf(ARM, ["elbow"], energy_reference="equilibirum")


def test_zero_at_rest_in_any_posture_and_never_negative(arm):
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = arm.configuration({"shoulder": rng.uniform(-1.2, 1.2), "wrist": rng.uniform(-1.2, 1.2)})
        cold = solve_equilibrium(arm, q)  # an independent Newton solve from the rest posture
        assert cold is not None
        wrapped = np.angle(np.exp(1j * (arm.rest_configuration(q) - cold)))  # revolute: mod 2π
        np.testing.assert_allclose(wrapped, 0.0, atol=1e-9)
        assert abs(arm.energy(cold, np.zeros(3))) < 1e-12  # at rest at the equilibrium: zero
        swung = cold.copy()
        swung[1] += rng.uniform(-1.0, 1.0)  # the elbow away from it, at any speed
        assert arm.energy(swung, rng.normal(size=3)) > 0.0


def test_power_is_the_derivative_of_the_energy(arm):
    """P_u = v_uᵀ F_u + v_aᵀ (g_a(q) − g_a(q_a, q_u*)): the envelope theorem, against central
    differences of E_u along the motion."""
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, v, a_a = rng.uniform(-1, 1, 3), rng.normal(size=3), rng.normal(size=2)
        a = arm.acceleration(q, v, a_a)

        def E(t: float, q=q, v=v, a=a) -> float:
            return arm.energy(pin.integrate(arm.model, q, v * t + 0.5 * a * t * t), v + a * t)

        h = 1e-5
        assert arm.power(q, v, a_a) == pytest.approx((E(h) - E(-h)) / (2 * h), rel=1e-6, abs=1e-8)


def test_rest_reference_is_the_old_energy_and_separable_chains_are_unchanged(arm):
    rest = pv.UnderactuatedSystem.from_urdf(ARM, ["elbow"])
    q = arm.configuration({"shoulder": 0.6, "wrist": 0.4})
    assert rest.energy(q, np.zeros(3)) == 0.0  # the elbow at its rest posture
    assert arm.energy(q, np.zeros(3)) > 1.0  # ... but far from where it hangs
    crane = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)
    forced = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED, energy_reference="rest")
    rng = np.random.default_rng(6)
    for _ in range(5):
        q = crane.configuration(
            {"trolley": rng.uniform(0.1, 0.5), "swing_radial": rng.uniform(-0.3, 0.3)}
        )
        v = rng.normal(size=4)
        assert crane.energy(q, v) == forced.energy(q, v)


def test_valve_and_scenario_take_the_reference(arm, tmp_path):
    valve = pv.PowerValve(arm, 0.05, 0.005, energy_reference="rest")
    assert valve.system.energy_reference == "rest" and arm.energy_reference == "equilibrium"
    sc = pv.load_scenario(ROOT / "examples" / "vertical_arm_3link.toml")
    assert sc.system().energy_reference == "equilibrium"
    text = (
        (ROOT / "examples" / "vertical_arm_3link.toml")
        .read_text()
        .replace('urdf = "../urdf/', f'urdf = "{ROOT}/urdf/')
    )
    p = tmp_path / "s.toml"
    p.write_text(text.replace('energy_reference = "equilibrium"', 'energy_reference = "rest"'))
    assert pv.load_scenario(p).system().energy_reference == "rest"
    p.write_text(text.replace('energy_reference = "equilibrium"', 'energy_reference = "moving"'))
    with pytest.raises(pv.ScenarioError, match="valve.energy_reference must be one of"):
        pv.load_scenario(p)


@pytest.fixture(scope="session")
def arm_run():
    """The arm's scenario under the default valve, within its limits (shared: it is slow),
    over its first move and the first 4 s of the second (from 8 s): its peak (at 8.92 s) and
    the time held back at the limit come from there (the last 4 s add none)."""
    sc = pv.load_scenario(ROOT / "examples" / "vertical_arm_3link.toml")
    return sc, pv.simulate(dataclasses.replace(sc, duration=12.0))


def test_the_arm_under_the_default_valve_holds_the_bound_and_never_goes_negative(arm_run):
    sc, tr = arm_run
    assert tr.energy_reference == "equilibrium"
    assert tr.energy.min() >= -1e-9 * sc.energy_limit
    # the bound holds; where the lookahead's horizon cuts a slow brake short, a few steps
    # are reported as not certain to hold it, within the battery's allowance for coupled chains
    assert tr.peak_ratio <= 1.0 + 1e-3 and tr.cannot_hold_steps < 0.05 * tr.status.size


def test_a_move_held_back_at_the_limit_is_reported(arm_run):
    sc, tr = arm_run
    assert tr.held_back_time > 1.0
    from powervalve.sim import checks

    msgs = checks.trajectory_warnings(sc.system(), tr)
    assert any("held the reference back for" in m and "E_u sat at E_umax" in m for m in msgs)
