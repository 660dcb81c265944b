"""The uncertainty box: perturbed models against URDFs edited by hand, the vertex bound on E_u,
and the robust default valve on plants that differ from its model."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import powervalve as pv
from powervalve.model.uncertainty import ParameterBox, UncertaintyError, perturbed_system
from powervalve.sim.plants import ModelPlant

from .conftest import CRANE_UNACTUATED, CRANE_URDF, ROOT, write

BOX = {"payload": {"mass": (0.5, 1.5), "com_scale": (0.8, 1.2)}}
HOOK = (
    '<joint name="hook_fix" type="fixed"><parent link="payload"/><child link="hook"/>'
    '<origin xyz="0 0 -0.1"/></joint><link name="hook"><inertial><origin xyz="0.01 0 -0.02"/>'
    '<mass value="0.3"/><inertia ixx="2e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="3e-3"/>'
    "</inertial></link></robot>"
)


def _crane_text(payload_mass="1", payload_z="-0.5", hook=False, hook_mass="0.3", hook_com="0.01 0 -0.02",
                hook_inertia=("2e-3", "1e-3", "3e-3")) -> str:  # fmt: skip
    text = CRANE_URDF.read_text()
    text = text.replace(
        '<origin xyz="0 0 -0.5"/>\n      <mass value="1"/>',
        f'<origin xyz="0 0 {payload_z}"/>\n      <mass value="{payload_mass}"/>',
    )
    if hook:
        h = HOOK.replace('mass value="0.3"', f'mass value="{hook_mass}"')
        h = h.replace('xyz="0.01 0 -0.02"', f'xyz="{hook_com}"')
        ixx, iyy, izz = hook_inertia
        h = h.replace('ixx="2e-3"', f'ixx="{ixx}"').replace('iyy="1e-3"', f'iyy="{iyy}"')
        text = text.replace("</robot>", h.replace('izz="3e-3"', f'izz="{izz}"'))
    return text


def _load(tmp_path, text, name="c.urdf"):
    return pv.UnderactuatedSystem.from_urdf(write(tmp_path, text, name), CRANE_UNACTUATED)


def _same_dynamics(a: pv.UnderactuatedSystem, b: pv.UnderactuatedSystem, rng) -> None:
    for _ in range(5):
        q = rng.uniform(-1, 1, a.nq)
        v = rng.uniform(-1, 1, a.nv)
        np.testing.assert_allclose(pin.crba(a.model, a.data, q), pin.crba(b.model, b.data, q),
                                   atol=1e-12)  # fmt: skip
        np.testing.assert_allclose(pin.rnea(a.model, a.data, q, v, v), pin.rnea(b.model, b.data, q, v, v),
                                   atol=1e-12)  # fmt: skip
        assert a.energy(q, v) == pytest.approx(b.energy(q, v), abs=1e-12)


def test_perturbed_payload_is_the_urdf_with_that_payload(tmp_path):
    """The oracle: Pinocchio's own parse of a URDF whose payload was edited by hand."""
    nominal = _load(tmp_path, _crane_text())
    plant = perturbed_system(nominal, {"payload": {"mass": 1.4, "com_scale": 1.2}})
    _same_dynamics(
        plant, _load(tmp_path, _crane_text("1.4", "-0.6"), "e.urdf"), np.random.default_rng(0)
    )


def test_perturbed_merged_link_is_the_urdf_with_that_link(tmp_path):
    """A link merged into its joint by a fixed joint (the hook), and the joint's own body."""
    nominal = _load(tmp_path, _crane_text(hook=True))
    plant = perturbed_system(nominal, {"hook": {"mass": 0.45, "com_scale": 2.0, "inertia_scale": 1.5},
                                       "payload": {"mass": 0.8}})  # fmt: skip
    edited = _crane_text("0.8", hook=True, hook_mass="0.45", hook_com="0.02 0 -0.04",
                         hook_inertia=("3e-3", "1.5e-3", "4.5e-3"))  # fmt: skip
    _same_dynamics(plant, _load(tmp_path, edited, "e.urdf"), np.random.default_rng(1))
    # the caller's system is untouched
    _same_dynamics(
        nominal, _load(tmp_path, _crane_text(hook=True), "n.urdf"), np.random.default_rng(2)
    )


