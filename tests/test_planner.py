"""The move planner: its derivatives, its plans on the fine grid, and its bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import powervalve as pv
from powervalve.model.held_dynamics import HeldDynamics
from powervalve.model.integrate import rk4_step
from powervalve.plan.action_models import TargetAtRestModel
from powervalve.plan.backend import crocoddyl
from powervalve.plan.held_node import HeldAccelerationNode
from powervalve.plan.members import Members
from powervalve.sim import metrics

from .conftest import CRANE_UNACTUATED, CRANE_URDF, ROOT, cart_pendulum_urdf, random_state, write

LIMITS = {"slew": 0.873, "trolley": 0.8}  # the paper's PD's own peaks
MOVE_1 = {"slew": 0.4363323129985824, "trolley": 0.5}


@pytest.fixture(scope="module")
def crane_move(crane):
    """Move 1 of the paper's scenario, planned in minimum time."""
    q0 = crane.configuration({"trolley": 0.1})
    return q0, pv.plan_move(crane, q0, None, MOVE_1, energy_limit=0.025, acceleration_limit=LIMITS)


def _battery_system(name):
    return pv.load_scenario(ROOT / "examples" / "battery" / f"{name}.toml").system()


def _finite_differences(model, x, u, h=1e-6):
    """Central differences of (the dynamics, g) of an action model, on the manifold: xout of
    a differential one, xnext of an integrated one (as a tangent vector at the nominal)."""
    state = model.state
    integrated = isinstance(model, crocoddyl.ActionModelAbstract)
    nominal = model.createData()
    model.calc(nominal, x, u)

    def f(x, u):
        d = model.createData()
        model.calc(d, x, u)
        out = state.diff(nominal.xnext, d.xnext) if integrated else d.xout
        return np.atleast_1d(np.array(out, dtype=float)), np.atleast_1d(np.array(d.g, dtype=float))

    cols = []
    for i in range(state.ndx):
        dx = np.zeros(state.ndx)
        dx[i] = h
        (fp, gp), (fm, gm) = f(state.integrate(x, dx), u), f(state.integrate(x, -dx), u)
        cols.append(((fp - fm) / (2 * h), (gp - gm) / (2 * h)))
    Fx = np.stack([c[0] for c in cols], axis=1)
    Gx = np.stack([c[1] for c in cols], axis=1)
    cols = []
    for i in range(u.size):
        du = np.zeros(u.size)
        du[i] = h
        (fp, gp), (fm, gm) = f(x, u + du), f(x, u - du)
        cols.append(((fp - fm) / (2 * h), (gp - gm) / (2 * h)))
    return Fx, np.stack([c[0] for c in cols], axis=1), Gx, np.stack([c[1] for c in cols], axis=1)


def _analytic(model, x, u):
    d = model.createData()
    model.calc(d, x, u)
    model.calcDiff(d, x, u)
    ndx, ng = model.state.ndx, model.ng
    rows = ndx if isinstance(model, crocoddyl.ActionModelAbstract) else model.state.nv

    def shape(a, r, c):
        return np.array(a, dtype=float).reshape(r, c)  # eigenpy hands n×1 back as 1-D

    return (shape(d.Fx, rows, ndx), shape(d.Fu, rows, model.nu), shape(d.Gx, ng, ndx),
            shape(d.Gu, ng, model.nu))  # fmt: skip


@pytest.mark.parametrize("name", ["tower_crane", "pendubot", "cart_pendulum", "overhead_crane_3d"])
def test_derivatives_match_finite_differences(name, crane):
    """A node's dynamics (eq. 7 over node_dt), energy, acceleration and velocity rows against
    central differences, at random states: a crane, a coupled potential (pendubot,
    n_a = 1), a continuous joint."""
    system = crane if name == "tower_crane" else _battery_system(name)
    state = crocoddyl.StateMultibody(system.model)
    ones = np.ones(system.n_a)
    model = HeldAccelerationNode(Members([system]), state, 0.02, 1.0, ones, ones, ones, 1e-2)
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, v = random_state(system, rng, 0.6)
        x, u = np.concatenate([q, v]), rng.uniform(-1, 1, system.n_a)
        for a, n in zip(_analytic(model, x, u), _finite_differences(model, x, u), strict=True):
            assert np.allclose(a, n, atol=1e-6 * (1 + np.abs(n).max())), np.abs(a - n).max()


