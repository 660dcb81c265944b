"""The bench harness measures what it says: the active rows are active steps."""

from __future__ import annotations

import json

import pytest

import powervalve as pv
from powervalve.apps.bench import bench_system, run_bench

from .conftest import CRANE_UNACTUATED, CRANE_URDF


def test_bench_rows_on_the_crane():
    system = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)
    rows = bench_system("crane", system, number=5, repeats=2)
    assert {(r.mode, r.step) for r in rows} == {
        (m, s) for m in pv.MODES for s in ("inactive", "active")
    }
    for r in rows:
        assert r.median_us > 0 and r.floor_us > 0
        if r.mode != "none":
            assert r.active == (r.step == "active"), r


@pytest.mark.slow
def test_bench_cli_writes_json(tmp_path, monkeypatch, capsys):
    import powervalve.apps.bench as bench

    crane = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)
    monkeypatch.setattr(bench, "default_systems", lambda: [("crane", crane)])
    assert run_bench(str(tmp_path / "b.json"), quick=True) == 0
    doc = json.loads((tmp_path / "b.json").read_text())
    assert doc["machine"]["pinocchio"] and len(doc["rows"]) == 6
    sim = doc["simulation"]
    assert sim["samples"] == 200 and sim["aba_calls"] == 4000 and sim["ratio"] > 0
    out = capsys.readouterr().out
    assert "floor" in out and "minimum time" in out
    plans = doc["planning"]
    assert [(r["move"], r["objective"]) for r in plans] == [
        (1, "fixed horizon"),
        (1, "minimum time"),
        (2, "fixed horizon"),
        (2, "minimum time"),
        (1, "replan, 3 it."),
    ]
    assert all(r["status"] == "converged" and r["median_s"] > 0 and r["ratio"] > 0 for r in plans)
