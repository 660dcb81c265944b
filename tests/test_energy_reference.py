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
from powervalve.sim.checks import trajectory_warnings
from powervalve.sim.metrics import move_settle_times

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
    default = pv.UnderactuatedSystem.from_urdf(ARM, ["elbow"])
    assert default.energy_reference == "equilibrium" and "couples" in default.energy_reference_why
    crane = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)  # "auto" is the default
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
    rest = pv.UnderactuatedSystem.from_urdf(ARM, ["elbow"], energy_reference="rest")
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
    """The arm's scenario under the default valve, within its limits (shared: it is slow)."""
    sc = pv.load_scenario(ROOT / "examples" / "vertical_arm_3link.toml")
    return sc, pv.simulate(sc)


def test_the_arm_under_the_default_valve_holds_the_bound_and_never_goes_negative(arm_run):
    sc, tr = arm_run
    assert tr.energy_reference == "equilibrium"
    assert tr.energy.min() >= -1e-9 * sc.energy_limit
    # the bound holds; where the lookahead's horizon cuts a slow brake short, a few steps
    # are reported as not certain to hold it, within the battery's allowance for coupled chains
    assert tr.peak_ratio <= 1.0 + 1e-3 and tr.cannot_hold_steps < 0.05 * tr.status.size


def test_the_arm_settles_each_move_within_twice_the_pds_time(arm_run):
    """The automatic shedding (shed_time "auto") removes the swing the first move leaves
    at the limit, which otherwise holds the second back for good (below)."""
    sc, tr = arm_run
    pd = pv.simulate(dataclasses.replace(sc, acceleration_limit=None), mode="none")
    ours, theirs = move_settle_times(tr, sc.targets), move_settle_times(pd, sc.targets)
    assert all(np.isfinite(theirs)) and all(np.isfinite(ours))
    assert all(a <= 2.0 * b for a, b in zip(ours, theirs, strict=True)), (ours, theirs)


def test_a_move_held_back_at_the_limit_is_reported():
    """Without the shedding, the swing left by the first move sits at the limit and the
    valve holds the second back: the run says so (its first 12 s hold 3 s of it)."""
    sc = pv.load_scenario(ROOT / "examples" / "vertical_arm_3link.toml")
    system = sc.system()
    valve = pv.PowerValve(system, sc.energy_limit, sc.dt, shed_time=None,
                          acceleration_limit=sc.acceleration_limit)  # fmt: skip
    tr = pv.rollout(valve, sc.reference(system), system.neutral(), duration=12.0)
    assert tr.held_back_time > 1.0
    assert not np.isfinite(move_settle_times(tr, sc.targets)[1])
    from powervalve.sim import checks

    msgs = checks.trajectory_warnings(system, tr)
    assert any("held the reference back for" in m and "E_u sat at E_umax" in m for m in msgs)


def _tilted_arm() -> pv.UnderactuatedSystem:
    """A 3-link chain whose passive middle link's centre of mass is off its axis: at the
    URDF's zero posture it does not hang at rest."""
    from .conftest import inertial, joint

    links = ['<link name="l0"/>'] + [
        f'<link name="l{i}">{inertial(1.0, f"{0.1 * (i == 2):.1f} 0 -0.3", 0.01)}</link>'
        for i in (1, 2, 3)
    ]
    joints = [joint(f"j{i}", "revolute", f"l{i}", f"l{i + 1}", axis="0 1 0",
                    xyz=f"0 0 {-0.4 if i else 0}") for i in range(3)]  # fmt: skip
    urdf = '<robot name="tilted">' + "".join(links) + "".join(joints) + "</robot>"
    return pv.UnderactuatedSystem(pv.urdf.build_model(urdf), ["j1"])


def test_the_default_rests_at_the_equilibrium_and_rest_keeps_the_given_posture():
    """Under the equilibrium reference (the default where gravity couples), q_u⁰ is where the
    unactuated joints hang at the neutral actuated posture: neutral() starts at rest with
    E_u = 0. "rest" measures from the posture as given (the URDF's zero here)."""
    system = _tilted_arm()
    assert system.energy_reference == "equilibrium"
    q0 = system.neutral()
    g = pin.computeGeneralizedGravity(system.model, system.model.createData(), q0)
    assert abs(g[system.idx_u]).max() < 1e-9 and abs(q0[system.iq_u]).max() > 0.05
    assert abs(system.energy(q0, np.zeros(3))) < 1e-12
    rest = system.with_energy_reference("rest")
    np.testing.assert_array_equal(rest.neutral(), pin.neutral(system.model))
    assert rest.energy(rest.neutral(), np.zeros(3)) == 0.0
    assert rest.energy(q0, np.zeros(3)) < -1e-3  # where it hangs is below the given posture


