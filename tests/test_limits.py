"""The default valve within the actuators' limits, its recovery, and honest statuses."""

from __future__ import annotations

import numpy as np
import pytest

import powervalve as pv

from .conftest import CRANE_UNACTUATED, CRANE_URDF, ROOT

LIMIT = {"slew": 0.5, "trolley": 0.4}


@pytest.fixture(scope="module")
def crane():
    return pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)


def test_every_output_stays_in_the_box(crane):
    valve = pv.PowerValve(crane, 0.025, 0.005, acceleration_limit=LIMIT)
    rng = np.random.default_rng(0)
    box = np.array([0.5, 0.4])
    for _ in range(200):
        q = crane.configuration({"trolley": rng.uniform(0.1, 1.0), "swing_radial": rng.uniform(-0.2, 0.2),
                                 "swing_tangential": rng.uniform(-0.2, 0.2)})  # fmt: skip
        v = rng.uniform(-0.6, 0.6, crane.nv)
        a_ref = rng.uniform(-3.0, 3.0, 2)
        out = valve.filter(q, v, a_ref)
        assert np.all(np.abs(out.acceleration) <= box * (1 + 1e-12))
        if np.any(np.abs(a_ref) > box):
            assert out.active  # the valve changed a reference the actuators cannot follow


def test_no_sample_ends_beyond_the_velocity_limit(crane):
    valve = pv.PowerValve(crane, 0.025, 0.005, acceleration_limit=LIMIT, velocity_limit=0.3)
    q = crane.configuration({"trolley": 0.5})
    v = np.array([0.299, -0.299, 0.0, 0.0])
    out = valve.filter(q, v, np.array([0.5, -0.4]))
    assert np.all(np.abs(v[:2] + out.acceleration * 0.005) <= 0.3 + 1e-12)


def test_bad_limits_are_clear_errors(crane):
    with pytest.raises(pv.ConfigurationError, match="positive"):
        pv.PowerValve(crane, 0.025, 0.005, acceleration_limit=-1.0)
    with pytest.raises(pv.UnknownJointError, match="did you mean 'trolley'"):
        pv.PowerValve(crane, 0.025, 0.005, acceleration_limit={"slew": 1.0, "troley": 1.0})
    with pytest.raises(pv.ShapeError):
        pv.PowerValve(crane, 0.025, 0.005, acceleration_limit=[1.0, 2.0, 3.0])
    with pytest.raises(pv.ValveModeError, match="predictive"):
        pv.PowerValve(crane, 0.025, 0.005, mode="paper", acceleration_limit=1.0)
    with pytest.raises(pv.ConfigurationError, match="acceleration_limit"):
        pv.PowerValve(crane, 0.025, 0.005, velocity_limit=1.0)


def test_scenario_limits_reach_the_default_valve_and_no_mode_drops_them(caplog):
    scenario = pv.load_scenario(ROOT / "examples" / "tower_crane_planned.toml")
    system = scenario.system()
    np.testing.assert_array_equal(scenario.valve(system).acceleration_limit, [0.873, 0.8])
    with pytest.raises(
        pv.ValveModeError, match=r"mode 'paper' would ignore \[limits\]; mode 'predictive'"
    ):
        scenario.valve(system, "paper")
    with caplog.at_level("WARNING", logger="powervalve"):
        baseline = scenario.valve(system, "none")  # the unfiltered baseline: said, not refused
    assert baseline.acceleration_limit is None
    assert "[limits] do not apply to the unfiltered run (mode 'none')" in caplog.text


@pytest.mark.slow
def test_recovery_from_16_times_the_limit_does_not_stall():
    """The 3-D overhead crane started at 16× E_umax with the reference at rest: within the
    limits the valve moves the bridge and the trolley to take the energy out, then the
    reference brings them back."""
    system = pv.UnderactuatedSystem.from_urdf(
        ROOT / "urdf" / "overhead_crane_3d.urdf", ["swing_x", "swing_y"]
    )
    from scipy.optimize import brentq  # here: its import (0.45 s) is this test's alone

    limit = 0.015
    start = lambda th: system.configuration({"swing_x": th, "swing_y": 0.6 * th})  # noqa: E731
    th = brentq(lambda t: system.energy(start(t), np.zeros(system.nv)) - 16 * limit, 0.01, 1.4)
    q0 = start(th)
    ref = pv.PDReference(system, [(0.0, {"bridge": 0.0, "trolley": 0.0})], 6.0, 4.0, start=q0)
    box = np.array([6.0, 7.2])
    valve = pv.PowerValve(system, limit, 0.005, acceleration_limit=box)
    tr = pv.rollout(valve, ref, q0, duration=25.0)
    assert tr.energy[0] == pytest.approx(16 * limit)
    assert tr.energy[-1] <= limit and np.all(np.diff(tr.energy_peak[:100]) <= 1e-12)
    np.testing.assert_allclose(tr.q[-1][system.sqa], 0.0, atol=1e-3)
    assert np.all(np.abs(tr.a[:, system.idx_a]) <= box)
    # RECOVERING exactly while E_u starts a step above the limit
    above = tr.energy[:-1] > limit
    np.testing.assert_array_equal(tr.status == int(pv.ValveStatus.RECOVERING), above)
    # without limits the ball of a resting reference is a point: the valve cannot recover
    still = pv.rollout(pv.PowerValve(system, limit, 0.005), ref, q0, duration=2.0)
    assert still.energy[-1] > 15 * limit


def test_default_valve_never_reports_recovering_below_the_limit(paper_runs):
    tr = paper_runs["predictive"]
    assert tr.energy.max() <= tr.energy_limit
    assert not np.any(tr.status == int(pv.ValveStatus.RECOVERING))


