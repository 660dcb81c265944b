"""Scenario files: defaults, and every malformed input rejected with a clear message."""

from __future__ import annotations

import pytest

import powervalve as pv

from .conftest import CRANE_URDF, PAPER_TOML


def scenario_text(**replace):
    text = PAPER_TOML.read_text().replace('"../urdf/tower_crane.urdf"', f'"{CRANE_URDF}"')
    for old, new in replace.items():
        text = text.replace(old, new)
    return text


def load(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return pv.load_scenario(p)


def test_paths_are_relative_to_the_file(tmp_path):
    sc = pv.load_scenario(PAPER_TOML)
    assert sc.urdf.resolve() == CRANE_URDF.resolve()


def test_not_toml(tmp_path):
    with pytest.raises(pv.ScenarioError, match="not valid TOML"):
        load(tmp_path, "urdf = [unclosed")


def test_missing_file():
    with pytest.raises(pv.ScenarioError, match="not found"):
        pv.load_scenario("/nonexistent/s.toml")


def test_missing_required_key(tmp_path):
    with pytest.raises(pv.ScenarioError, match="missing required key 'energy_limit'") as err:
        load(tmp_path, scenario_text(**{"energy_limit = 0.025": ""}))
    assert err.value.key == "energy_limit"


@pytest.mark.parametrize(
    "old, new, hint",
    [
        (
            "dt = 0.005",
            "dt = 0.005\nduraton = 3",
            "unknown key 'duraton' (did you mean 'duration'?)",
        ),
        ("kd = 2.5", "kd = 2.5\nkpp = 1", "unknown key 'reference.kpp' (did you mean 'kp'?)"),
        (
            'mode = "paper"',
            'mode = "paper"\nmod = 1',
            "unknown key 'valve.mod' (did you mean 'mode'?)",
        ),
        ('mode = "paper"', 'mode = "papr"', "unknown valve mode 'papr' (did you mean 'paper'?)"),
    ],
)
def test_unknown_keys_get_a_hint(tmp_path, old, new, hint):
    with pytest.raises(pv.ScenarioError) as err:
        load(tmp_path, scenario_text(**{old: new}))
    assert hint in str(err.value)


@pytest.mark.parametrize(
    "old, new, text",
    [
        ("dt = 0.005", "dt = -0.005", "'dt' must be a positive finite number"),
        ("duration = 20.0", "duration = 0", "'duration' must be a positive finite number"),
        ("energy_limit = 0.025", "energy_limit = -1", "'energy_limit' must be a positive"),
        ("energy_limit = 0.025", "energy_limit = nan", "'energy_limit' must be a positive"),
        ("trolley = 0.1", "trolley = inf", "initial.trolley must be finite"),
        ("kp = 2.0", "kp = -2.0", "reference.kp must be a finite number ≥ 0"),
        (
            "gravity = [0.0, 0.0, -9.81]",
            "gravity = [0.0, -9.81]",
            "'gravity' must be a list of 3 numbers",
        ),
        ("dt = 0.005", "dt = 0.005\nsubsteps = 0", "'substeps' must be an integer ≥ 1"),
    ],
)
def test_bad_values(tmp_path, old, new, text):
    with pytest.raises(pv.ScenarioError, match=text.replace("[", r"\[").replace("(", r"\(")):
        load(tmp_path, scenario_text(**{old: new}))


def test_bad_joint_names_when_building(tmp_path):
    sc = load(tmp_path, scenario_text(**{"trolley = 0.1": "trolly = 0.1"}))
    with pytest.raises(pv.ScenarioError, match="unknown joint 'trolly' in initial positions"):
        pv.simulate(sc)
    sc = load(
        tmp_path, scenario_text(**{"time = 7.0\nslew = 0.0": "time = 7.0\nswing_radial = 0.0"})
    )
    with pytest.raises(
        pv.ScenarioError, match="joint 'swing_radial' is unactuated and cannot have a target"
    ):
        pv.simulate(sc)
    sc = load(tmp_path, scenario_text(**{"kp = 2.0": "kp = { slew = 2.0, trolly = 2.0 }"}))
    with pytest.raises(pv.ScenarioError, match="kp"):
        pv.simulate(sc)


def test_gain_tables_per_joint(tmp_path):
    sc = load(
        tmp_path,
        scenario_text(
            **{
                "kp = 2.0": "kp = { slew = 1.0, trolley = 3.0 }",
                "duration = 20.0": "duration = 0.1",
            }
        ),
    )
    system = sc.system()
    ref = sc.reference(system)
    assert list(ref.kp) == [1.0, 3.0]
