"""Closed loops on a plant: the valve's own model, a perturbed copy, sensors and lag, and
MuJoCo (an engine independent of Pinocchio)."""

from __future__ import annotations

import numpy as np
import pytest

import powervalve as pv
from powervalve.model.uncertainty import perturbed_system
from powervalve.sim.plants import ModelPlant, Sensors

from .conftest import CRANE_UNACTUATED, CRANE_URDF, PAPER_TOML


def _paper(duration=None):
    scenario = pv.load_scenario(PAPER_TOML)
    system = scenario.system()
    return scenario, system, duration or scenario.duration


def _run(scenario, system, duration, plant=None, mode=None):
    valve = pv.PowerValve(system, scenario.energy_limit, scenario.dt, mode)
    return pv.rollout(valve, scenario.reference(system), scenario.initial_configuration(system),
                      duration=duration, plant=plant)  # fmt: skip


def test_the_model_plant_of_the_valves_own_system_is_the_default_loop():
    scenario, system, duration = _paper(4.0)
    a = _run(scenario, system, duration)
    b = _run(scenario, system, duration, ModelPlant(system, scenario.substeps))
    for key in ("q", "v", "a", "energy", "energy_peak", "beta", "status"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)


def test_energy_is_judged_on_the_plant_with_its_own_parameters():
    scenario, system, duration = _paper(3.0)
    heavy = perturbed_system(system, {"payload": {"mass": 1.5, "com_scale": 1.2}})
    tr = _run(scenario, system, duration, ModelPlant(heavy, scenario.substeps))
    for k in (0, 100, len(tr.t) - 1):
        assert tr.energy[k] == pytest.approx(heavy.energy(tr.q[k], tr.v[k]), rel=1e-12, abs=1e-15)
    # the valve, which believes the nominal model, lets the heavier plant exceed the bound
    assert tr.energy_peak.max() > 1.2 * scenario.energy_limit


def test_noise_reaches_the_valve_not_the_plant_and_is_reproducible():
    scenario, system, duration = _paper(2.0)
    noisy = lambda: ModelPlant(system, scenario.substeps, Sensors(1e-3, 1e-2, seed=4))  # noqa: E731
    a = _run(scenario, system, duration, noisy())
    b = _run(scenario, system, duration, noisy())
    clean = _run(scenario, system, duration)
    np.testing.assert_array_equal(a.q, b.q)  # the same seed, the same run
    assert np.max(np.abs(a.q - clean.q)) > 1e-6  # the valve saw other states
    assert np.max(np.abs(a.q - clean.q)) < 0.05  # ... close to the true ones


def test_lag_delays_the_actuated_acceleration():
    scenario, system, _ = _paper()
    q0 = scenario.initial_configuration(system)
    for tau, low, high in [(0.05, 0.0, 0.2), (1e-6, 0.999, 1.0)]:
        plant = ModelPlant(system, 3, Sensors(lag=tau))
        plant.reset(q0, np.zeros(system.nv))
        first, _ = plant.advance(np.array([0.5, 0.8]), 0.005)
        ratio = first[system.sa] / np.array([0.5, 0.8])
        assert np.all((ratio >= low) & (ratio <= high)), (tau, ratio)


def test_bad_sensor_settings_are_clear_errors():
    with pytest.raises(pv.ConfigurationError, match="position_noise"):
        Sensors(position_noise=-1.0)
    with pytest.raises(pv.ConfigurationError, match="lag"):
        Sensors(lag=0.0)


mujoco = pytest.importorskip("mujoco", reason="the [mujoco] extra is not installed")


def test_mujoco_energy_matches_pinocchio_at_random_states():
    from powervalve.sim.mujoco_plant import MujocoPlant

    system = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)
    plant = MujocoPlant(system)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, v = rng.uniform(-1, 1, system.nq), rng.uniform(-1, 1, system.nv)
        plant.reset(q, v)
        got_q, got_v = plant.state()
        np.testing.assert_allclose(got_q, q, atol=1e-15)
        np.testing.assert_array_equal(got_v, v)
        assert plant.energy() == pytest.approx(system.energy(q, v), rel=1e-9, abs=1e-12)