@pytest.mark.parametrize(
    "name", ["tower_crane", "pendubot", "pendubot_armature", "cart_pendulum", "overhead_crane_3d"]
)
def test_a_node_is_eq7_under_gravity_held_over_node_dt(name, crane):
    """A node's next state (crocoddyl's forward dynamics on the armature, RK4 in C++) is
    the valve's RK4 of eq. (7) over node_dt (HeldDynamics, in Python), gravity included:
    at rest away from the hanging posture the unactuated joints fall. The joints' own
    armature (here the pendubot's) is kept."""
    system = crane if name == "tower_crane" else _battery_system(name.removesuffix("_armature"))
    if name.endswith("_armature"):
        system.model.armature = np.full(system.nv, 0.04)
    state = crocoddyl.StateMultibody(system.model)
    ones = np.ones(system.n_a)
    node = HeldAccelerationNode(Members([system]), state, 0.02, 1.0, None, None, ones, 1e-2)
    held = HeldDynamics(system)
    rng = np.random.default_rng(11)
    for k in range(4):
        q, v = random_state(system, rng, 0.6)
        v = v if k else np.zeros(system.nv)  # the first at rest: gravity alone moves it
        u = rng.uniform(-1, 1, system.n_a)
        d = node.createData()
        node.calc(d, np.concatenate([q, v]), u)
        held.hold(u)
        qn, vn = rk4_step(system.model, q, v, 0.02, held.acceleration, held.acceleration(q, v))
        xn = np.array(d.xnext)
        scale = 1.0 + np.abs(vn).max()
        np.testing.assert_allclose(xn[: system.nq], qn, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(xn[system.nq :], vn, rtol=0, atol=1e-10 * scale)
        if k == 0:
            assert np.abs(vn[system.idx_u]).max() > 1e-3  # it fell


def test_terminal_rows_match_finite_differences():
    """The terminal rows, with a free unactuated direction (a horizontal passive elbow:
    its velocity row) and with a gravity-held one (the cart-pendulum: its position row)."""
    for name in ("passive_elbow_arm", "cart_pendulum"):
        system = _battery_system(name)
        state = crocoddyl.StateMultibody(system.model)
        from powervalve.plan.goal import rest_posture

        goal, held = rest_posture(system, system.neutral())
        model = TargetAtRestModel(system, state, goal, held)
        q, v = random_state(system, np.random.default_rng(3), 0.5)
        x = np.concatenate([q, v])
        _, _, Gx, _ = _analytic(model, x, np.zeros(system.n_a))
        _, _, nGx, _ = _finite_differences(model, x, np.zeros(system.n_a))
        assert np.allclose(Gx, nGx, atol=1e-6), name
        assert model.ng == 2 * (system.n_a + held.shape[0]) + system.n_u - held.shape[0]


def test_the_horizontal_passive_elbow_arm_is_planned_to_rest():
    """The battery's passive elbow (no gravity on the joints: the elbow may end at any angle,
    at rest), its first move in minimum time within its limits: feasible on the fine grid,
    the elbow at rest at the end. With rest as the row E_u ≤ slack there, whose gradient
    M_uu v_u vanishes with v_u, the solver stalled at an elbow speed of 0.1-0.4 rad/s on
    every horizon tried. Its search's growth fails cold (from a quintic or a failed try)
    up to 9.45 s; stepping down from the first feasible plan, each try warm from the last,
    finds a move within one node of a warm failure, far below (the cold bracket: 9.50 s)."""
    sc = pv.load_scenario(ROOT / "examples" / "battery" / "planned" / "passive_elbow_arm.toml")
    system = sc.system()
    q0 = sc.initial_configuration(system)
    plan = pv.plan_move(system, q0, None, sc.targets[0][1], energy_limit=sc.energy_limit,
                        acceleration_limit=sc.acceleration_limit, sample_dt=sc.dt)  # fmt: skip
    assert plan.feasible, plan.status
    tr = plan.resimulated
    assert tr.peak_ratio <= 1.0
    assert np.abs(tr.v[-1]).max() < 1e-4
    assert plan.residual_energy <= 1e-4 * sc.energy_limit
    assert plan.duration < 7.0 and plan.duration - plan.longest_failed == pytest.approx(0.05)


@pytest.mark.slow
def test_the_passive_elbows_second_move_is_within_one_node_of_its_shortest():
    """Move 2 of the passive elbow, from rest where move 1 leaves the elbow (at -1.675 rad,
    not the plan's rest posture). The search returned 10.60 s while a fixed 8.0 s converged
    cold: CSQP stopped at its KKT tolerance on iterates the check refused, the bisection's
    last failure started from a plan three nodes longer, and the fine grid refused the
    nodes' shortest plans. Now it is within one node of a failure warm from the plan one
    node longer. (On this chain feasibility is not monotone in the horizon: from other
    elbow angles a fixed horizon of 100 iterations converged up to three nodes shorter.)"""
    sc = pv.load_scenario(ROOT / "examples" / "battery" / "planned" / "passive_elbow_arm.toml")
    system = sc.system()
    q = system.configuration({"shoulder": 1.2, "elbow": -1.675, "wrist": -0.8})
    plan = pv.plan_move(system, q, None, sc.targets[1][1], energy_limit=sc.energy_limit,
                        acceleration_limit=sc.acceleration_limit, sample_dt=sc.dt)  # fmt: skip
    assert plan.feasible and plan.resimulated.peak_ratio <= 1.0
    assert np.abs(plan.resimulated.v[-1]).max() < 1e-4
    assert plan.duration <= 7.0  # 10.60 s before
    assert plan.duration - plan.longest_failed == pytest.approx(plan.node_dt)


def test_a_solve_stopped_at_its_tolerance_goes_on_tighter():
    """CSQP stops where its KKT criterion meets its tolerance; where the plan's check
    refuses that iterate, the next chunk runs to a tolerance ten times tighter, down to a
    floor; a solve stopped otherwise (a failed line search: KKT above the tolerance) ends."""
    from types import SimpleNamespace

    from powervalve.plan.planner_tuning import MIN_TERMINATION_TOLERANCE, TIGHTENING
    from powervalve.plan.solver import tightened

    solver = SimpleNamespace(KKT=8e-6, termination_tolerance=1e-5)
    assert tightened(solver)  # type: ignore[arg-type]
    assert solver.termination_tolerance == pytest.approx(1e-5 / TIGHTENING)
    assert not tightened(SimpleNamespace(KKT=2e-5, termination_tolerance=1e-5))  # type: ignore[arg-type]
    floor = SimpleNamespace(KKT=0.0, termination_tolerance=MIN_TERMINATION_TOLERANCE)
    assert not tightened(floor)  # type: ignore[arg-type]


def test_minimum_time_crane_move_meets_the_bound_and_ends_at_rest(crane_move, crane):
    q0, plan = crane_move
    assert plan.status is pv.PlanStatus.CONVERGED and plan.feasible
    tr = plan.resimulated  # the fine grid: held a_a per sample, RK4 substeps
    assert tr.peak_ratio <= 1.0
    assert plan.energy_peak == pytest.approx(tr.peak_energy)
    # the terminal constraint was honoured: no swing left, the target reached at rest
    assert plan.residual_energy <= 1e-4 * 0.025
    assert np.allclose(pin.difference(crane.model, plan.goal, tr.q[-1]), 0.0, atol=1e-4)
    assert np.abs(tr.v[-1]).max() < 1e-4
    assert np.all(np.abs(plan.a) <= np.array([0.873, 0.8]) + 1e-12)
    # minimum time: shorter than what the acceleration limits allow with a quintic
    assert 1.41 < plan.duration < 2.2
    # what the search reports: the limits' own bound (bang-bang on either joint: 2 sqrt(d / A)
    # with d / A = 0.5 s²), and a horizon it failed at, within one node of the plan's
    assert plan.lower_bound == pytest.approx(2.0 * math.sqrt(0.5), rel=1e-6)
    assert plan.lower_bound < plan.longest_failed < plan.duration
    assert plan.duration - plan.longest_failed <= plan.node_dt + 1e-12


def test_a_short_move_under_a_tight_bound_waits_for_the_swing(crane):
    """1 cm of trolley at 5 m/s² under E_umax = 1e-6 J: the limits' bound is 0.09 s and
    twenty times it (the search's old cap) 1.8 s, about one swing period (1.42 s); the
    move needs longer. The search's default cap also covers ten swing periods, and the
    move is planned, holding the bound on the fine grid, instead of INFEASIBLE."""
    from powervalve.plan.inputs import slowest_period

    q0 = crane.neutral()
    q0[crane.model.joints[crane.model.getJointId("trolley")].idx_q] = 0.1
    plan = pv.plan_move(crane, q0, None, {"trolley": 0.11}, energy_limit=1e-6,
                        acceleration_limit={"slew": 0.873, "trolley": 5.0}, sample_dt=0.005)  # fmt: skip
    assert plan.feasible, plan.status
    assert plan.duration > 20.0 * plan.lower_bound
    assert plan.duration < 10.0 * slowest_period(crane, plan.goal)
    assert plan.resimulated.peak_ratio <= 1.0
    assert plan.duration - plan.longest_failed == pytest.approx(plan.node_dt)


def test_minimum_time_checks_its_choice_on_the_fine_grid(crane, monkeypatch):
    """The search judges its tries on the nodes alone; on 0.2 s nodes, whose RK4 the fine
    grid disagrees with, its choice fails on the fine grid, and the plan it returns is
    one that holds there and ends at the target at rest."""
    from powervalve.plan.move_problem import MoveProblem

    checks: list[tuple[bool, bool]] = []  # (on the fine grid, converged) per check
    check = MoveProblem.check

    def spy(self, attempt, bound, fine=True):  # type: ignore[no-untyped-def]
        out = check(self, attempt, bound, fine)
        checks.append((fine, out.status is pv.PlanStatus.CONVERGED))
        return out

    monkeypatch.setattr(MoveProblem, "check", spy)
    q0 = crane.configuration({"trolley": 0.1})
    plan = pv.plan_move(crane, q0, None, MOVE_1, energy_limit=0.025, acceleration_limit=LIMITS,
                        node_dt=0.2)  # fmt: skip
    assert plan.feasible and plan.resimulated.peak_ratio <= 1.0
    tr = plan.resimulated
    assert np.allclose(pin.difference(crane.model, plan.goal, tr.q[-1]), 0.0, atol=1e-3)
    assert np.abs(tr.v[-1][crane.sa]).max() < 1e-6 and plan.residual_energy <= 1e-4 * 0.025
    # a choice converged on the nodes, then the fine grid's verdict against it
    first_fine = next(i for i, (fine, _) in enumerate(checks) if fine)
    assert (False, True) in checks[:first_fine] and checks[first_fine] == (True, False)
    assert (True, True) in checks[first_fine:]


def test_fine_grid_agrees_with_the_nodes(crane_move):
    """The planner's RK4 nodes (50 ms apart) and the fine-grid simulation of the same
    accelerations (5 ms samples, 3 RK4 substeps) agree to RK4's error (1e-5 measured)."""
    _, plan = crane_move
    per = int(round(plan.node_dt / plan.sample_dt))
    fine = plan.resimulated
    assert per > 1
    assert np.allclose(fine.q[::per], plan.q, atol=5e-5)
    assert np.allclose(fine.v[::per], plan.v, atol=2e-4)
    assert np.allclose(fine.energy[::per], plan.energy, atol=2e-4 * 0.025)


def test_swing_stays_at_rest_after_the_plan(crane_move, crane):
    """After the plan ends, the PD tail holds the target and no swing appears: a terminal
    constraint the solver silently ignored would leave it swinging."""
    q0, plan = crane_move
    valve = pv.PowerValve(crane, 0.025, 0.005)
    tr = pv.rollout(valve, plan.reference(), q0, duration=plan.duration + 3.0)
    assert tr.energy[-1] <= 1e-4 * 0.025
    assert tr.peak_ratio <= 1.0
    assert not tr.active.any()  # the valve had nothing to do on the model


def test_fixed_horizon_plan(crane):
    q0 = crane.configuration({"trolley": 0.1})
    plan = pv.plan_move(
        crane, q0, None, MOVE_1, energy_limit=0.025, acceleration_limit=LIMITS, horizon=3.2
    )
    assert plan.feasible and plan.duration == pytest.approx(3.2)
    assert plan.resimulated.peak_ratio <= 1.0 and plan.residual_energy <= 1e-4 * 0.025
    # the solver's states, read as its docstring says: they start at q0, at rest, and end
    # where the plan's own rollout ends (to the solver's gaps)
    xs = np.array(list(plan.solver.xs))
    np.testing.assert_array_equal(xs[0], np.concatenate((q0, np.zeros(crane.nv))))
    np.testing.assert_allclose(xs[-1], np.concatenate((plan.q[-1], plan.v[-1])), atol=1e-4)


def test_continuous_joint_chain(tmp_path):
    """A pendulum on a continuous joint (nq = 2, nv = 1) on a cart."""
    system = pv.UnderactuatedSystem.from_urdf(write(tmp_path, cart_pendulum_urdf()), ["pendulum"])
    q0 = system.configuration({"cart": 0.0})
    plan = pv.plan_move(system, q0, None, {"cart": 0.6}, energy_limit=0.01, acceleration_limit=3.0)
    assert plan.feasible
    assert plan.resimulated.peak_ratio <= 1.0
    assert plan.residual_energy <= 1e-4 * 0.01
    cos_sin = plan.resimulated.q[-1, 1:3]
    assert np.allclose(cos_sin, [1.0, 0.0], atol=1e-4)  # hanging straight down again


def test_paper_scenario_planned(crane):
    """The planned paper scenario under the default valve: both moves settled within 2 s,
    the bound held on the fine grid, no swing at the end, |a| within the limits."""
    scenario = pv.load_scenario(ROOT / "examples" / "tower_crane_planned.toml")
    tr = pv.simulate(scenario)
    q0 = scenario.initial_configuration(crane)
    start = {"slew": float(q0[0]), "trolley": float(q0[1])}
    settle = metrics.settle_times(tr, scenario.targets, start)
    assert max(settle) <= 2.0, settle
    assert tr.peak_ratio <= 1.0
    assert tr.energy[-1] <= 1e-6
    assert np.all(np.abs(tr.a[:, :2]) <= np.array([0.873, 0.8]) + 1e-12)
    assert (
        tr.plan_status == ["converged", "converged"] and tr.plan_iterations > 0 and tr.plan_time > 0
    )


@pytest.mark.slow
def test_planned_reference_under_the_valve_on_a_longer_rope(tmp_path):
    """Planned on the nominal crane, run on a crane whose rope is 20 % longer: the plan
    alone would break the bound; the valve on top holds it."""
    text = CRANE_URDF.read_text()
    head, tail = text.split('<link name="payload">')
    longer = write(
        tmp_path, head + '<link name="payload">' + tail.replace('xyz="0 0 -0.5"', 'xyz="0 0 -0.6"')
    )
    model = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)
    plant = pv.UnderactuatedSystem.from_urdf(longer, CRANE_UNACTUATED)
    q0 = model.configuration({"trolley": 0.1})
    ref = pv.PlannedReference(model, [(0.0, MOVE_1)], energy_limit=0.025, acceleration_limit=LIMITS)
    bare = pv.rollout(pv.PowerValve(plant, 0.025, 0.005, mode="none"), ref, q0, duration=4.0)
    ref = pv.PlannedReference(model, [(0.0, MOVE_1)], energy_limit=0.025, acceleration_limit=LIMITS)
    guarded = pv.rollout(pv.PowerValve(plant, 0.025, 0.005), ref, q0, duration=4.0)
    assert bare.peak_ratio > 1.0
    assert guarded.peak_ratio <= 1.0
    assert guarded.plan_status == ["converged"]
    # replanning from the measured state: the swing the first plan leaves on this plant
    ref = pv.PlannedReference(
        model, [(0.0, MOVE_1)], energy_limit=0.025, acceleration_limit=LIMITS, replan=0.5
    )
    replanned = pv.rollout(pv.PowerValve(plant, 0.025, 0.005), ref, q0, duration=4.0)
    assert replanned.peak_ratio <= 1.0 and replanned.cannot_hold_steps == 0
    assert len(ref.plans) > 1 and replanned.plan_status.count("converged") == len(ref.plans)
    assert replanned.energy[-1] < 0.1 * guarded.energy[-1]