def test_a_rollouts_follower_agrees_with_the_tracker_and_leaves_it_alone(arm):
    """The braking lookahead's rollouts follow q_u*(q_a) to FOLLOW_TOLERANCE on a tracker of
    their own: E_u along a brake from a moving state equals the system's (converged to 1e-7
    per step) to 1e-12 of E_u's swing, and the system's tracker is where it was."""
    from powervalve.model.held_dynamics import HeldDynamics
    from powervalve.model.integrate import integrator, rk4_step

    q = arm.configuration({"shoulder": 0.5, "wrist": -0.3})
    v = np.array([1.2, -0.7, 0.9])
    before = arm.rest_configuration(q)  # the system's tracker at this state
    fast, exact = HeldDynamics(arm, follow=True), HeldDynamics(arm)
    fast.start()
    fast.hold(np.array([-1.5, 1.0]))
    exact.hold(np.array([-1.5, 1.0]))
    step, got, want = integrator(arm.model), [], []
    x, y = q, v
    for _ in range(40):  # 40 steps of 25 ms: the shoulder travels about 0.5 rad
        got.append(fast.energy(x, y))
        x, y = rk4_step(arm.model, x, y, 0.025, fast.acceleration, fast.acceleration(x, y), step)
    np.testing.assert_array_equal(arm.rest_configuration(q), before)  # untouched by it
    x, y = q, v
    for _ in range(40):
        want.append(exact.energy(x, y))
        x, y = rk4_step(arm.model, x, y, 0.025, exact.acceleration, exact.acceleration(x, y), step)
    swing = np.ptp(want)
    assert swing > 1e-2
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * swing)


def test_a_hoist_moves_the_potential_but_not_the_equilibrium():
    """The hoisting crane: the hoist couples gravity (the rope's length changes U), but the
    payload hangs straight down at every length, so q_u* is fixed, found once, and E_u is
    the rest reference's, to the bit."""
    path = ROOT / "urdf" / "hoisting_tower_crane.urdf"
    unactuated = ["swing_radial", "swing_tangential"]
    default = pv.UnderactuatedSystem.from_urdf(path, unactuated)
    assert not default.gravity_separates and default.energy_reference == "equilibrium"
    assert "does not move" in default.energy_reference_why
    assert default.equilibrium_follower() is None  # nothing to track
    rest = pv.UnderactuatedSystem.from_urdf(path, unactuated, energy_reference="rest")
    rng = np.random.default_rng(8)
    for _ in range(5):
        q = pin.integrate(default.model, default.neutral(), rng.uniform(-0.4, 0.4, default.nv))
        v = rng.normal(size=default.nv)
        assert default.energy(q, v) == rest.energy(q, v)


def test_tracking_through_a_neutral_posture_stays_finite():
    """A passive joint whose axis the actuated one tilts: at the tilt where the axis is
    vertical, gravity does not hold it (∂g_u/∂q_u = 0, no equilibrium to follow). E_u stays
    finite and continuous there, and the valve runs through it."""
    from .conftest import inertial

    urdf = (
        '<robot name="tilt"><link name="base"/>'
        f'<link name="l1">{inertial(0.5, "0 0 -0.1", 0.01)}</link>'
        f'<link name="l2">{inertial(1.0, "0.3 0 0", 0.01)}</link>'
        '<joint name="tilt" type="revolute"><parent link="base"/><child link="l1"/>'
        '<origin xyz="0 0 0"/><axis xyz="1 0 0"/>'
        '<limit lower="-3" upper="3" effort="10" velocity="10"/></joint>'
        '<joint name="swing" type="revolute"><parent link="l1"/><child link="l2"/>'
        '<origin xyz="0 0 -0.2" rpy="0.6 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-3" upper="3" effort="0" velocity="10"/></joint></robot>'
    )
    system = pv.UnderactuatedSystem(pv.urdf.build_model(urdf), ["swing"], rest={"swing": -1.2})
    assert system.energy_reference == "equilibrium"  # stable at the neutral tilt
    energies = []
    for tilt in np.linspace(0.0, -1.2, 121):  # through -0.6, where the swing axis is vertical
        q = system.configuration({"tilt": float(tilt)})
        q[1] += 0.4
        energies.append(system.energy(q, np.array([0.0, 0.5])))
    assert np.all(np.isfinite(energies)) and min(energies) > -1e-9
    valve = pv.PowerValve(system, 0.01, 0.005)
    ref = pv.PDReference(system, [(0.0, {"tilt": -1.2})], kp=4.0, kd=4.0)
    tr = pv.rollout(valve, ref, system.neutral(), duration=3.0)
    assert np.all(np.isfinite(tr.energy)) and tr.energy.min() > -1e-9 * 0.01