@pytest.mark.parametrize("urdf", ["tower_crane.urdf", "hoisting_tower_crane.urdf"])
def test_energy_is_largest_at_a_vertex_of_the_box(urdf):
    """E_u at any state of any interior plant is at most the largest vertex energy (the
    bound the robust valve uses); a vertex attains it, so the bound is tight."""
    system = pv.UnderactuatedSystem.from_urdf(ROOT / "urdf" / urdf, CRANE_UNACTUATED)
    box = ParameterBox.from_mapping(
        {"payload": {"mass": (0.5, 1.5), "com_scale": (0.7, 1.3), "inertia_scale": (0.5, 2.0)}}
    )
    vertices = [perturbed_system(system, p) for p in box.vertices()]
    assert len(vertices) == 8
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = system.neutral()
        q[:] = rng.uniform(-1.0, 1.0, system.nq)
        v = rng.uniform(-2.0, 2.0, system.nv)
        top = max(s.energy(q, v) for s in vertices)
        for _ in range(5):
            inner = perturbed_system(system, box.sample(rng))
            assert inner.energy(q, v) <= top + 1e-12


def test_bad_uncertainty_is_a_clear_error():
    system = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)
    cases = [
        ({"paylod": {"mass": (0.5, 1.5)}}, "did you mean 'payload'"),
        ({"payload": {"mas": (0.5, 1.5)}}, "did you mean 'mass'"),
        ({"payload": {"mass": (1.5, 0.5)}}, "low ≤ high"),
        ({"payload": {"mass": (-1.0, 0.5)}}, "0 < low"),
        ({"payload": {"mass": 1.0}}, "two numbers"),
        ({"tower": {"mass": (1.0, 2.0)}}, "fixed to the world"),
        ({}, "non-empty"),
    ]
    for spec, text in cases:
        with pytest.raises(UncertaintyError, match=text):
            pv.PowerValve(system, 0.025, 0.005, uncertainty=spec)
    with pytest.raises(pv.ValveModeError, match="predictive"):
        pv.PowerValve(system, 0.025, 0.005, mode="paper", uncertainty=BOX)
    assert issubclass(UncertaintyError, pv.PowerValveError)


def _closed_loop(scenario, system, parameters, uncertainty, duration=None):
    valve = pv.PowerValve(system, scenario.energy_limit, scenario.dt, uncertainty=uncertainty)
    plant = ModelPlant(perturbed_system(system, parameters), scenario.substeps)
    return pv.rollout(valve, scenario.reference(system), scenario.initial_configuration(system),
                      duration=duration or scenario.duration, plant=plant)  # fmt: skip


#: The uncertain crane's second move (from t = 7 s) has its actuated joints within 1e-3 of the
#: origin by 12.71 s on every plant of the box under the robust valve, and the nominal valve
#: on the heavy long rope peaks at 7.57 s: the runs stop after both, not at 20 s.
SETTLED_BY, PEAKED_BY = 14.0, 9.0


@pytest.mark.slow
def test_robust_valve_holds_the_true_energy_on_every_plant_of_the_box():
    """The paper's scenario on the box's four corners, its centre and a point off the centre,
    each judged on its own E_u; the actuated joints reach their targets. (The Monte Carlo
    tests draw more interior plants.)"""
    scenario = pv.load_scenario(ROOT / "examples" / "tower_crane_uncertain.toml")
    system = scenario.system()
    box = scenario.uncertainty
    assert box is not None
    points = box.vertices() + [box.center(), box.at([0.25, 0.7])]
    for p in points:
        tr = _closed_loop(scenario, system, p, box, SETTLED_BY)
        assert tr.energy_peak.max() <= 1.001 * scenario.energy_limit, p
        assert np.max(np.abs(tr.q[-1][system.sqa])) < 1e-3, p  # the last target is the origin
    # without the box, the valve of the nominal model breaks the bound on the heavy long rope
    heavy = _closed_loop(scenario, system, {"payload": {"mass": 1.5, "com_scale": 1.2}}, None,
                         PEAKED_BY)  # fmt: skip
    assert heavy.energy_peak.max() > 1.5 * scenario.energy_limit