# ---------------------------------------------------------------------- bad requests
def test_bad_requests_raise(crane):
    q0 = crane.configuration({"trolley": 0.1})
    kw = dict(energy_limit=0.025, acceleration_limit=LIMITS)
    with pytest.raises(pv.PlanError, match="horizon must be a positive"):
        pv.plan_move(crane, q0, None, MOVE_1, horizon=0.0, **kw)
    with pytest.raises(pv.PlanError, match="horizon must be a positive"):
        pv.plan_move(crane, q0, None, MOVE_1, horizon=-1.0, **kw)
    with pytest.raises(pv.PlanError, match=r"needs \[limits\] acceleration"):
        pv.plan_move(crane, q0, None, MOVE_1, energy_limit=0.025, acceleration_limit=None)
    with pytest.raises(pv.ConfigurationError, match="acceleration_limit must be positive"):
        pv.plan_move(
            crane,
            q0,
            None,
            MOVE_1,
            energy_limit=0.025,
            acceleration_limit={"slew": -1.0, "trolley": 0.8},
        )
    with pytest.raises(pv.ConfigurationError, match="energy_limit must be positive"):
        pv.plan_move(crane, q0, None, MOVE_1, energy_limit=0.0, acceleration_limit=LIMITS)
    with pytest.raises(pv.UnknownJointError, match="did you mean 'trolley'"):
        pv.plan_move(crane, q0, None, {"trolly": 0.5}, **kw)
    with pytest.raises(
        pv.JointError, match="'swing_radial' is unactuated and cannot have a target"
    ):
        pv.plan_move(crane, q0, None, {"swing_radial": 0.1}, **kw)
    with pytest.raises(pv.ConfigurationError, match="no value for actuated joint"):
        pv.plan_move(crane, q0, None, MOVE_1, energy_limit=0.025, acceleration_limit={"slew": 1.0})
    lo, hi = crane.model.lowerPositionLimit[1], crane.model.upperPositionLimit[1]
    with pytest.raises(pv.PlanError, match="outside the joint's limits"):
        pv.plan_move(crane, q0, None, {"slew": 0.0, "trolley": float(hi) + 1.0}, **kw)
    assert lo < 0.5 < hi
    bad = q0.copy()
    bad[0] = math.nan
    with pytest.raises(pv.NonFiniteError):
        pv.plan_move(crane, bad, None, MOVE_1, **kw)
    with pytest.raises(pv.ShapeError):
        pv.plan_move(
            crane, q0, None, MOVE_1, energy_limit=0.025, acceleration_limit=[1.0, 2.0, 3.0]
        )


