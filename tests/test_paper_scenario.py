"""The paper's Section IV scenario on the bundled crane (and the result-file contract)."""

from __future__ import annotations

import numpy as np
import pytest

import powervalve as pv

from .conftest import PAPER_TOML

LIMIT = 0.025


def test_unfiltered_reference_exceeds_the_limit(paper_runs):
    tr = paper_runs["none"]
    assert tr.peak_energy > LIMIT
    assert not tr.active.any()


@pytest.mark.parametrize("mode", ["paper", "predictive"])
def test_valve_holds_the_limit_on_the_fine_grid(paper_runs, mode):
    tr = paper_runs[mode]
    assert tr.energy_peak.max() <= LIMIT * (1 + 1e-3)
    assert tr.energy.max() <= LIMIT * (1 + 1e-3)
    assert tr.active.any()  # the limit was reached, so the valve had work to do
    assert np.all(np.isfinite(tr.q)) and np.all(np.isfinite(tr.a))


def test_paper_valve_power_is_below_its_limit_when_active(paper_runs):
    tr = paper_runs["paper"]
    act = tr.active
    assert np.all(tr.power[act] <= tr.power_limit[act] + 1e-9 * np.abs(tr.power_limit[act]) + 1e-12)


def test_paper_beta_leaves_unit_interval_on_its_own_scenario(paper_runs):
    """DESIGN §3: between samples E_u creeps a hair over E_umax, so P_umax < 0 and the
    published beta turns negative (the acceleration reverses). The default mode keeps
    beta in [-1, 1] by construction."""
    paper, pred = paper_runs["paper"], paper_runs["predictive"]
    assert paper.beta[paper.active].min() < 0.0
    assert np.all(np.abs(pred.beta) <= 1.0)


def test_targets_are_reached(paper_runs):
    for mode in ("none", "paper", "predictive"):
        tr = paper_runs[mode]
        np.testing.assert_allclose(tr.q[-1, :2], [0.0, 0.0], atol=1e-3)
        idx = int(round(6.9 / tr.dt))
        np.testing.assert_allclose(tr.q[idx, :2], [np.deg2rad(25), 0.5], atol=5e-3)


def test_valve_makes_the_tangential_swing_smaller(paper_runs):
    """The paper: the swing is smaller with the valve, most visibly in delta_alpha."""
    after = paper_runs["none"].t >= 8.5
    amp = {
        m: np.abs(paper_runs[m].coordinate("swing_tangential")[after]).max()
        for m in ("none", "paper")
    }
    assert amp["paper"] < 0.8 * amp["none"]


def test_result_file_contract(paper_runs, tmp_path):
    tr = paper_runs["paper"]
    path = tmp_path / "result.npz"
    tr.save(path)
    N = tr.a.shape[0]
    with np.load(path, allow_pickle=False) as z:
        shapes = {k: z[k].shape for k in z.files}
        assert shapes["t"] == (N + 1,) and shapes["q"] == (N + 1, 4) and shapes["v"] == (N + 1, 4)
        assert shapes["a"] == (N, 4) and shapes["a_ref"] == (N, 2)
        for key in ("energy",):
            assert shapes[key] == (N + 1,)
        for key in ("energy_peak", "power", "power_limit", "beta", "active"):
            assert shapes[key] == (N,), key
        assert z["active"].dtype == bool
        assert list(z["q_names"]) == ["slew", "trolley", "swing_radial", "swing_tangential"]
        assert list(z["v_names"]) == list(z["q_names"])
        assert list(z["unactuated"]) == ["swing_radial", "swing_tangential"]
        assert z["energy_limit"].shape == () and float(z["energy_limit"]) == LIMIT
        assert float(z["dt"]) == 0.005 and z["gravity"].shape == (3,)
        np.testing.assert_allclose(z["t"], np.arange(N + 1) * 0.005)
        # the planned actuated accelerations are what the state did over each sample
        dv = np.diff(z["v"][:, :2], axis=0) / 0.005
        np.testing.assert_allclose(dv, z["a"][:, :2], atol=1e-9)
    back = pv.Trajectory.load(path)
    np.testing.assert_array_equal(back.energy_peak, tr.energy_peak)


def test_csv_output(paper_runs, tmp_path):
    tr = paper_runs["paper"]
    path = tmp_path / "result.csv"
    tr.save_csv(path)
    rows = path.read_text().splitlines()
    assert len(rows) == tr.a.shape[0] + 1
    header = rows[0].split(",")
    assert header[0] == "t" and "energy_peak" in header and "a_ref[slew]" in header
    first = rows[1].split(",")
    assert float(first[header.index("q[trolley]")]) == pytest.approx(0.1)


def test_scenario_matches_the_paper():
    sc = pv.load_scenario(PAPER_TOML)
    assert (sc.dt, sc.duration, sc.energy_limit) == (0.005, 20.0, 0.025)
    assert sc.kp == 2.0 and sc.kd == 2.5
    assert sc.targets[0][1] == {"slew": pytest.approx(np.deg2rad(25)), "trolley": 0.5}
    assert sc.targets[1] == (7.0, {"slew": 0.0, "trolley": 0.0})
    assert sc.initial["trolley"] == 0.1
