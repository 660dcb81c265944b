"""Model-predictive replanning (``PlannedReference(replan=T, iterations=k)``): the shifted
warm start, nothing replanned while the plant is the model, the swing a plant that is not
the model leaves removed, the model a measured motion identifies, and the inputs checked."""

from __future__ import annotations

import numpy as np
import pytest

import powervalve as pv
from powervalve.model.identification import MotionRecord, identification, identify
from powervalve.model.uncertainty import ParameterBox, perturbed_system
from powervalve.plan.replanning import shifted
from powervalve.sim import metrics
from powervalve.sim.plants import ModelPlant

from .conftest import CRANE_UNACTUATED, CRANE_URDF, ROOT

LIMITS = {"slew": 0.873, "trolley": 0.8}  # the paper's PD's own peaks
MOVE_1 = {"slew": 0.4363323129985824, "trolley": 0.5}
BOX = {"payload": {"mass": (0.5, 1.5), "com_scale": (0.8, 1.2)}}


@pytest.fixture(scope="module")
def crane():
    return pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)


def _reference(crane, **kw):
    q0 = crane.configuration({"trolley": 0.1})
    return q0, pv.PlannedReference(
        crane, [(0.0, MOVE_1)], energy_limit=0.025, acceleration_limit=LIMITS, start=q0, **kw
    )


def test_the_warm_start_is_the_plan_from_now_on_then_rest(crane):
    q0 = crane.configuration({"trolley": 0.1})
    plan = pv.plan_move(crane, q0, None, MOVE_1, energy_limit=0.025, acceleration_limit=LIMITS,
                        horizon=3.2)  # fmt: skip
    assert plan.lower_bound == 0.0 and plan.longest_failed == 0.0  # no search: a fixed horizon
    a = plan.sampled_acceleration()  # 640 samples of 5 ms
    seed = shifted(plan, 0.5, 4.0)
    assert seed.duration == pytest.approx(4.0) and seed.a.shape == (800, 2)
    np.testing.assert_array_equal(seed.a[:540], a[100:])
    assert not np.any(seed.a[540:])
    short = shifted(plan, 1.0, 0.25)  # a horizon shorter than what is left: its start only
    np.testing.assert_array_equal(short.a, a[200:250])


def test_nothing_is_replanned_while_the_plant_is_the_model(crane):
    """On the model the motion never leaves its plan: the same run as without replanning."""
    q0, plain = _reference(crane)
    base = pv.rollout(pv.PowerValve(crane, 0.025, 0.005), plain, q0, duration=2.5)
    q0, mpc = _reference(crane, replan=0.2, iterations=2)
    tr = pv.rollout(pv.PowerValve(crane, 0.025, 0.005), mpc, q0, duration=2.5)
    assert len(mpc.plans) == 1 and not mpc.failed_replans
    np.testing.assert_array_equal(tr.q, base.q)


@pytest.mark.slow
def test_replanning_removes_the_swing_a_heavier_payload_leaves(crane):
    """Planned on the nominal crane, run on a payload 50 % heavier under the robust valve
    over the box: the plan alone leaves a swing at its goal; replanning from the measured
    state every 0.2 s with 3 SQP iterations removes it, within the bound on the plant."""
    plant = ModelPlant(perturbed_system(crane, {"payload": {"mass": 1.5}}))

    def run(**kw):
        q0, ref = _reference(crane, **kw)
        valve = pv.PowerValve(crane, 0.025, 0.005, uncertainty=BOX)
        return ref, pv.rollout(valve, ref, q0, duration=5.0, plant=plant)

    _, plain = run()
    ref, mpc = run(replan=0.2, iterations=3)
    assert plain.energy[-1] > 0.1 * 0.025
    assert len(ref.plans) > 1
    assert mpc.peak_ratio <= 1.0 + 1e-3 and mpc.cannot_hold_steps == 0
    assert mpc.energy[-1] < 1e-4 * 0.025
    assert np.abs(mpc.q[-1][crane.sqa] - [MOVE_1["slew"], MOVE_1["trolley"]]).max() < 1e-3


