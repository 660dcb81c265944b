"""What a user of the library meets: torques, the URDF's limits, nothing dropped in
silence, the planner's crocoddyl objects, and the messages and figures that misled."""

from __future__ import annotations

import inspect
import logging

import numpy as np
import pytest

import powervalve as pv
from powervalve.apps import plot
from powervalve.apps.cli import main

from .conftest import CRANE_UNACTUATED, CRANE_URDF, PAPER_TOML, ROOT, write

LIMITS = {"slew": 0.873, "trolley": 0.8}


@pytest.fixture(scope="module")
def crane():
    return pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)


def test_trajectory_torques_are_the_inverse_dynamics_of_the_filtered_motion(crane, tmp_path):
    q0 = crane.configuration({"trolley": 0.1})
    valve = pv.PowerValve(crane, 0.025, 0.005)
    ref = pv.PDReference(crane, [(0.0, {"slew": 0.4, "trolley": 0.5})], start=q0)
    tr = pv.rollout(valve, ref, q0, duration=0.5)
    assert tr.torque.shape == (100, 2)
    for k in (0, 37, 99):  # τ_a = M_aa a_a + M_au a_u + C_a: v + g_a, from the blocks
        d = crane.dynamics(tr.q[k], tr.v[k])
        a_a, a_u = tr.a[k, crane.idx_a], tr.a[k, crane.idx_u]
        expected = d.M_aa @ a_a + d.M_au @ a_u + d.nle_a
        np.testing.assert_allclose(tr.torque[k], expected, rtol=1e-9, atol=1e-9)
    tr.save(tmp_path / "r.npz")
    back = pv.Trajectory.load(tmp_path / "r.npz")
    np.testing.assert_array_equal(back.torque, tr.torque)
    assert back.energy_reference == "rest"


def test_velocity_limits_from_the_urdf(crane, tmp_path):
    valve = pv.PowerValve(crane, 0.025, 0.005, acceleration_limit=LIMITS, velocity_limit="urdf")
    np.testing.assert_array_equal(
        valve.velocity_limit, np.asarray(crane.model.velocityLimit)[crane.idx_a]
    )
    text = CRANE_URDF.read_text()
    i = text.index('<joint name="slew"')
    j = text.index("</joint>", i)
    head, joint, tail = text[:i], text[i:j], text[j:]
    no_limit = head + joint.replace('velocity="', 'velocity="0" old="') + tail
    other = pv.UnderactuatedSystem.from_urdf(write(tmp_path, no_limit, "c.urdf"), CRANE_UNACTUATED)
    with pytest.raises(pv.ConfigurationError, match="no velocity limit for actuated joint.*slew"):
        pv.PowerValve(other, 0.025, 0.005, acceleration_limit=LIMITS, velocity_limit="urdf")
    sc = PAPER_TOML.read_text().replace('"../urdf/tower_crane.urdf"', f'"{CRANE_URDF}"')
    sc = sc.replace('mode = "paper"', 'mode = "predictive"')
    sc += '[limits]\nacceleration = { slew = 0.873, trolley = 0.8 }\nvelocity = "urdf"\n'
    scenario = pv.load_scenario(write(tmp_path, sc, "s.toml"))
    assert scenario.velocity_limit == "urdf"
    assert scenario.valve(scenario.system()).velocity_limit is not None


def test_paper_mode_with_limits_or_a_box_is_one_line_in_run_and_montecarlo(tmp_path, capsys):
    sc = PAPER_TOML.read_text().replace('"../urdf/tower_crane.urdf"', f'"{CRANE_URDF}"')
    with_box = write(tmp_path, sc + "[uncertainty.payload]\nmass = [0.5, 1.5]\n", "box.toml")
    with pytest.raises(pv.ValveModeError, match=r"mode 'paper' would ignore \[uncertainty\]"):
        pv.load_scenario(with_box)
    for argv in (["run", str(with_box)], ["montecarlo", str(with_box), "--samples", "2", "--out",
                                          str(tmp_path / "mc.csv")]):  # fmt: skip
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert (
            err.count("\n") == 1 and "would ignore [uncertainty]" in err and "'predictive'" in err
        )


def test_the_unfiltered_baseline_says_that_limits_do_not_apply(caplog):
    scenario = pv.load_scenario(ROOT / "examples" / "tower_crane_planned.toml")
    with caplog.at_level(logging.WARNING, logger="powervalve"):
        scenario.valve(scenario.system(), "none")
    assert "[limits] do not apply to the unfiltered run (mode 'none')" in caplog.text


