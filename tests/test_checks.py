"""Warnings for questionable input: logged, and printed in the CLI summary."""

from __future__ import annotations

import logging

import powervalve as pv

from .conftest import ROOT
from .test_cli import cli

CART = ROOT / "examples" / "battery" / "cart_pendulum.toml"


def _scenario(tmp_path, **replace):
    text = (
        CART.read_text()
        .replace('"../../urdf/', f'"{ROOT}/urdf/')
        .replace("duration = 20.0", "duration = 2.0")
    )
    for old, new in replace.items():
        text = text.replace(old, new)
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_initial_position_outside_the_urdf_limits_is_warned(tmp_path, caplog):
    path = _scenario(tmp_path, **{"cart = 0.0": "cart = 5.0"})
    with caplog.at_level(logging.WARNING, logger="powervalve"):
        pv.simulate(pv.load_scenario(path))
    assert any(
        "initial position: cart = 5 lies outside its URDF limits [-3, 3]" in r.getMessage()
        for r in caplog.records
    )
    r = cli("run", path)
    assert (
        r.returncode == 0
        and "warning: run (predictive): initial position: cart = 5 lies outside" in r.stdout
    )


def test_a_second_command_in_the_same_process_prints_only_its_own_warnings(tmp_path):
    warned = _scenario(tmp_path, **{"cart = 0.0": "cart = 5.0"})
    assert "lies outside its URDF limits" in cli("run", warned).stdout
    (tmp_path / "clean").mkdir()
    clean = _scenario(tmp_path / "clean")
    assert "lies outside" not in cli("run", clean).stdout


def test_target_outside_the_limits_and_a_coarse_dt_are_warned(tmp_path):
    path = _scenario(
        tmp_path,
        **{
            "dt = 0.005": "dt = 0.5",
            "duration = 2.0": "duration = 10.0",
            "cart = 1.0": "cart = 3.5",
        },
    )
    r = cli("run", path)
    assert r.returncode == 0, r.stderr
    # each warning names the run it came from
    assert (
        "warning: run (predictive): target at t = 0 s: cart = 3.5 lies outside its URDF limits"
        in r.stdout
    )
    assert "warning: run (predictive): dt = 0.5 s is coarse for this chain" in r.stdout
    assert "dt is coarse for this motion" in r.stdout


def test_effort_beyond_the_urdf_limit_is_warned(tmp_path):
    urdf = (ROOT / "urdf" / "cart_pendulum.urdf").read_text().replace('effort="100"', 'effort="1"')
    (tmp_path / "weak.urdf").write_text(urdf)
    path = _scenario(tmp_path)
    path.write_text(
        path.read_text().replace(f'"{ROOT}/urdf/cart_pendulum.urdf"', f'"{tmp_path}/weak.urdf"')
    )
    r = cli("run", path)
    assert "beyond its URDF effort limit 1" in r.stdout and "on cart" in r.stdout


def test_the_paper_scenario_warns_of_nothing(caplog):
    with caplog.at_level(logging.WARNING, logger="powervalve"):
        pv.simulate(pv.load_scenario(ROOT / "examples" / "tower_crane_paper.toml"))
    assert not [r for r in caplog.records if r.name == "powervalve"]
