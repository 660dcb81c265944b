"""Monte Carlo over the uncertainty box on a Dask LocalCluster of 2 processes."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import powervalve as pv
from powervalve.apps.cli import main
from powervalve.apps.montecarlo import montecarlo, run_sample

from .conftest import ROOT

#: The module's fixtures are expensive: its tests share one xdist worker (pyproject's
#: --dist loadgroup), so that they are computed once.
pytestmark = pytest.mark.xdist_group("montecarlo")

UNCERTAIN = ROOT / "examples" / "tower_crane_uncertain.toml"


def _short(tmp_path, duration=2.0):
    text = UNCERTAIN.read_text().replace("duration = 20.0", f"duration = {duration}")
    text = text.replace('urdf = "../urdf/', f'urdf = "{ROOT}/urdf/')
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as c:  # fmt: skip
        yield c


def test_montecarlo_on_two_processes_gives_one_row_per_plant(tmp_path, client):
    path = _short(tmp_path)
    result = montecarlo(path, 6, seed=3, client=client)
    assert result.workers == 2
    assert [int(r[0]) for r in result.rows] == list(range(6))
    assert result.columns[:4] == ["sample", "payload.mass", "payload.com_scale", "peak_ratio"]
    mass = result.column("payload.mass")
    assert np.all((mass >= 0.5) & (mass <= 1.5)) and np.ptp(mass) > 0.1
    assert result.held == 6  # inside the box the robust valve holds
    # a row is the closed-loop run of that plant, wherever it ran
    scenario = pv.load_scenario(path)
    row = run_sample(
        scenario,
        2,
        {"payload": {"mass": mass[2], "com_scale": result.column("payload.com_scale")[2]}},
    )
    assert row[:-1] == pytest.approx(result.rows[2][:-1], rel=1e-12)  # all but its run time
    # the same seed draws the same plants
    again = montecarlo(path, 6, seed=3, client=client)
    np.testing.assert_array_equal(again.column("payload.mass"), mass)


def test_beyond_draws_outside_the_box_and_can_break_the_bound(tmp_path, client):
    # 4 s take in the first move (the second starts at 7 s), where sample 2 (2.04 kg) peaks
    result = montecarlo(_short(tmp_path, 4.0), 4, seed=0, beyond=3.0, client=client)
    mass = result.column("payload.mass")
    assert np.any((mass < 0.5) | (mass > 1.5))
    assert result.column("peak_ratio").max() > 1.0  # the promise ends outside the box


def test_cli_writes_the_table_and_a_histogram(tmp_path, capsys):
    out, png = tmp_path / "mc.csv", tmp_path / "mc.png"
    code = main(["montecarlo", str(_short(tmp_path, 1.0)), "--samples", "3", "--workers", "2",
                 "--out", str(out), "--plot", str(png)])  # fmt: skip
    assert code == 0
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 3 and {"sample", "peak_ratio", "final_energy", "cannot_hold"} <= set(
        rows[0]
    )
    assert png.read_bytes()[:4] == b"\x89PNG"
    printed = capsys.readouterr().out
    assert "samples/s" in printed and "held" in printed and "speedup" in printed


def test_cli_without_a_box_is_one_line(tmp_path, capsys):
    code = main(["montecarlo", str(ROOT / "examples" / "tower_crane_paper.toml"), "--samples", "2",
                 "--out", str(tmp_path / "x.csv")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "uncertainty" in err
    assert not (tmp_path / "x.csv").exists()


def test_a_draw_where_no_plant_ran_to_its_end_is_summarised_not_a_crash():
    """Every sample failed (a plan that cannot be made, say): the summary says so, and the
    failures are listed, instead of an internal error from an empty table."""
    from powervalve.apps.montecarlo import MonteCarloResult

    columns = ["sample", "peak_ratio", "cannot_hold", "unresolved", "recovering", "seconds"]
    result = MonteCarloResult(columns, [], 1.0, 2, failures=["sample 0: PlanError: move 1"])
    text = result.summary()
    assert "no sample ran to its end" in text and "held" in text
