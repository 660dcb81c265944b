"""The command line: outputs, and one-line errors with the right exit status."""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys

import numpy as np
import pytest

from powervalve.apps.cli import main

from .conftest import CRANE_URDF, PAPER_TOML


def run_cli(*args, cwd=None):
    """The CLI in its own process, as a user runs it: the tests of what reaches stderr (one
    line, no traceback, nothing logged besides) use this."""
    return subprocess.run(
        [sys.executable, "-m", "powervalve.apps.cli", *map(str, args)],
        capture_output=True, text=True, cwd=cwd, timeout=600,
    )  # fmt: skip


def cli(*args):
    """The CLI's ``main`` in this process (no interpreter start-up), with the same
    ``returncode``, ``stdout`` and ``stderr`` as :func:`run_cli`: for the tests of what a
    command prints or writes."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse's usage errors
            code = exc.code if isinstance(exc.code, int) else 1
    return subprocess.CompletedProcess(list(args), code, out.getvalue(), err.getvalue())


def short_scenario(tmp_path, **overrides):
    text = PAPER_TOML.read_text().replace('"../urdf/tower_crane.urdf"', f'"{CRANE_URDF}"')
    text = text.replace("duration = 20.0", f"duration = {overrides.pop('duration', 1.0)}")
    for old, new in overrides.items():
        text = text.replace(old, new)
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_run_writes_npz_csv_and_plot(tmp_path):
    sc = short_scenario(tmp_path)
    r = cli(
        "run",
        sc,
        "--out",
        tmp_path / "r.npz",
        "--csv",
        tmp_path / "r.csv",
        "--plot",
        tmp_path / "f.png",
    )
    assert r.returncode == 0, r.stderr
    assert "peak E_u" in r.stdout
    # which energy, and why (the crane's gravity separates: its rest posture)
    assert "E_u is measured from the rest posture (gravity does not couple" in r.stdout
    with np.load(tmp_path / "r.npz", allow_pickle=False) as z:
        assert z["t"].shape == (201,) and str(z["mode"]) == "paper"
    assert (tmp_path / "r.csv").read_text().startswith("t,")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_valve_flag_overrides_the_scenario(tmp_path):
    sc = short_scenario(tmp_path)
    assert main(["run", str(sc), "--valve", "none", "--out", str(tmp_path / "n.npz")]) == 0
    with np.load(tmp_path / "n.npz", allow_pickle=False) as z:
        assert str(z["mode"]) == "none" and not z["active"].any()


@pytest.mark.parametrize(
    "args, status, text, run",
    [
        (["run", "missing.toml"], 1, "scenario file not found", run_cli),
        (["run"], 2, "the following arguments are required", cli),  # usage errors: argparse's,
        (["frobnicate"], 2, "invalid choice", cli),  # before anything else runs
        (["run", "{sc}", "--valve", "bogus"], 2, "invalid choice", cli),
        (
            ["run", "{sc}", "--out", "/nonexistent-dir/x.npz"],
            1,
            "cannot write '/nonexistent-dir/x.npz'",
            run_cli,
        ),
    ],
)
def test_errors_are_one_line(tmp_path, args, status, text, run):
    sc = short_scenario(tmp_path)
    r = run(*[a.replace("{sc}", str(sc)) for a in args])
    assert r.returncode == status
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("powervalve: error: ") and text in lines[0]
    assert "Traceback" not in r.stderr


def test_bad_joint_in_scenario_is_one_line(tmp_path):
    sc = short_scenario(
        tmp_path,
        **{
            'unactuated = ["swing_radial", "swing_tangential"]': 'unactuated = ["swing_radial", "swing_tangental"]'
        },
    )
    r = run_cli("run", sc)
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and "did you mean 'swing_tangential'" in r.stderr


@pytest.mark.slow
def test_demo_writes_its_files(tmp_path, capsys):
    """In this process (the other tests run the CLI's own process)."""
    code = main(["demo", "--out", str(tmp_path / "demo")])
    out = capsys.readouterr().out
    assert code == 0
    for name in (
        "original.npz",
        "valve.npz",
        "planned.npz",
        "figure2.png",
        "animation_planned.html",
    ):
        assert (tmp_path / "demo" / name).stat().st_size > 0
    assert "unfiltered" in out and "valve (paper)" in out and "planned + valve" in out
    assert "2 move(s) planned (converged, converged)" in out
    with np.load(tmp_path / "demo" / "planned.npz", allow_pickle=False) as z:
        assert z["energy_peak"].max() <= 0.025
        assert z["energy"][-1] <= 1e-6  # no swing left
        assert list(z["plan_status"]) == ["converged", "converged"] and float(z["plan_time"]) > 0
    with np.load(tmp_path / "demo" / "original.npz", allow_pickle=False) as z:
        assert z["energy_peak"].max() > 0.025
    with np.load(tmp_path / "demo" / "valve.npz", allow_pickle=False) as z:
        assert z["energy_peak"].max() <= 0.025 * (1 + 1e-3)


def test_planned_scenario_that_cannot_be_planned_is_one_line(tmp_path):
    sc = short_scenario(tmp_path, **{"energy_limit = 0.025": "energy_limit = 1e-9",
                                     "[reference]": '[limits]\nacceleration = 0.8\n[reference]\ntype = "planned"\nobjective = "fixed_horizon"\nhorizon = 0.5',
                                     'mode = "paper"': 'mode = "predictive"'})  # fmt: skip
    r = run_cli("run", sc)
    assert r.returncode == 1
    assert (
        r.stderr.count("\n") == 1
        and "could not be planned" in r.stderr
        and "Traceback" not in r.stderr
    )


def test_version():
    import powervalve

    r = run_cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"powervalve {powervalve.__version__}"


def test_inspect_takes_a_robot_name_and_keeps_columns_apart():
    r = cli("inspect", "talos")
    assert r.returncode == 0, r.stderr
    assert "robot 'talos'" in r.stdout
    rows = [
        line
        for line in r.stdout.splitlines()
        if line.startswith(("torso_2_joint", "arm_left_1_joint"))
    ]
    assert rows
    for line in rows:  # every column separated by at least one space
        fields = line.split()
        assert fields[0].endswith("_joint") and fields[1] in ("revolute", "continuous", "prismatic")
        assert all(len(f) < 12 for f in fields[2:])
    bad = run_cli("inspect", "ur55")
    assert (
        bad.returncode == 1 and "did you mean 'ur5'" in bad.stderr and bad.stderr.count("\n") == 1
    )
