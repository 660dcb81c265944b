"""Model-predictive replanning (``PlannedReference(replan=T, iterations=k)``): the shifted
warm start, nothing replanned while the plant is the model, the swing a plant that is not
the model leaves removed, and its inputs checked."""

from __future__ import annotations

import numpy as np
import pytest

import powervalve as pv
from powervalve.model.uncertainty import perturbed_system
from powervalve.plan.replanning import shifted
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
    with pytest.raises(pv.ConfigurationError, match="iterations must be an integer ≥ 1"):
        _reference(crane, replan=0.2, iterations=0)
    with pytest.raises(pv.ConfigurationError, match="replan must be positive"):
        _reference(crane, replan=-0.1)
    text = (ROOT / "examples" / "tower_crane_planned.toml").read_text()
    text = text.replace('"../urdf/tower_crane.urdf"', f'"{CRANE_URDF}"')
    path = tmp_path / "s.toml"
    path.write_text(
        text.replace('type = "planned"', 'type = "planned"\nreplan = 0.2\niterations = 3')
    )
    sc = pv.load_scenario(path)
    ref = sc.reference(sc.system())
    assert (sc.replan, sc.iterations) == (0.2, 3) and (ref.replan, ref.iterations) == (0.2, 3)
    path.write_text(text.replace('type = "planned"', 'type = "planned"\niterations = 3'))
    with pytest.raises(pv.ScenarioError, match="reference.iterations goes with reference.replan"):
        pv.load_scenario(path)
    pd = 'type = "pd"\nreplan = 0.2'
    path.write_text(text.replace('type = "planned"\nobjective = "minimum_time"', pd))
    with pytest.raises(
        pv.ScenarioError, match='reference.replan goes with reference.type = "planned"'
    ):
        pv.load_scenario(path)
