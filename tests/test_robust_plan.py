"""Robust plans: one actuated motion for the model and every vertex of an uncertainty box.
The stacked state against each member alone, the rows against finite differences, and the
plan run on plants of the box (not members) under the robust valve."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import powervalve as pv
from powervalve.model.uncertainty import ParameterBox, perturbed_system
from powervalve.plan.action_models import RobustTargetModel
from powervalve.plan.backend import crocoddyl
from powervalve.plan.held_node import HeldAccelerationNode
from powervalve.plan.members import Members, same_motion
from powervalve.sim.plants import ModelPlant

from .conftest import ROOT, random_state
from .test_planner import LIMITS, MOVE_1, _analytic, _finite_differences

pytestmark = pytest.mark.xdist_group("robust_plan")  # one worker plans the shared moves
BOX = ParameterBox.from_mapping({"payload": {"mass": (0.5, 1.5), "com_scale": (0.8, 1.2)}})
E_MAX = 0.025


def test_a_payloads_mass_does_not_change_its_motion_its_rope_does(crane):
    light = perturbed_system(crane, {"payload": {"mass": 0.5}})
    longer = perturbed_system(crane, {"payload": {"com_scale": 1.2}})
    assert same_motion(crane, light)
    assert not same_motion(crane, longer)
    members = Members.of(crane, BOX)
    assert members.count == 3 and len(members.judges) == 4  # ropes 1, 0.8, 1.2; 4 vertices


def test_the_stacked_members_move_each_as_alone(crane):
    """One node on the stacked state: each member's slice of xnext is that member's own
    node's xnext (the stacked model's branches do not interact)."""
    members = Members.of(crane, BOX)
    ones = np.ones(crane.n_a)
    node = HeldAccelerationNode(members, crocoddyl.StateMultibody(members.model), 0.05, E_MAX,
                                ones, None, ones, 1e-2)  # fmt: skip
    rng = np.random.default_rng(2)
    q, v = random_state(crane, rng, 0.5)
    u = rng.uniform(-1, 1, crane.n_a)
    d = node.createData()
    node.calc(d, members.stack(q, v), u)
    for k, (member, qk, vk) in enumerate(members.split(np.array(d.xnext))):
        alone = HeldAccelerationNode(Members([member]), crocoddyl.StateMultibody(member.model),
                                     0.05, E_MAX, ones, None, ones, 1e-2)  # fmt: skip
        da = alone.createData()
        alone.calc(da, np.concatenate([q, v]), u)
        np.testing.assert_allclose(np.concatenate([qk, vk]), da.xnext, rtol=0, atol=1e-11)
        if k:
            assert (
                np.abs(vk - np.array(d.xnext)[members.count * crane.nq :][: crane.nv]).max() > 1e-4
            )
    # its energy rows: every judge at every member's state, in units of the bound
    expected = [m.energy(qk, vk) / E_MAX for _, qk, vk in members.split(members.stack(q, v))
                for m in members.judges]  # fmt: skip
    np.testing.assert_allclose(np.array(d.g)[: members.rows], expected, rtol=1e-10)


def test_robust_rows_match_finite_differences(crane):
    members = Members.of(crane, BOX)
    state = crocoddyl.StateMultibody(members.model)
    ones = np.ones(crane.n_a)
    node = HeldAccelerationNode(members, state, 0.05, E_MAX, ones, ones, ones, 1e-2)
    goal = crane.neutral()
    terminal = RobustTargetModel(members, state, [goal] * members.count, [0.0] * members.count,
                                 1e-5, E_MAX, 1.0)  # fmt: skip
    rng = np.random.default_rng(5)
    states = [random_state(crane, rng, 0.5) for _ in range(members.count)]  # one per member
    x = np.concatenate(
        [np.concatenate([q for q, _ in states]), np.concatenate([v for _, v in states])]
    )
    u = rng.uniform(-1, 1, crane.n_a)
    for model, uu in ((node, u), (terminal, np.zeros(crane.n_a))):
        for a, n in zip(_analytic(model, x, uu), _finite_differences(model, x, uu), strict=True):
            assert np.allclose(a, n, atol=1e-6 * (1 + np.abs(n).max())), np.abs(a - n).max()


@pytest.fixture(scope="module")
def robust_move(crane):
    q0 = crane.configuration({"trolley": 0.1})
    plans = {  # the nominal plan in minimum time (it rides the bound), the robust one in 2.6 s
        box: pv.plan_move(crane, q0, None, MOVE_1, energy_limit=E_MAX, acceleration_limit=LIMITS,
                          horizon=2.6 if box else None, uncertainty=BOX if box else None)
        for box in (False, True)
    }  # fmt: skip
    return q0, plans


@pytest.mark.parametrize(
    "plant",
    [
        {"payload": {"com_scale": 1.2}},
        {"payload": {"mass": 1.5}},
        {"payload": {"mass": 0.7, "com_scale": 0.9}},
    ],  # fmt: skip
    ids=["rope+20%", "payload+50%", "inside"],
)
def test_a_robust_plan_holds_the_bound_and_ends_near_rest_on_plants_of_the_box(
    crane, robust_move, plant
):
    """Planned on the nominal crane over BOX, run on a plant of the box that is not one of
    its members, under the robust valve: the bound holds, the valve has nothing to do, and
    the swing left is within 5e-3 E_umax. The plan made on the nominal model alone either
    leaves ten times more there or needs the valve (whose worst case over the box it
    exceeds)."""
    q0, plans = robust_move
    robust, nominal = plans[True], plans[False]
    assert robust.feasible and nominal.feasible
    assert len(robust.member_runs) == 3 and robust.energy_peak <= E_MAX
    truth = perturbed_system(crane, plant)
    left, active = {}, {}
    for name, plan in (("robust", robust), ("nominal", nominal)):
        valve = pv.PowerValve(crane, E_MAX, 0.005, uncertainty=BOX)
        tr = pv.rollout(valve, plan.reference(), q0, duration=plan.duration + 0.5,
                        plant=ModelPlant(truth))  # fmt: skip
        left[name], active[name] = tr.energy[-1] / E_MAX, bool(np.any(tr.active))
        if name == "robust":
            assert tr.peak_ratio <= 1.0
            assert left[name] <= 5e-3
            assert not np.any(tr.active)  # the valve passed the plan through
    assert active["nominal"] or left["robust"] < 0.1 * left["nominal"], (left, active)


def test_the_valve_over_the_box_passes_a_robust_plan_on_every_member(crane):
    """The paper's move 2, planned robust in minimum time (it rides the bound): at every
    sample of every member's motion, the valve over the box, told that the plan certifies
    what follows, passes the plan's acceleration through. The valve predicts each vertex's
    next sample under that vertex's own dynamics; a plan judged along the members' motions
    alone was changed there on 32 of the 520 samples of the short rope's motion, which
    ended its certificate on that plant (and, from a swinging start, cost 80 CANNOT_HOLD
    samples and left 0.34 E_umax of swing)."""
    q0 = crane.configuration({"slew": MOVE_1["slew"], "trolley": MOVE_1["trolley"]})
    plan = pv.plan_move(crane, q0, None, {"slew": 0.0, "trolley": 0.0}, energy_limit=E_MAX,
                        acceleration_limit=LIMITS, uncertainty=BOX)  # fmt: skip
    assert plan.feasible and plan.energy_peak <= E_MAX
    a = plan.sampled_acceleration()
    valve = pv.PowerValve(crane, E_MAX, 0.005, uncertainty=BOX)
    for run in plan.member_runs:
        changed = [k for k in range(len(a))
                   if valve.filter(run.q[k], run.v[k], a[k], certified=True).active]  # fmt: skip
        assert not changed, changed[:5]


def test_a_robust_scenario_with_limits_holds_between_the_box_s_models():
    """``[uncertainty]`` on a planned scenario with ``[limits]`` (the valve honours both),
    its first move over a fixed 2.6 s: the plan is robust, and on a plant between the box's models (rope × 0.9, mass 0.7 kg)
    it certifies the motion while the actuated joints follow it, so that the valve's
    braking guard does not fight it; the move ends near rest."""
    sc = pv.load_scenario(ROOT / "examples" / "tower_crane_robust_plan.toml")
    sc = dataclasses.replace(
        sc, targets=sc.targets[:1], duration=3.5, objective="fixed_horizon", horizon=2.6
    )
    system = sc.system()
    q0 = sc.initial_configuration(system)
    ref = sc.reference(system)
    plant = ModelPlant(perturbed_system(system, {"payload": {"mass": 0.7, "com_scale": 0.9}}))
    tr = pv.rollout(sc.valve(system), ref, q0, duration=sc.duration, plant=plant)
    assert len(ref.plans) == 1 and len(ref.plans[0].member_runs) == 3
    assert tr.peak_ratio <= 1.0 and tr.cannot_hold_steps == 0
    assert tr.energy[-1] <= 5e-3 * sc.energy_limit
    assert np.count_nonzero(tr.active) < 0.05 * tr.active.size


def test_the_bundled_mpc_example_plans_its_first_move_robust():
    """examples/tower_crane_mpc.toml: its first move, at its fixed horizon, planned robust
    over its box (its moves' horizon must leave the box's models room to end near rest)."""
    sc = pv.load_scenario(ROOT / "examples" / "tower_crane_mpc.toml")
    system = sc.system()
    ref = sc.reference(system)
    q0 = sc.initial_configuration(system)
    ref.observe(0.0, q0, np.zeros(system.nv))
    (plan,) = ref.plans
    assert plan.feasible and len(plan.member_runs) == 3
    assert plan.duration == pytest.approx(sc.horizon)


def test_the_valve_over_the_box_passes_a_plan_on_an_identified_model_judged_over_it(crane):
    """The paper's move 2 in minimum time on the model a record identified (rope x 0.9; the
    unobserved mass at its worst, 1.5 kg), judged over BOX as the valve over it measures
    E_u and checked on the rope's interval: the valve passes it through at every sample of
    every checked motion, and it ends at rest on each. The same move planned on that model
    alone rides that model's bound, above what the valve over the box allows."""
    point = {"payload": {"mass": 1.5, "com_scale": 0.9}}
    interval = {"payload": {"mass": (0.5, 1.5), "com_scale": (0.8985, 0.9015)}}
    q0 = crane.configuration({"slew": MOVE_1["slew"], "trolley": MOVE_1["trolley"]})
    goal = {"slew": 0.0, "trolley": 0.0}
    kw = dict(energy_limit=E_MAX, acceleration_limit=LIMITS, parameters=point)
    plan = pv.plan_move(crane, q0, None, goal, judged_over=BOX, checked_over=interval, **kw)
    alone = pv.plan_move(crane, q0, None, goal, **kw)
    assert plan.feasible and alone.feasible
    assert len(plan.member_runs) == 3  # the identified rope and its interval's two ends
    assert all(tr.energy[-1] - tr.energy.min() <= 2e-3 * E_MAX for tr in plan.member_runs)
    valve = pv.PowerValve(crane, E_MAX, 0.005, uncertainty=BOX)

    def changed(p, runs):
        a = p.sampled_acceleration()
        return sum(valve.filter(r.q[k], r.v[k], a[k], certified=True).active
                   for r in runs for k in range(len(a)))  # fmt: skip

    assert changed(plan, plan.member_runs) == 0
    assert changed(alone, [alone.resimulated]) > 0
    assert plan.duration < 2.45  # the robust plan over the whole box: 2.6 s