def test_replanning_inputs_are_checked(crane, tmp_path):
    with pytest.raises(pv.ConfigurationError, match="iterations goes with replan"):
        _reference(crane, iterations=2)
    with pytest.raises(pv.ConfigurationError, match="iterations must be None or an integer ≥ 1"):
        _reference(crane, replan=0.2, iterations=0)
    with pytest.raises(pv.ConfigurationError, match="replan must be positive"):
        _reference(crane, replan=-0.1)
    with pytest.raises(
        pv.ConfigurationError, match="unknown link 'paylod'.*did you mean 'payload'"
    ):
        _reference(crane, replan=0.2, iterations=2, identify={"paylod": {"mass": (0.5, 1.5)}})
    text = (ROOT / "examples" / "tower_crane_planned.toml").read_text()
    text = text.replace('"../urdf/tower_crane.urdf"', f'"{CRANE_URDF}"')
    path = tmp_path / "s.toml"
    path.write_text(
        text.replace('type = "planned"', 'type = "planned"\nreplan = 0.2\niterations = 3')
    )
    sc = pv.load_scenario(path)
    ref = sc.reference(sc.system())
    assert (sc.replan, sc.iterations) == (0.2, 3) and (ref.replan, ref.iterations) == (0.2, 3)
    mpc = pv.load_scenario(ROOT / "examples" / "tower_crane_mpc.toml")  # the bundled example
    ref = mpc.reference(mpc.system())
    assert (ref.replan, ref.iterations) == (0.2, 3) and ref.box == mpc.uncertainty
    path.write_text(text.replace('type = "planned"', 'type = "planned"\niterations = 3'))
    with pytest.raises(pv.ScenarioError, match="reference.iterations goes with reference.replan"):
        pv.load_scenario(path)
    tolerant = 'type = "planned"\ncertify_tolerance = 5e-4'
    path.write_text(text.replace('type = "planned"', tolerant))
    sc = pv.load_scenario(path)
    assert sc.certify_tolerance == 5e-4 and sc.reference(sc.system()).certify_tolerance == 5e-4
    path.write_text(text.replace('type = "planned"', 'type = "planned"\ncertify_tolerance = -1'))
    with pytest.raises(pv.ScenarioError, match="reference.certify_tolerance' must be a positive"):
        pv.load_scenario(path)
    with pytest.raises(pv.ConfigurationError, match="certify_tolerance must be positive"):
        _reference(crane, certify_tolerance=0.0)
    pd = 'type = "pd"\nreplan = 0.2'
    path.write_text(text.replace('type = "planned"\nobjective = "minimum_time"', pd))
    with pytest.raises(
        pv.ScenarioError, match='reference.replan goes with reference.type = "planned"'
    ):
        pv.load_scenario(path)


def _recorded(system, plant, seconds=1.0, noise=0.0):
    """The last ``seconds`` of a PD move of ``plant`` under its own valve, as a record of
    states measured with ``noise`` [m or rad] on q and 10 times that per second on v."""
    q0 = system.configuration({"trolley": 0.1})
    ref = pv.PDReference(plant, [(0.0, MOVE_1)], start=q0)
    tr = pv.rollout(pv.PowerValve(plant, 0.025, 0.005), ref, q0, duration=1.5)
    record = MotionRecord(0.005, round(seconds / 0.005))
    rng = np.random.default_rng(3)
    for q, v in zip(tr.q, tr.v, strict=True):
        record.add(q + rng.normal(0.0, noise, q.shape), v + rng.normal(0.0, 10 * noise, v.shape))
    return record