def test_an_energy_limit_too_tight_to_move_is_reported(crane):
    """No plan within the search's cap: a reported status, and a clear error from the
    planned reference; never a silent bad plan."""
    q0 = crane.configuration({"trolley": 0.1})
    plan = pv.plan_move(
        crane,
        q0,
        None,
        {"trolley": 0.3},
        energy_limit=1e-9,
        acceleration_limit=0.8,
        max_horizon=4.0,
    )
    assert plan.status is pv.PlanStatus.INFEASIBLE and not plan.feasible
    assert plan.duration <= 4.0
    with pytest.raises(pv.PlanError, match="not feasible"):
        plan.reference()
    ref = pv.PlannedReference(crane, [(0.0, {"trolley": 0.3})], energy_limit=1e-9, acceleration_limit=0.8,
                              max_horizon=4.0)  # fmt: skip
    with pytest.raises(
        pv.PlanError, match=r"move 1 \(at t = 0 s\) could not be planned: infeasible"
    ):
        pv.rollout(pv.PowerValve(crane, 1e-9, 0.005), ref, q0, duration=1.0)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ("[reference]\nkp", "reference.type must be one of"),
        ("[valve]", "a minimum-time plan needs [limits] acceleration"),
        ("[valve]", "needs reference.horizon"),
        ("[valve]", "'limits.acceleration.slew' must be a positive finite number"),
        ("[valve]", "reference.horizon goes with reference.type"),
    ],
)
def test_scenario_errors(tmp_path, edit, message):
    text = (
        (ROOT / "examples" / "tower_crane_paper.toml")
        .read_text()
        .replace('"../urdf/', f'"{ROOT}/urdf/')
    )
    replacements = {
        "reference.type must be one of": text.replace(
            "[reference]", '[reference]\ntype = "optimal"'
        ),
        "a minimum-time plan needs [limits] acceleration": text.replace(
            "[reference]", '[reference]\ntype = "planned"'
        ),
        "needs reference.horizon": text.replace(
            "[reference]", '[reference]\ntype = "planned"\nobjective = "fixed_horizon"'
        ),
        "'limits.acceleration.slew' must be a positive finite number": text
        + "\n[limits]\nacceleration = { slew = -1.0, trolley = 0.8 }\n",
        "reference.horizon goes with reference.type": text.replace(
            "[reference]", "[reference]\nhorizon = 3.0"
        ),
    }
    p = write(tmp_path, replacements[message], "s.toml")
    with pytest.raises(pv.ScenarioError) as err:
        pv.load_scenario(p)
    assert message in str(err.value)


