"""The ``powervalve`` command line.

    powervalve run SCENARIO.toml [--valve MODE] [--out result.npz] [--csv result.csv] [--plot fig.png]
    powervalve demo [--out DIR]
    powervalve bench [--json FILE]
    powervalve view RESULT.npz [--original ORIGINAL.npz]
    powervalve inspect URDF
    powervalve montecarlo SCENARIO --samples N [--seed S] [--workers W] [--scheduler ADDRESS]
                          --out results.csv [--plot hist.png] [--beyond F]

Bad input ends with one line ``powervalve: error: ...`` on stderr and exit status 2 (usage)
or 1 (anything else); never a traceback, unless ``--debug`` is given.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from .exceptions import PowerValveError
from .resources import bundled_scenario

if TYPE_CHECKING:
    from .trajectory import Trajectory
from .valve import DEFAULT_MODE, MODES


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line, exit status 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"powervalve: error: {message} (see '{self.prog} --help')\n")
        raise SystemExit(2)


def _progress_bar(
    enabled: bool, label: str, unit: str = "step"
) -> tuple[Callable[[int, int], None] | None, Callable[[], None]]:
    """A tqdm progress callback for long runs on a terminal, and its closer."""
    if not enabled or not sys.stderr.isatty():
        return None, lambda: None
    from tqdm import tqdm

    bar: list[tqdm] = []  # type: ignore[type-arg]

    def update(k: int, n: int) -> None:
        if not bar:
            bar.append(tqdm(total=n, desc=label, unit=unit, leave=False, file=sys.stderr))
        bar[0].update(k - bar[0].n)

    return update, lambda: bar[0].close() if bar else None


class _Collect(logging.Handler):
    """Keeps the warnings that a run logs, for the summary."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        msg = record.getMessage()
        if msg not in self.messages:
            self.messages.append(msg)


_WARNINGS = _Collect()


def _run_scenario(scenario, mode: str | None, label: str):  # type: ignore[no-untyped-def]
    from .simulate import simulate

    long_run = scenario.duration > 1.0
    progress, close = _progress_bar(long_run, label)
    logger = logging.getLogger("powervalve")
    logger.addHandler(_WARNINGS)
    try:
        return simulate(scenario, mode=mode, progress=progress)
    finally:
        logger.removeHandler(_WARNINGS)
        close()


def _print_warnings() -> None:
    for msg in _WARNINGS.messages:
        print(f"warning: {msg}")


def cmd_run(args: argparse.Namespace) -> int:
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario)
    t0 = time.perf_counter()
    tr = _run_scenario(scenario, args.valve, f"run ({args.valve or scenario.mode or DEFAULT_MODE})")
    elapsed = time.perf_counter() - t0
    if args.out:
        tr.save(args.out)
    if args.csv:
        tr.save_csv(args.csv)
    original = None
    if args.plot or args.html:
        original = tr if tr.mode == "none" else _run_scenario(scenario, "none", "run (none)")
    if args.plot and original is not None:
        from .plot import figure2

        figure2(original, tr, args.plot)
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
    from .plot import figure2
    from .scenario import load_scenario

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PowerValveError(f"cannot create output directory '{out}': {exc.strerror}") from None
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
    from .viz import animation_html

    system = scenario.system()
    animation_html(system, planned, out / "animation.html", original=original)
    animation_html(system, move_run, out / "animation_planned.html", original=original)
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
              f"{'valve on [s]':>13}{'not held':>9}{'  settled [s]' if settle else ''}  final position")  # fmt: skip
    print(header)
    print("-" * len(header))
    for label, tr in rows:
        finals = ", ".join(
            f"{n} = {tr.coordinate(n)[-1]:.4f}" for n in tr.actuated if n in tr.q_names
        )
        moves = f"  {_settle_text(tr, scenario):>11}" if settle else ""
        print(
            f"{label:<18}{tr.peak_energy:>13.5f}{tr.peak_ratio:>11.4f}{tr.energy[-1]:>12.2e}"
            f"{tr.active_time:>13.2f}{tr.cannot_hold_steps:>9d}{moves}  {finals}"
        )
    print(
        f"(simulated in {elapsed:.2f} s; 'not held': samples where the valve reported that the bound "
        "may not hold, CANNOT_HOLD or UNRESOLVED)"
    )


def _settle_text(tr, scenario) -> str:  # type: ignore[no-untyped-def]
    from .metrics import move_settle_times

    return " / ".join(
        "-" if s == float("inf") else f"{s:.2f}" for s in move_settle_times(tr, scenario.targets)
    )


