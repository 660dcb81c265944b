"""The commands of the ``powervalve`` command line (:mod:`powervalve.apps.cli` parses
the arguments): each ``cmd_*`` takes the parsed arguments and returns the exit status."""

from __future__ import annotations

import argparse
import importlib.util
import logging
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..exceptions import PowerValveError
from ..extras import require
from ..resources import bundled_scenario
from ..valve import DEFAULT_MODE

if TYPE_CHECKING:
    from ..sim.trajectory import Trajectory


def _progress_bar(
    enabled: bool, label: str, unit: str = "step"
) -> tuple[Callable[[int, int], None] | None, Callable[[], None]]:
    """A tqdm progress callback for long runs on a terminal, and its closer (none where
    tqdm is not installed: it comes with the plot and montecarlo extras)."""
    if not enabled or not sys.stderr.isatty() or importlib.util.find_spec("tqdm") is None:
        return None, lambda: None
    from tqdm import tqdm

    bar: list[tqdm] = []  # type: ignore[type-arg]

    def update(k: int, n: int) -> None:
        if not bar:
            bar.append(tqdm(total=n, desc=label, unit=unit, leave=False, file=sys.stderr))
        bar[0].update(k - bar[0].n)

    return update, lambda: bar[0].close() if bar else None


class _Collect(logging.Handler):
    """Keeps the warnings that a command's runs log, for its summary, each with the run it
    came from (``label``); each command begins with :meth:`clear` (``main`` may be called
    more than once in one process)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []
        self.label = ""

    def emit(self, record: logging.LogRecord) -> None:
        msg = f"{self.label}: {record.getMessage()}" if self.label else record.getMessage()
        if msg not in self.messages:
            self.messages.append(msg)

    def clear(self) -> None:
        self.messages.clear()


_WARNINGS = _Collect()


def _run_scenario(scenario, mode: str | None, label: str):  # type: ignore[no-untyped-def]
    from ..sim.run import simulate

    long_run = scenario.duration > 1.0
    progress, close = _progress_bar(long_run, label)
    logger = logging.getLogger("powervalve")
    logger.addHandler(_WARNINGS)
    _WARNINGS.label = label
    try:
        return simulate(scenario, mode=mode, progress=progress)
    finally:
        logger.removeHandler(_WARNINGS)
        close()


def _print_warnings() -> None:
    for msg in _WARNINGS.messages:
        print(f"warning: {msg}")


def cmd_run(args: argparse.Namespace) -> int:
    from ..sim.scenario_file import load_scenario

    _WARNINGS.clear()
    scenario = load_scenario(args.scenario)
    t0 = time.perf_counter()
    tr = _run_scenario(scenario, args.valve, f"run ({args.valve or scenario.mode or DEFAULT_MODE})")
    elapsed = time.perf_counter() - t0
    if args.out:
        tr.save(args.out)
    if args.csv:
        tr.save_csv(args.csv)
    original = None
    # a planned scenario's run without the valve is its plan unfiltered, not the original
    baseline = "the plan without the valve" if scenario.reference_type == "planned" else "original"
    if args.plot or args.html:
        original = (
            tr if tr.mode == "none" else _run_scenario(scenario, "none", f"run (none: {baseline})")
        )
    if args.plot and original is not None:
        from .plot import figure2

        figure2(original, tr, args.plot, original_label=baseline)
    if args.html:
        from .viz import animation_html

        animation_html(scenario.system(), tr, args.html, original=None if original is tr else original,
                       package_dirs=args.package_dir)  # fmt: skip
    _print_table([("result", tr)], elapsed, scenario)
    _print_plans([("result", tr)])
    _print_warnings()
    for path in (args.out, args.csv, args.plot, args.html):
        if path:
            print(f"wrote {path}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from ..sim.scenario_file import load_scenario
    from .plot import figure2

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PowerValveError(f"cannot create output directory '{out}': {exc.strerror}") from None
    _WARNINGS.clear()
    scenario = load_scenario(bundled_scenario())
    mode = args.valve or scenario.mode or DEFAULT_MODE
    t0 = time.perf_counter()
    original = _run_scenario(scenario, "none", "demo: unfiltered")
    planned = _run_scenario(scenario, mode, f"demo: valve ({mode})")
    moves = _planned_version(scenario, original)
    move_run = _run_scenario(moves, None, "demo: planned moves")
    elapsed = time.perf_counter() - t0
    original.save(out / "original.npz")
    planned.save(out / "valve.npz")
    move_run.save(out / "planned.npz")
    figure2(original, planned, out / "figure2.png", planner=move_run)
    from .viz import animation_html, close, serve

    system = scenario.system()
    served = serve()  # one Meshcat server for both animations
    try:
        animation_html(system, planned, out / "animation.html", original, served=served)
        animation_html(system, move_run, out / "animation_planned.html", original, served=served)
    finally:
        close(served)
    written = [out / "original.npz", out / "valve.npz", out / "planned.npz", out / "figure2.png",
               out / "animation.html", out / "animation_planned.html"]  # fmt: skip
    print(
        f"The paper's tower-crane scenario (E_umax = {scenario.energy_limit:g} J, "
        f"T_s = {scenario.dt * 1000:g} ms, {scenario.duration:g} s):"
    )
    if mode == "paper":
        print(
            "(The valve row is the paper's own valve, eqs. (10)-(11), as its Fig. 2 shows; the "
            f"library's default valve is '{DEFAULT_MODE}': powervalve demo --valve {DEFAULT_MODE}. "
            "The planned row runs under the default valve.)"
        )
    rows = [("unfiltered", original), (f"valve ({mode})", planned), ("planned + valve", move_run)]
    _print_table(rows, elapsed, scenario)
    _print_plans(rows)
    _print_warnings()
    for p in written:
        print(f"wrote {p}")
    return 0


def _planned_version(scenario, original):  # type: ignore[no-untyped-def]
    """The scenario with each move planned in minimum time, under the default valve, with
    the unfiltered PD's own peak accelerations as the actuators' limits."""
    import dataclasses

    import numpy as np

    peaks = np.abs(original.a_ref).max(axis=0)
    limits = {name: float(peak) for name, peak in zip(original.actuated, peaks, strict=True)}
    return dataclasses.replace(scenario, reference_type="planned", objective="minimum_time",
                               acceleration_limit=limits, mode=None)  # fmt: skip


def _print_plans(rows: Sequence[tuple[str, Trajectory]]) -> None:
    """A line per planned run: its moves' statuses, iterations and planning time."""
    for label, tr in rows:
        if getattr(tr, "planned", False):
            status = ", ".join(tr.plan_status)
            print(
                f"{label}: {len(tr.plan_status)} move(s) planned ({status}); "
                f"{tr.plan_iterations} SQP iterations in {tr.plan_time:.2f} s"
            )


