"""The ``powervalve`` command line.

    powervalve run SCENARIO.toml [--valve MODE] [--out result.npz] [--csv result.csv] [--plot fig.png]
    powervalve demo [--out DIR]
    powervalve bench [--json FILE]
    powervalve view RESULT.npz [--original ORIGINAL.npz]
    powervalve inspect URDF
    powervalve montecarlo SCENARIO --samples N [--seed S] [--workers W] [--scheduler ADDRESS]
                          --out results.csv [--plot hist.png] [--beyond F]

The commands themselves are in :mod:`powervalve.apps.commands`. Bad input ends with one line ``powervalve: error: ...`` on stderr and exit status 2 (usage)
or 1 (anything else); never a traceback, unless ``--debug`` is given.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from ..exceptions import PowerValveError
from ..valve import DEFAULT_MODE, MODES
from . import commands


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line, exit status 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"powervalve: error: {message} (see '{self.prog} --help')\n")
        raise SystemExit(2)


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
    mc.set_defaults(func=commands.cmd_montecarlo)  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="powervalve",
        description="Power-valve trajectory filtering for underactuated mechanisms.",
    )
    parser.add_argument("--debug", action="store_true", help="show a traceback on errors")
    from ..version import __version__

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
        help="URDF file, or a robot of example-robot-data (powervalve.model.robots: ur5, talos, ...)",
    )
    insp.set_defaults(func=commands.cmd_inspect)
    demo = sub.add_parser(
        "demo", help="the paper's tower-crane scenario: unfiltered, filtered, and planned"
    )
    demo.add_argument("--out", default="demo_out", help="output directory (default: demo_out)")
    demo.add_argument(
        "--valve", choices=MODES, help="valve mode (default: the scenario's, 'paper')"
    )
    demo.set_defaults(func=commands.cmd_demo)
    bench = sub.add_parser("bench", help="per-step cost of the valve, and planning time")
    bench.add_argument("--json", help="also write the results as JSON here")
    bench.add_argument("--quick", action="store_true", help="fewer repeats (for smoke tests)")
    bench.set_defaults(func=commands.cmd_bench)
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
    run.set_defaults(func=commands.cmd_run)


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
    view.set_defaults(func=commands.cmd_view)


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
