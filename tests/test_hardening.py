"""Hardening: unsafe URDFs, atomic outputs, determinism."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import powervalve as pv

from .conftest import CRANE_URDF, PAPER_TOML, cart_pendulum_urdf, write


def test_xxe_urdf_reads_no_local_file(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOP-SECRET-CONTENT")
    urdf = (
        f'<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY xxe SYSTEM "file://{secret}">]>'
        + cart_pendulum_urdf().replace('<robot name="cart_pendulum">', '<robot name="&xxe;">')
    )
    with pytest.raises(pv.URDFError, match="entities are not allowed") as err:
        pv.UnderactuatedSystem.from_urdf(write(tmp_path, urdf), ["pendulum"])
    assert "TOP-SECRET" not in str(err.value)


def test_entity_bomb_is_refused(tmp_path):
    bomb = '<!DOCTYPE r [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]>'
    with pytest.raises(pv.URDFError, match="entities are not allowed"):
        pv.UnderactuatedSystem.from_urdf(write(tmp_path, bomb + cart_pendulum_urdf()), ["pendulum"])


def test_unwritable_output_leaves_nothing(tmp_path, paper_runs):
    tr = paper_runs["paper"]
    with pytest.raises(pv.OutputError, match="does not exist"):
        tr.save(tmp_path / "missing_dir" / "r.npz")
    target = tmp_path / "taken"
    target.mkdir()  # the output path is an existing directory: the final rename fails
    with pytest.raises(pv.OutputError, match="cannot write"):
        tr.save(target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]  # no temporary left


def test_failed_write_keeps_the_old_file(tmp_path, paper_runs, monkeypatch):
    tr = paper_runs["paper"]
    path = tmp_path / "r.npz"
    path.write_bytes(b"old content")

    def boom(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np.lib.format, "write_array", boom)
    with pytest.raises(pv.OutputError, match="No space left"):
        tr.save(path)
    assert path.read_bytes() == b"old content"
    assert [p.name for p in tmp_path.iterdir()] == ["r.npz"]  # no temporary left behind


def test_same_scenario_gives_bit_identical_npz(tmp_path, paper_runs):
    """A fresh run of the paper's scenario (its own mode, "paper") and the session's."""
    sc = pv.load_scenario(PAPER_TOML)
    assert sc.mode == "paper"
    digests = []
    for i, tr in enumerate((pv.simulate(sc), paper_runs["paper"])):
        p = tmp_path / f"r{i}.npz"
        tr.save(p)
        digests.append(hashlib.sha256(p.read_bytes()).hexdigest())
    assert digests[0] == digests[1]


def test_scenario_reads_only_what_it_names(tmp_path):
    """Relative paths resolve against the scenario's folder, not the working directory."""
    text = PAPER_TOML.read_text().replace('"../urdf/tower_crane.urdf"', '"robot.urdf"')
    (tmp_path / "s.toml").write_text(text)
    (tmp_path / "robot.urdf").write_text(CRANE_URDF.read_text())
    sc = pv.load_scenario(tmp_path / "s.toml")
    assert sc.urdf == tmp_path / "robot.urdf"
    assert sc.system().nq == 4