def test_plan_exposes_crocoddyl_and_takes_a_warm_start(crane):
    q0 = crane.configuration({"trolley": 0.1})
    target = {"slew": 0.3, "trolley": 0.4}
    first = pv.plan_move(crane, q0, None, target, energy_limit=0.025, acceleration_limit=LIMITS,
                         horizon=3.0)  # fmt: skip
    assert first.feasible
    us = [np.array(u) for u in first.solver.us]  # hold the list: its items are views into it
    assert first.problem.T == len(first.a) == len(us) and np.allclose(us[0], first.a[0], atol=1e-6)
    warm = pv.plan_move(crane, q0, None, target, energy_limit=0.025, acceleration_limit=LIMITS,
                        horizon=3.0, initial_guess=first)  # fmt: skip
    assert warm.feasible and warm.iterations <= first.iterations
    capped = pv.plan_move(crane, q0, None, target, energy_limit=0.025, acceleration_limit=LIMITS,
                          horizon=3.0, max_iterations=1)  # fmt: skip
    assert capped.iterations <= 1


def test_non_finite_error_names_the_element(crane):
    valve = pv.PowerValve(crane, 0.025, 0.005)
    v = np.zeros(4)
    v[crane.coordinate_names("v").index("swing_radial")] = np.nan
    with pytest.raises(pv.NonFiniteError, match=r"v\[\d\] \(swing_radial\) is nan"):
        valve.filter(crane.neutral(), v, np.zeros(2))
    with pytest.raises(pv.NonFiniteError, match=r"a_ref\[1\] \(trolley\) is inf"):
        valve.filter(crane.neutral(), np.zeros(4), np.array([0.0, np.inf]))


def test_figure_with_one_actuated_joint_leaves_no_empty_panel(tmp_path):
    system = pv.UnderactuatedSystem.from_urdf(ROOT / "urdf" / "double_pendulum_crane.urdf",
                                              ["hook_swing", "payload_swing"])  # fmt: skip
    valve = pv.PowerValve(system, 0.02, 0.005)
    ref = pv.PDReference(system, [(0.0, {system.actuated[0]: 0.5})])
    tr = pv.rollout(valve, ref, system.neutral(), duration=0.5)
    fig = plot.figure(tr, tr, original_label="the plan without the valve")
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    covered = set()
    for ax in fig.axes:
        spec = ax.get_subplotspec()
        covered |= {(r, c) for r in spec.rowspan for c in spec.colspan}
    assert covered == {(r, c) for r in range(rows) for c in range(cols)}
    labels = [line.get_label() for line in fig.axes[2].get_lines()]
    assert "the plan without the valve" in labels


def test_montecarlo_summary_says_recovering_is_no_failure():
    from powervalve.apps.montecarlo import MonteCarloResult

    cols = ["sample", "peak_ratio", "cannot_hold", "unresolved", "recovering", "seconds"]
    rows = [[i, 0.9, 0, 0, 5, 1.0] for i in range(3)]
    text = MonteCarloResult(columns=cols, rows=rows, seconds=1.0, workers=1).summary()
    assert "RECOVERING reported: in 3 of the 3 runs" in text and "not a failure" in text


def test_api_docstrings_render_as_the_reference_expects():
    """griffe reads "q, v: ..." as a name "q," of type "v", and a Returns section that starts
    with "A ..." as a name "A": the docstrings of the public API avoid both; the top-level
    page of the API reference names every public name."""
    import re

    shared = re.compile(r"^    \w+, \w+[\w, ]*:")  # an attribute line naming two at once
    for obj in (pv.Plan, pv.Trajectory, pv.plan_move, pv.PowerValve, pv.rollout, pv.ValveOutput):
        doc = inspect.getdoc(obj) or ""
        assert not [line for line in doc.splitlines() if shared.match(line)], obj
    returns = (inspect.getdoc(pv.plan_move) or "").split("Returns:")[1].strip().splitlines()[0]
    assert returns.startswith("Plan:")
    page = (ROOT / "docs" / "api" / "powervalve.md").read_text()
    missing = [n for n in pv.__all__ if f"`{n}`" not in page and not n.endswith("Error")]
    assert not missing, missing


def test_a_missing_extra_is_one_line_naming_it(monkeypatch):
    import importlib.util

    from powervalve import extras

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "matplotlib" else real(name, *a),
    )
    assert not extras.available("plot") and extras.available("plan")
    with pytest.raises(
        pv.MissingExtraError, match=r"plotting needs matplotlib, .*pip install 'powervalve\[plot\]'"
    ):
        extras.require("plot")