@pytest.mark.slow
def test_robust_valve_on_the_hoisting_crane_brakes_every_vertex_model():
    """Where the potential couples (the hoist), the braking lookahead rolls its brake out on
    every vertex model too: the heaviest payload holds its own bound."""
    scenario = pv.load_scenario(ROOT / "examples" / "hoisting_crane.toml")
    system = scenario.system()
    box = {"payload": {"mass": (0.5, 1.5)}}
    heavy = {"payload": {"mass": 1.5}}
    # its second move (from t = 7 s) is within 1e-3 of the origin by 12.25 s; the nominal
    # valve's run passes 1.4 E_umax at 7.24 s
    tr = _closed_loop(scenario, system, heavy, box, SETTLED_BY)
    assert tr.energy_peak.max() <= 1.001 * scenario.energy_limit
    np.testing.assert_allclose(tr.q[-1][[0, 1, 4]], 0.0, atol=1e-3)
    # the nominal valve on the same plant: 1.5 times the nominal run's peak
    nominal = _closed_loop(scenario, system, heavy, None, PEAKED_BY)
    assert nominal.energy_peak.max() > 1.4 * scenario.energy_limit


def test_a_box_that_leaves_out_the_model_is_a_clear_error(tmp_path):
    """A mass range in kg taken for a scale ([0.7, 1.3] on a link of 5 kg, say) leaves the
    model outside the box. The valve and the planner over a box bound its vertex models,
    not the model: on a random chain such a box let E_u reach 6 x E_umax on the model
    itself, every step reported OK. Such a box is refused wherever one is given, with the
    model's own value; so is an unknown parameter of a plant."""
    from .test_cli import run_cli, short_scenario

    system = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)
    mass = perturbed_system(system, {}).model.inertias[-1].mass  # the payload's joint body
    outside = [({"payload": {"mass": (2.0 * mass, 3.0 * mass)}}, "mass"),
               ({"payload": {"com_scale": (1.1, 1.3)}}, "com_scale")]  # fmt: skip
    for box, name in outside:
        text = f"uncertainty.payload.{name} = .* leaves out the model's own"
        with pytest.raises(UncertaintyError, match=text):
            pv.PowerValve(system, 0.025, 0.005, uncertainty=box)
        with pytest.raises(UncertaintyError, match=text):
            pv.plan_move(system, system.neutral(), None, {"trolley": 0.5}, energy_limit=0.025,
                         acceleration_limit=1.0, uncertainty=box)  # fmt: skip
        with pytest.raises(UncertaintyError, match=text):
            pv.PlannedReference(system, [(0.0, {"trolley": 0.5})], energy_limit=0.025,
                                acceleration_limit=1.0, uncertainty=box)  # fmt: skip
    with pytest.raises(UncertaintyError, match="identify.payload.mass"):
        pv.PlannedReference(system, [(0.0, {"trolley": 0.5})], energy_limit=0.025,
                            acceleration_limit=1.0, replan=0.2, iterations=3,
                            identify=outside[0][0])  # fmt: skip
    with pytest.raises(UncertaintyError, match="unknown uncertain parameter 'mass_scale'"):
        perturbed_system(system, {"payload": {"mass_scale": 1.2}})
    assert BOX["payload"]["mass"][0] <= mass <= BOX["payload"]["mass"][1]  # the tests' box holds it
    # in a scenario: one line from the CLI
    scenario = short_scenario(tmp_path, **{'mode = "paper"': 'mode = "predictive"'})
    scenario.write_text(scenario.read_text() + "\n[uncertainty.payload]\nmass = [5.0, 6.0]\n")
    r = run_cli("run", scenario, "--out", tmp_path / "x.npz")
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "leaves out the model's own" in r.stderr