def test_plan_certificate_holds_only_on_the_plan(crane_move):
    q0, plan = crane_move
    ref = plan.reference()
    tr = plan.resimulated
    k = len(tr.t) // 2
    assert ref.certified_limit(0.0, q0, np.zeros(4)) == 0.025
    assert ref.certified_limit(tr.t[k], tr.q[k], tr.v[k]) == 0.025
    moved = tr.q[k].copy()
    moved[2] += 1e-4  # the swing is not where the plan has it
    assert ref.certified_limit(tr.t[k], moved, tr.v[k]) is None
    assert ref.certified_limit(plan.duration + 1.0, plan.goal, np.zeros(4)) is None  # after it


def test_a_plan_certifies_the_energy_of_its_own_model_only(crane, crane_move):
    """A payload 50 % heavier follows the plan's accelerations exactly (its states pass the
    certificate's check) with 1.5 times the plan's E_u: a valve on that plant, within the
    plan's limits, must not waive its braking lookahead for the plan's certificate. It did:
    from 0.29 s on it could not hold the bound (58 CANNOT_HOLD samples), and reached
    1.50 E_umax within 1.5 s."""
    from powervalve.model.uncertainty import perturbed_system
    from powervalve.sim.plants import ModelPlant

    q0, plan = crane_move
    heavy = perturbed_system(crane, {"payload": {"mass": 1.5}})
    assert crane.same_energy(pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED))
    assert not crane.same_energy(heavy)
    # the crane's payload hangs at its rest posture: "equilibrium" measures the same E_u
    assert crane.same_energy(crane.with_energy_reference("equilibrium"))
    assert not crane.same_energy(pv.UnderactuatedSystem.from_urdf(CRANE_URDF, ["swing_radial"]))
    ref = plan.reference()
    assert ref.certifies((crane,)) and not ref.certifies((heavy,))
    limits = np.array([LIMITS[j] for j in crane.actuated])
    valve = pv.PowerValve(heavy, 0.025, plan.sample_dt, acceleration_limit=limits)
    tr = pv.rollout(valve, ref, q0, duration=1.5)
    assert tr.energy_peak.max() <= 0.025 * (1 + 1e-3) and tr.cannot_hold_steps == 0
    # a valve over a box that holds the heavy payload bounds the box's vertex models, which
    # a plan on the nominal model does not certify (it reached 1.50 E_umax the same way)
    box = pv.PowerValve(crane, 0.025, plan.sample_dt, acceleration_limit=limits,
                        uncertainty={"payload": {"mass": (0.5, 1.5)}})  # fmt: skip
    assert not ref.certifies(box.models)
    tr = pv.rollout(box, ref, q0, duration=1.5, plant=ModelPlant(heavy))
    assert tr.energy_peak.max() <= 0.025 * (1 + 1e-3) and tr.cannot_hold_steps == 0