def test_mujoco_measures_the_swing_about_its_own_moving_equilibrium():
    """The vertical arm (its equilibrium moves with q_a): MuJoCo's E_u about its own static
    equilibrium, found by Newton on its own gravity forces, is Pinocchio's about the
    tracked one, at random states along a path of actuated postures (zero at rest there)."""
    from powervalve.sim.mujoco_plant import MujocoPlant

    from .conftest import ROOT

    system = pv.UnderactuatedSystem.from_urdf(ROOT / "urdf" / "vertical_arm_3link.urdf", ["elbow"])
    assert system.equilibrium_moves
    plant = MujocoPlant(system)
    rng = np.random.default_rng(9)
    qa = np.zeros(2)
    for _ in range(10):
        qa += rng.uniform(-0.3, 0.3, 2)  # a path: each equilibrium near the last
        q = system.configuration({"shoulder": qa[0], "wrist": qa[1]})
        rest = system.rest_configuration(q)  # Pinocchio's equilibrium there
        plant.reset(rest, np.zeros(3))
        assert abs(plant.energy()) < 1e-10
        q = rest.copy()
        q[system.iq_u] += rng.uniform(-0.5, 0.5)
        v = rng.uniform(-1, 1, 3)
        plant.reset(q, v)
        assert plant.energy() == pytest.approx(system.energy(q, v), rel=1e-9, abs=1e-12)


@pytest.mark.slow
def test_mujoco_plant_matches_the_pinocchio_plant_under_the_default_valve():
    """The issue's target: the nominal crane's peak E_u to 1e-3 relative."""
    from powervalve.sim.mujoco_plant import MujocoPlant

    scenario, system, duration = _paper()
    pin_run = _run(scenario, system, duration)
    mj_run = _run(scenario, system, duration, MujocoPlant(system))
    p, m = pin_run.energy_peak.max(), mj_run.energy_peak.max()
    assert abs(m - p) <= 1e-3 * p
    assert m <= scenario.energy_limit
    assert np.max(np.abs(mj_run.q - pin_run.q)) < 1e-2


def test_mujoco_plant_refuses_what_it_cannot_map(tmp_path):
    from powervalve.sim.mujoco_plant import MujocoPlant

    from .conftest import cart_pendulum_urdf, write

    path = write(tmp_path, cart_pendulum_urdf(kind="revolute"))
    floating = pv.UnderactuatedSystem.from_urdf(path, ["pendulum"], free_flyer=True)
    with pytest.raises(pv.ModelError, match="root_joint"):
        MujocoPlant(floating)
    no_file = pv.UnderactuatedSystem(floating.model, ["pendulum"])  # built from a pin.Model
    with pytest.raises(pv.ConfigurationError, match="urdf"):
        MujocoPlant(no_file)


def test_lagged_actuators_reach_the_first_order_response_exactly():
    """From rest under a held command c, a first-order lag gives v_a(t) = c (t − τ (1 − e^(−t/τ)))."""
    scenario, system, _ = _paper()
    tau, c = 0.03, np.array([0.5, 0.8])
    plant = ModelPlant(system, 3, Sensors(lag=tau))
    plant.reset(scenario.initial_configuration(system), np.zeros(system.nv))
    for _ in range(20):
        plant.advance(c, 0.005)
    t = 20 * 0.005
    np.testing.assert_allclose(
        plant.state()[1][system.sa], c * (t - tau * (1 - np.exp(-t / tau))), rtol=1e-12
    )


def test_a_plant_of_another_system_is_a_clear_error(tmp_path):
    from .conftest import cart_pendulum_urdf, write

    scenario, system, _ = _paper()
    other = pv.UnderactuatedSystem.from_urdf(write(tmp_path, cart_pendulum_urdf()), ["pendulum"])

    class OtherPlant(ModelPlant):  # a plant of the cart-pendulum, given the crane's valve
        def reset(self, q, v):
            super().reset(other.neutral(), np.zeros(other.nv))

    valve = pv.PowerValve(system, scenario.energy_limit, scenario.dt)
    with pytest.raises(pv.ConfigurationError, match="plant's state does not fit"):
        pv.rollout(valve, scenario.reference(system), scenario.initial_configuration(system),
                   duration=0.1, plant=OtherPlant(other))  # fmt: skip