@pytest.mark.parametrize("rope", [0.87, 1.2])
def test_the_rope_is_identified_and_the_unobserved_mass_takes_its_worst_case(crane, rope):
    """Under prescribed accelerations a payload's mass scales M_ua, M_uu and g_u alike
    (eq. 7 cannot see it), its rope length sets the swing: the fit finds the rope, and the
    mass at the end of its range where the motion carries more energy."""
    box = ParameterBox.from_mapping(BOX)
    plant = perturbed_system(crane, {"payload": {"mass": 0.7, "com_scale": rope}})
    found = identify(crane, box, _recorded(crane, plant))
    assert found["payload"]["com_scale"] == pytest.approx(rope, abs=2e-3)
    assert found["payload"]["mass"] == 1.5
    # a record at rest observes nothing: the prior stays
    record = MotionRecord(0.005, 10)
    for _ in range(5):
        record.add(crane.configuration({"trolley": 0.3}), np.zeros(crane.nv))
    prior = {"payload": {"mass": 0.9, "com_scale": 1.1}}
    assert identify(crane, box, record, prior) == prior


def test_the_rope_is_identified_from_noisy_measurements(crane):
    """Position noise 1e-4 m (rad) and velocity noise 1e-3 per sample: the windows keep the
    fit within 2 % of the rope (per-sample differences put it at the box's edge)."""
    box = ParameterBox.from_mapping(BOX)
    plant = perturbed_system(crane, {"payload": {"com_scale": 1.1}})
    found = identify(crane, box, _recorded(crane, plant, noise=1e-4))
    assert found["payload"]["com_scale"] == pytest.approx(1.1, abs=0.02)


@pytest.mark.slow
def test_replanning_on_the_identified_rope_leaves_no_swing(crane):
    """Planned on the nominal crane, run on a rope 20 % longer: replanning on the model
    that the measured swing identifies ends the move at rest on the plant."""
    plant = ModelPlant(perturbed_system(crane, {"payload": {"com_scale": 1.2}}))
    q0, ref = _reference(crane, replan=0.2, iterations=3, identify=BOX)
    valve = pv.PowerValve(crane, 0.025, 0.005, uncertainty=BOX)
    tr = pv.rollout(valve, ref, q0, duration=5.0, plant=plant)
    assert ref.identified[-1]["payload"]["com_scale"] == pytest.approx(1.2, abs=2e-3)
    assert tr.peak_ratio <= 1.0 + 1e-3 and tr.cannot_hold_steps == 0
    assert tr.energy[-1] < 1e-4 * 0.025


@pytest.mark.parametrize("noise", [0.0, 1e-5, 1e-4])
def test_the_identified_interval_holds_the_rope_and_widens_with_the_noise(crane, noise):
    """The values the record cannot tell from the fit: an interval about it that holds the
    plant's rope, a few tenths of a percent wide without noise and wider with it; the mass,
    which the motion does not show, keeps its whole range. A record at rest keeps the prior."""
    box = ParameterBox.from_mapping(BOX)
    found = identification(crane, box, _recorded(crane, perturbed_system(crane, {"payload": {"mass": 0.7, "com_scale": 1.1}}), noise=noise))  # fmt: skip
    lo, hi = found.box.ranges["payload"]["com_scale"]
    assert lo <= 1.1 <= hi and lo <= found.point["payload"]["com_scale"] <= hi
    assert hi - lo <= {0.0: 4e-3, 1e-5: 1e-2, 1e-4: 0.1}[noise]
    assert hi - lo >= {0.0: 1e-3, 1e-5: 2e-3, 1e-4: 1e-2}[noise]
    assert found.box.ranges["payload"]["mass"] == (0.5, 1.5)
    still = MotionRecord(0.005, 40)
    q = crane.configuration({"trolley": 0.3})
    for _ in range(30):
        still.add(q, np.zeros(crane.nv))
    assert identification(crane, box, still, found.point, found.box) == found