@pytest.mark.slow
def test_certified_plan_on_a_coupled_chain():
    """The pendubot (U couples q_a and q_u): the default valve's braking lookahead assumes
    a brake follows each step, and braking a plan that rides the bound mid-move would break
    it; a plan the motion still follows certifies what follows instead. Without that, the
    valve's fallback turned this run into 2.16x the limit."""
    scenario = pv.load_scenario(ROOT / "examples" / "battery" / "planned" / "pendubot.toml")
    system = scenario.system()
    tr = pv.simulate(scenario)
    assert tr.peak_ratio <= 1.0 and tr.cannot_hold_steps == 0
    q0 = scenario.initial_configuration(system)
    settle = metrics.settle_times(tr, scenario.targets, {"shoulder": float(q0[0])})
    # the default valve alone: 2.51 s and 2.84 s (on the rest energy, which let the swing
    # end at -8.8 E_umax: 1.77 s and 11.30 s); the plan ends at rest about its equilibrium
    assert max(settle) < 2.5
    assert abs(tr.energy[-1]) < 1e-4 * scenario.energy_limit


def test_rollout_takes_the_system_from_the_valve(crane):
    q0 = crane.configuration({"trolley": 0.1})
    valve = pv.PowerValve(crane, 0.025, 0.005)
    tr = pv.rollout(valve, lambda t, qa, va: np.array([0.1, 0.2]), q0, duration=0.2)
    assert tr.q.shape == (41, crane.nq)
    with pytest.raises(pv.ConfigurationError, match="rollout's first argument is the valve"):
        pv.rollout(crane, valve, lambda t, qa, va: np.zeros(2), q0, duration=0.2)  # the old form