def _print_table(
    rows: Sequence[tuple[str, Trajectory]], elapsed: float, scenario: object = None
) -> None:
    """One row per run; with the scenario, also each move's settle time (2 % band)."""
    settle = scenario is not None and bool(getattr(scenario, "targets", None))
    header = (f"{'run':<18}{'peak E_u [J]':>13}{'peak/limit':>11}{'E_u end [J]':>12}"
              f"{'valve on [s]':>13}{'held back [s]':>14}{'not held':>9}{'  settled [s]' if settle else ''}"
              "  final position")  # fmt: skip
    print(header)
    print("-" * len(header))
    for label, tr in rows:
        finals = ", ".join(
            f"{n} = {tr.coordinate(n)[-1]:.4f}" for n in tr.actuated if n in tr.q_names
        )
        moves = f"  {_settle_text(tr, scenario):>11}" if settle else ""
        print(
            f"{label:<18}{tr.peak_energy:>13.5f}{tr.peak_ratio:>11.4f}{tr.energy[-1]:>12.2e}"
            f"{tr.active_time:>13.2f}{tr.held_back_time:>14.2f}{tr.cannot_hold_steps:>9d}{moves}  {finals}"
        )
    print(
        f"(simulated in {elapsed:.2f} s; 'held back': time the valve held the reference back while "
        "E_u sat at E_umax; 'not held': samples where the valve reported that the bound may not "
        "hold, CANNOT_HOLD or UNRESOLVED)"
    )
    system = getattr(scenario, "system", None)
    if system is not None:
        s = system()
        where = ("the unactuated joints' moving equilibrium" if s.energy_reference == "equilibrium"
                 else "the rest posture")  # fmt: skip
        print(f"E_u is measured from {where} ({s.energy_reference_why})")


def _settle_text(tr, scenario) -> str:  # type: ignore[no-untyped-def]
    from ..sim.metrics import move_settle_times

    return " / ".join(
        "-" if s == float("inf") else f"{s:.2f}" for s in move_settle_times(tr, scenario.targets)
    )


def cmd_view(args: argparse.Namespace) -> int:
    from ..model.system import UnderactuatedSystem
    from ..sim.trajectory import Trajectory
    from .viz import view

    tr = Trajectory.load(args.result)
    original = Trajectory.load(args.original) if args.original else None
    urdf = args.urdf or tr.urdf
    if not urdf:
        raise PowerValveError(f"'{args.result}' does not name its URDF; pass --urdf")
    system = UnderactuatedSystem.from_urdf(
        urdf, tr.unactuated, free_flyer=any(n.startswith("root_joint") for n in tr.v_names),
        mimic="independent",
    )  # fmt: skip
    view(system, tr, original, package_dirs=args.package_dir, seconds=args.seconds, host=args.host)
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    from .inspection import inspect_urdf

    path = args.urdf
    if not Path(path).exists() and not str(path).endswith(".urdf"):
        from ..model import robots  # a robot's name: example-robot-data's URDF of it

        path = robots.urdf_path(path)
    print(inspect_urdf(path).text(), end="")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_bench

    return run_bench(json_path=args.json, quick=args.quick)


def cmd_montecarlo(args: argparse.Namespace) -> int:
    from .montecarlo import montecarlo

    client = None
    if args.scheduler:
        require("montecarlo")
        from dask.distributed import Client

        try:
            client = Client(args.scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise PowerValveError(
                f"cannot reach the Dask scheduler at {args.scheduler}: {exc}"
            ) from None
    progress, close = _progress_bar(True, "montecarlo", unit="plant")
    try:
        result = montecarlo(args.scenario, args.samples, seed=args.seed, beyond=args.beyond,
                            client=client, workers=args.workers, progress=progress)  # fmt: skip
    finally:
        close()
        if client is not None:
            client.close()
    result.write_csv(args.out)
    print(result.summary())
    for failure in result.failures:
        print(f"warning: {failure}")
    if args.plot:
        from .plot import peak_histogram

        peak_histogram(result, args.plot)
    for path in (args.out, args.plot):
        if path:
            print(f"wrote {path}")
    return 0 if result.rows else 1  # no plant ran to its end