@pytest.mark.slow
def test_robust_then_identified_replanning_ends_each_move_at_rest_on_a_plant_of_the_box():
    """examples/tower_crane_robust_mpc.toml (the robust example with replanning, so
    identification) on a plant inside the box (mass 0.7 kg, rope x 0.9): move 1 is planned
    robust; the replan after it, and move 2, on the model its swing identifies, judged over
    the box. Both moves settle within 2.5 s and leave at most 1e-4 E_umax 5 s after their
    start (the robust plans alone: 2.31 / 2.46 s and about 2e-3), without a CANNOT_HOLD
    sample."""
    sc = pv.load_scenario(ROOT / "examples" / "tower_crane_robust_mpc.toml")
    assert (sc.replan, sc.iterations) == (0.2, 3)
    system = sc.system()
    q0 = sc.initial_configuration(system)
    ref = sc.reference(system)
    plant = ModelPlant(perturbed_system(system, {"payload": {"mass": 0.7, "com_scale": 0.9}}))
    tr = pv.rollout(sc.valve(system), ref, q0, duration=sc.duration, plant=plant)
    start = {"slew": 0.0, "trolley": 0.1}
    assert max(metrics.settle_times(tr, sc.targets, start)) <= 2.5
    E = tr.energy / sc.energy_limit
    assert E[int(round(5.0 / sc.dt))] <= 1e-4 and E[int(round(12.0 / sc.dt))] <= 1e-4
    assert tr.peak_ratio <= 1.0 and tr.cannot_hold_steps == 0
    assert ref.identified[-1]["payload"]["com_scale"] == pytest.approx(0.9, abs=2e-3)


@pytest.mark.slow
def test_each_move_after_the_first_is_planned_on_the_model_the_last_move_identifies():
    """examples/tower_crane_mpc.toml (fixed 2.8 s moves, no replan needed after move 1: its
    robust plan leaves less than REST_ENERGY) on a plant of its box (mass 1.36 kg, rope
    x 1.017): the model is identified at the end of move 1's plan, and move 2 is planned on
    it. Identified only when a replan came, move 2 was planned robust, its swing replanned
    away after it in 5.9 s."""
    sc = pv.load_scenario(ROOT / "examples" / "tower_crane_mpc.toml")
    system = sc.system()
    q0 = sc.initial_configuration(system)
    ref = sc.reference(system)
    plant = ModelPlant(perturbed_system(system, {"payload": {"mass": 1.36, "com_scale": 1.017}}))
    tr = pv.rollout(sc.valve(system), ref, q0, duration=sc.duration, plant=plant)
    assert len(ref.plans) == 2 and ref.identified[0] is None  # move 1 robust, no replan
    assert ref.identified[1]["payload"]["com_scale"] == pytest.approx(1.017, abs=2e-3)
    assert max(metrics.settle_times(tr, sc.targets, {"slew": 0.0, "trolley": 0.1})) <= 2.7
    assert tr.energy[-1] <= 1e-5 * sc.energy_limit and tr.cannot_hold_steps == 0


def test_a_move_is_checked_on_the_identified_interval_only_where_it_is_narrow(crane):
    """With identify and uncertainty, a move's first plan after an identification: on the
    identified model, checked on the interval, where the interval narrows the rope to
    IDENTIFIED_WIDTH of the box; robust over the box where it does not (noisy sensors)."""
    from powervalve.model.identification import Identification
    from powervalve.sim.planned_reference import IDENTIFIED_WIDTH

    q0, ref = _reference(crane, replan=0.2, iterations=3, identify=BOX, uncertainty=BOX)
    point = {"payload": {"mass": 1.5, "com_scale": 1.1}}
    for width, checked in ((0.5 * IDENTIFIED_WIDTH, True), (2.0 * IDENTIFIED_WIDTH, False)):
        half = 0.5 * width * 0.4  # the box's rope range is 0.4 wide
        interval = {"payload": {"mass": (0.5, 1.5), "com_scale": (1.1 - half, 1.1 + half)}}
        ref._found = Identification(point, ParameterBox.from_mapping(interval))
        options = ref._bases(first=True)[0].options
        assert ("checked_over" in options) is checked
        assert (options.get("parameters") == point) is checked
        assert ("uncertainty" in options) is not checked