def test_paper_mode_reports_beta_outside_0_1():
    tr = pv.simulate(
        pv.load_scenario(ROOT / "examples" / "battery" / "cart_pendulum.toml"), mode="paper"
    )
    outside = tr.active & ((tr.beta < 0.0) | (tr.beta > 1.0))
    assert outside.any()  # the case the paper's argument does not cover occurs here
    flagged = np.isin(
        tr.status, [int(pv.ValveStatus.UNBOUNDED_BETA), int(pv.ValveStatus.SINGULAR_COUPLING)]
    )
    np.testing.assert_array_equal(flagged[outside], True)
    assert not np.any(flagged & tr.active & (tr.beta >= 0.0) & (tr.beta <= 1.0)
                      & (tr.status == int(pv.ValveStatus.UNBOUNDED_BETA)))  # fmt: skip


# A two-link arm in zero gravity with a skewed passive joint (from a random generator): the
# isolating acceleration grows with v_a through the Coriolis coupling, so a valve that
# isolates drives the shoulder ever faster until it saturates, and then pumps.
RUNAWAY = (
    '<robot name="runaway"><link name="l0"/><link name="l1"><inertial><origin xyz="0.0145 0.0048 -0.3851"/>'
    '<mass value="2.9734"/><inertia ixx="0.0239673" ixy="-0.000130456" ixz="-0.0114083" iyy="0.0151279" '
    'iyz="0.0001871" izz="0.0306908"/></inertial></link><link name="l2"><inertial><origin xyz="-0.0013 0.0968 -0.2621"/>'
    '<mass value="2.6172"/><inertia ixx="0.0268965" ixy="-0.0077202" ixz="0.00847819" iyy="0.0185697" '
    'iyz="-0.00484941" izz="0.015818"/></inertial></link><joint name="j0" type="revolute"><parent link="l0"/>'
    '<child link="l1"/><axis xyz="0.40653 0.15143 0.90100"/><limit lower="-10" upper="10" effort="50" velocity="20"/>'
    '</joint><joint name="j1" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="-0.1795 -0.1763 -0.1334"/>'
    '<axis xyz="0.61266 -0.01212 -0.79026"/><limit lower="-10" upper="10" effort="0" velocity="20"/></joint></robot>'
)


@pytest.mark.slow
def test_a_valve_with_limits_never_runs_the_chain_away():
    system = pv.UnderactuatedSystem(pv.urdf.build_model(RUNAWAY), ["j1"], gravity=[0, 0, 0])
    assert system.gravity_separates  # no gravity: the lookahead is on because of the limits
    q0 = system.neutral()

    def ref() -> pv.PDReference:
        return pv.PDReference(
            system, [(0.0, {"j0": -1.234}), (4.0, {"j0": -0.643})], 3.08, 3.03, start=q0
        )

    free = pv.rollout(pv.PowerValve(system, 1.0, 0.002, mode="none"), ref(), q0, duration=8.0)
    limit = free.energy_peak.max() / 17.0
    box = 3.0 * np.max(np.abs(free.a_ref), axis=0)
    valve = pv.PowerValve(system, limit, 0.002, acceleration_limit=box)
    assert valve.braking_lookahead
    tr = pv.rollout(valve, ref(), q0, duration=8.0)
    assert tr.energy_peak.max() <= limit * (1 + 1e-3)
    assert np.all(np.abs(tr.a[:, system.idx_a]) <= box)
    # without the lookahead, the same box runs away far beyond the unfiltered peak
    loose = pv.PowerValve(system, limit, 0.002, acceleration_limit=box, braking_lookahead=False)
    ran = pv.rollout(loose, ref(), q0, duration=8.0)
    assert ran.energy_peak.max() > 10 * free.energy_peak.max()


def test_where_every_brake_fails_a_first_sample_that_extracts_can_still_hold():
    """A chain whose potential couples q_a and q_u (tests/data/limited_chain_21.toml): at
    t = 3.38 s every brake from the state the valve reaches fails (the hardest one within the
    limits lifts E_u to 1.006 E_umax within one sample), while one sample at the box's
    lowest-P_u vertex, then the hardest brake, holds. Braking from there ran over the bound."""
    sc = pv.load_scenario(ROOT / "tests" / "data" / "limited_chain_21.toml")
    system = sc.system()
    tr = pv.simulate(sc)
    assert tr.energy_peak.max() <= sc.energy_limit * (1 + 1e-3)
    limit = np.array([sc.acceleration_limit[j] for j in system.actuated])
    assert np.all(np.abs(tr.a[:, system.idx_a]) <= limit * (1 + 1e-12))
    # the step where the brakes fail is reported, and no later one
    cannot = np.nonzero(tr.status == int(pv.ValveStatus.CANNOT_HOLD))[0]
    assert cannot.size <= 1


@pytest.mark.parametrize("chain", ["carried_brake_chain_27", "certified_brake_chain_121"])
def test_the_brake_the_last_check_certified_is_tried_where_every_other_fails(chain):
    """Where the brake at |a_ref| fails, and so does the hardest one, the brake of the last
    accepted check, the tail of its rollout, holds. Seed 27: |a_ref| has shrunk below the
    brake the last check engaged (1.147 E_umax where it was skipped because the hardest
    brake peaked lower than the one at |a_ref|). Seed 121: the last check certified a much
    softer brake without engaging it (1.020 E_umax where only an engaged one was tried)."""
    sc = pv.load_scenario(ROOT / "tests" / "data" / f"{chain}.toml")
    tr = pv.simulate(sc)
    assert tr.energy_peak.max() <= sc.energy_limit * (1 + 1e-3)
    assert not np.any(tr.status == int(pv.ValveStatus.CANNOT_HOLD))