def test_a_run_does_not_depend_on_the_runs_before_it_on_the_system():
    """A random chain of four passive joints (benchmarks/random_chains.py, generator b, seed
    33) whose equilibrium leaves its well within the first second of an unfiltered move (the
    tracker descends to another well). A second run on the same system starts at rest, as
    the first did, and repeats it bit for bit: each run follows the equilibrium afresh
    (before, it started 3.05 J above it, in the well the first run had left it in)."""
    model = pv.urdf.build_model((ROOT / "tests" / "data" / "folding_chain_33.urdf").read_text())
    system = pv.UnderactuatedSystem(model, ["j0", "j2", "j3", "j4"])
    assert system.equilibrium_moves
    q0 = system.neutral()
    targets = [(0.0, {"j1": -0.1728, "j5": -0.1410})]
    runs = [
        pv.rollout(pv.PowerValve(system, 1.0, 0.004, mode="none"),
                   pv.PDReference(system, targets, 7.43, 2.87, start=q0), q0, duration=1.0)
        for _ in range(2)
    ]  # fmt: skip
    assert runs[0].energy[0] == 0.0 and runs[0].energy.max() > 1.0
    np.testing.assert_array_equal(runs[1].energy, runs[0].energy)


def test_the_valve_stops_short_of_a_fold_of_the_equilibrium():
    """The same chain: its first move takes the equilibrium past a fold at t ≈ 0.2 s, where
    E_u, measured from the next well, jumps to 1.9 E_umax within one sample (the unfiltered
    run; before the fold check the default valve, which integrates P_u, crossed it without a
    report). The valve stops the actuated joints short of it, with and without limits, and
    says so (AT_FOLD, and the run's warning)."""
    model = pv.urdf.build_model((ROOT / "tests" / "data" / "folding_chain_33.urdf").read_text())
    system = pv.UnderactuatedSystem(model, ["j0", "j2", "j3", "j4"])
    q0 = system.neutral()

    def reference() -> pv.PDReference:
        return pv.PDReference(system, [(0.0, {"j1": -0.1728, "j5": -0.1410})], 7.43, 2.87, start=q0)

    limit = 1.6161  # J: as benchmarks/random_chains.py sets it for this chain
    free = pv.rollout(
        pv.PowerValve(system, limit, 0.004, mode="none"), reference(), q0, duration=1.0
    )
    assert free.peak_ratio > 2.0
    for accel in (3.0 * np.max(np.abs(free.a_ref), axis=0), None):
        valve = pv.PowerValve(system, limit, 0.004, acceleration_limit=accel)
        tr = pv.rollout(valve, reference(), q0, duration=1.0)
        assert tr.peak_ratio <= 1.0
        assert np.count_nonzero(tr.status == int(pv.ValveStatus.AT_FOLD)) > 100
        assert any("short of a fold" in w for w in trajectory_warnings(system, tr))


def test_evaluations_inside_equilibrium_kept_leave_the_tracker_where_it_was():
    """What plan_move does with its iterates: on the folding chain, E_u evaluated at a
    posture past the fold moves the system's tracker into the next well (E_u at rest is
    then 3 J); inside ``equilibrium_kept`` it does not."""
    model = pv.urdf.build_model((ROOT / "tests" / "data" / "folding_chain_33.urdf").read_text())
    system = pv.UnderactuatedSystem(model, ["j0", "j2", "j3", "j4"])
    q0, v0 = system.neutral(), np.zeros(system.nv)
    free = pv.rollout(pv.PowerValve(system, 1.0, 0.004, mode="none"),
                      pv.PDReference(system, [(0.0, {"j1": -0.1728, "j5": -0.1410})], 7.43,
                                     2.87, start=q0), q0, duration=0.4)  # fmt: skip
    past = free.q[-1]  # beyond the fold (the unfiltered run passes it at t ≈ 0.2 s)
    system.restart_equilibrium()
    with system.equilibrium_kept():
        system.energy(past, v0)
    assert system.energy(q0, v0) == 0.0
    system.energy(past, v0)
    assert system.energy(q0, v0) > 1.0