def test_a_certificate_as_wide_as_the_sensors_noise_keeps_a_robust_plan_through_it(
    crane, robust_move
):
    """The robust plan (2.6 s over BOX) on a plant inside the box (mass 0.7 kg, rope x 0.9)
    whose sensors add noise of 1e-5 on q and 1e-4 on v per sample, under the valve over the
    box with the actuators' limits. With the default tolerance (1e-6) the noise ends the
    plan's certificate at once, and the valve's braking guard fights the plan; with a
    tolerance of five times the velocity noise the certificate holds, the valve holds the
    bound without CANNOT_HOLD, and the move ends near rest."""
    from powervalve.sim.plants import Sensors

    q0, plans = robust_move
    plant = perturbed_system(crane, {"payload": {"mass": 0.7, "com_scale": 0.9}})
    out = {}
    for tolerance in (None, 5e-4):
        valve = pv.PowerValve(crane, E_MAX, 0.005, uncertainty=BOX, acceleration_limit=LIMITS)
        sensors = Sensors(position_noise=1e-5, velocity_noise=1e-4, seed=1)
        tr = pv.rollout(valve, plans[True].reference(certify_tolerance=tolerance), q0,
                        duration=3.5, plant=ModelPlant(plant, sensors=sensors))  # fmt: skip
        assert tr.peak_ratio <= 1.0
        out[tolerance] = (tr.cannot_hold_steps, tr.energy[-1] / E_MAX)
    assert out[None][0] > 0 and out[None][1] > 1e-2, out
    assert out[5e-4][0] == 0 and out[5e-4][1] < 1e-3, out