def cmd_view(args: argparse.Namespace) -> int:
    from .system import UnderactuatedSystem
    from .trajectory import Trajectory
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
        from . import robots  # a robot's name: example-robot-data's URDF of it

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
    return 0


def _add_montecarlo(sub: Any) -> None:
    mc = sub.add_parser(
        "montecarlo",
        help="closed-loop runs of plants drawn from a scenario's uncertainty box, on Dask",
    )
    mc.add_argument("scenario", help="scenario TOML file with an [uncertainty.<link>] table")
    mc.add_argument("--samples", type=int, required=True, help="how many plants")
    mc.add_argument("--seed", type=int, default=0, help="seed of the draw (default 0)")
    mc.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    mc.add_argument(
        "--scheduler", help="an existing Dask scheduler, tcp://host:port (instead of local workers)"
    )
    mc.add_argument("--out", required=True, help="write one CSV row per sample here")
    mc.add_argument("--plot", help="write a histogram of peak E_u / E_umax here (PNG)")
    mc.add_argument(
        "--beyond",
        type=float,
        default=1.0,
        help="draw from a box this many times as wide (default 1: the box itself)",
    )
    mc.set_defaults(func=cmd_montecarlo)  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="powervalve",
        description="Power-valve trajectory filtering for underactuated mechanisms.",
    )
    parser.add_argument("--debug", action="store_true", help="show a traceback on errors")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"powervalve {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    _add_run(sub)
    _add_view(sub)
    _add_montecarlo(sub)
    insp = sub.add_parser(
        "inspect", help="list a URDF's joints and links, and suggest the unactuated ones"
    )
    insp.add_argument(
        "urdf",
        help="URDF file, or a robot of example-robot-data (powervalve.robots: ur5, talos, ...)",
    )
    insp.set_defaults(func=cmd_inspect)
    demo = sub.add_parser(
        "demo", help="the paper's tower-crane scenario: unfiltered, filtered, and planned"
    )
    demo.add_argument("--out", default="demo_out", help="output directory (default: demo_out)")
    demo.add_argument(
        "--valve", choices=MODES, help="valve mode (default: the scenario's, 'paper')"
    )
    demo.set_defaults(func=cmd_demo)
    bench = sub.add_parser("bench", help="per-step cost of the valve, and planning time")
    bench.add_argument("--json", help="also write the results as JSON here")
    bench.add_argument("--quick", action="store_true", help="fewer repeats (for smoke tests)")
    bench.set_defaults(func=cmd_bench)
    return parser


def _add_run(sub: Any) -> None:
    run = sub.add_parser("run", help="simulate a scenario file")
    run.add_argument("scenario", help="scenario TOML file")
    run.add_argument(
        "--valve",
        choices=MODES,
        help=f"valve mode (default: the scenario's, else '{DEFAULT_MODE}')",
    )
    run.add_argument("--out", help="write the result .npz here")
    run.add_argument("--csv", help="write the result as CSV here")
    run.add_argument(
        "--plot", help="write the Fig. 2 style PNG here (runs the unfiltered case too)"
    )
    run.add_argument(
        "--html", help="write a self-contained Meshcat animation here (with the unfiltered ghost)"
    )
    run.add_argument(
        "--package-dir", action="append", help="folder for package:// mesh URIs (repeatable)"
    )
    run.set_defaults(func=cmd_run)


def _add_view(sub: Any) -> None:
    view = sub.add_parser("view", help="play a result file in a live Meshcat viewer on 127.0.0.1")
    view.add_argument("result", help="result .npz")
    view.add_argument("--original", help="a second result to show as a translucent ghost")
    view.add_argument("--urdf", help="the URDF (default: the one the result names)")
    view.add_argument(
        "--package-dir", action="append", help="folder for package:// mesh URIs (repeatable)"
    )
    view.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    view.add_argument("--host", default="127.0.0.1",
                      help="address of every listener (default 127.0.0.1, this machine only)")  # fmt: skip
    view.set_defaults(func=cmd_view)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except PowerValveError as exc:
        if args.debug:
            raise
        sys.stderr.write(f"powervalve: error: {_one_line(str(exc))}\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write("powervalve: interrupted\n")
        return 130
    except Exception as exc:  # a bug: still one line, with the way to see more
        if args.debug:
            raise
        sys.stderr.write(
            f"powervalve: error: internal error ({type(exc).__name__}: {_one_line(str(exc))}); "
            "rerun with --debug for a traceback\n"
        )
        return 1


def _one_line(text: str) -> str:
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