def test_an_error_inside_the_model_is_a_plan_error_not_an_abort(crane, monkeypatch):
    """crocoddyl calls the model from C++, where an escaping exception would abort the
    process: the model records it and the planner raises it as a PlanError."""

    def broken(self, data, x, u):
        raise ZeroDivisionError("a bug in the derivatives")

    monkeypatch.setattr(HeldAccelerationNode, "_calc_diff", broken)
    q0 = crane.configuration({"trolley": 0.1})
    with pytest.raises(
        pv.PlanError, match="model failed: ZeroDivisionError: a bug in the derivatives"
    ):
        pv.plan_move(
            crane, q0, None, MOVE_1, energy_limit=0.025, acceleration_limit=LIMITS, horizon=2.0
        )


def test_verbose_prints_the_solver_iterations(crane, capfd):
    """``verbose=True`` prints mim-solvers' iteration table (from C++, on file descriptor 1);
    without it nothing is printed."""
    q0 = crane.configuration({"trolley": 0.1})
    kwargs = dict(energy_limit=0.025, acceleration_limit=LIMITS, horizon=3.2)
    pv.plan_move(crane, q0, None, MOVE_1, **kwargs)
    assert "QP iters" not in capfd.readouterr().out
    pv.plan_move(crane, q0, None, MOVE_1, verbose=True, **kwargs)
    out = capfd.readouterr().out
    assert "QP iters" in out and "merit" in out
