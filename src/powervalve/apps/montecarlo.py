"""Monte Carlo over the plants of a scenario's uncertainty box, on Dask (docs/design.md §8).

Plants are drawn uniformly from the scenario's ``[uncertainty]`` box (or from a box ``beyond``
times as wide, to show where the promise ends), in this process and from one seed, so the
table does not depend on how many workers ran it. Each plant runs the scenario in closed
loop (:class:`powervalve.sim.plants.ModelPlant`) under the scenario's valve, which knows only the
box. The samples run on ``dask.distributed``: a ``LocalCluster`` of worker processes by
default, or any cluster through its client; the code path is the same.
"""

from __future__ import annotations

import csv
import logging
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError, OutputError, ScenarioError
from ..extras import require
from ..sim.scenario import Scenario
from ..sim.scenario_file import load_scenario

#: A plant holds the bound when its true peak E_u is at most this many times E_umax.
HOLD_RATIO = 1.0

#: The valve statuses counted per sample (their column is the name in lower case).
_COUNTED = ("CANNOT_HOLD", "UNRESOLVED", "RECOVERING")


@dataclass
class MonteCarloResult:
    """One row per sample; ``columns`` names them (see :func:`montecarlo`)."""

    columns: list[str]
    rows: list[list[float]]
    seconds: float
    """Wall time of the samples, from the first submission to the last result [s]."""
    workers: int
    beyond: float = 1.0
    failures: list[str] = field(default_factory=list)

    def column(self, name: str) -> np.ndarray:
        return np.array([r[self.columns.index(name)] for r in self.rows], dtype=float)

    @property
    def samples_per_second(self) -> float:
        return len(self.rows) / self.seconds if self.seconds > 0 else math.inf

    @property
    def speedup(self) -> float:
        """The samples' own run times summed, over the wall time: how many workers' worth
        of work ran at once (1 worker would take the sum)."""
        return float(np.sum(self.column("seconds"))) / self.seconds if self.rows else 0.0

    @property
    def held(self) -> int:
        """Samples whose true peak E_u stayed within HOLD_RATIO E_umax."""
        return int(np.sum(self.column("peak_ratio") <= HOLD_RATIO)) if self.rows else 0

    def write_csv(self, path: str | os.PathLike[str]) -> None:
        """Write the table (a header line, then one row per sample); nothing partial."""
        p = Path(path)
        tmp = p.with_name(p.name + ".part")
        try:
            with open(tmp, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(self.columns)
                for r in self.rows:
                    w.writerow([int(x) if name in _INTEGER else f"{x:.10g}"
                                for name, x in zip(self.columns, r, strict=True)])  # fmt: skip
            os.replace(tmp, p)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise OutputError(str(p), exc.strerror or str(exc)) from None

    def summary(self) -> str:
        n = len(self.rows)
        peak = self.column("peak_ratio")
        lines = [
            f"samples: {n} (box x{self.beyond:g}), held (peak E_u ≤ {HOLD_RATIO:g} E_umax): "
            f"{self.held} ({100.0 * self.held / max(n, 1):.1f} %)",
            f"peak E_u / E_umax: median {np.median(peak):.4f}, max {np.max(peak):.4f}"
            if n
            else "peak E_u / E_umax: no sample ran to its end",
        ]
        broke = peak > HOLD_RATIO
        for name in _COUNTED:
            c = self.column(name.lower())
            lines.append(f"{name} reported: in {int(np.sum(c > 0))} of the {n} runs "
                         f"({_MEANING[name]}); in {int(np.sum(c[broke] > 0))} of the "
                         f"{int(np.sum(broke))} that broke the bound")  # fmt: skip
        one = len(self.rows) / max(float(np.sum(self.column("seconds"))), 1e-12)
        lines.append(
            f"throughput: {self.samples_per_second:.2f} samples/s on {self.workers} worker(s); "
            f"1 worker: {one:.2f} samples/s (from the samples' own run times); "
            f"speedup {self.speedup:.2f}x"
        )
        return "\n".join(lines)


_INTEGER = {"sample", "cannot_hold", "unresolved", "recovering"}
#: What each status counted in the summary means (RECOVERING is no failure: over a box, the
#: worst vertex model's E_u can pass E_umax while the plant's stays below it).
_MEANING = {
    "CANNOT_HOLD": "the valve found no acceleration that holds the bound",
    "UNRESOLVED": "the motion was too fast for the sampling period",
    "RECOVERING": "a model's E_u started a sample above E_umax and was brought down; not a failure",
}


def montecarlo(
    scenario: Scenario | str | os.PathLike[str],
    samples: int,
    *,
    seed: int = 0,
    beyond: float = 1.0,
    client: Any = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> MonteCarloResult:
    """Run ``samples`` plants drawn from the scenario's uncertainty box in closed loop.

    Args:
        scenario: A scenario with an ``[uncertainty]`` table, or its path.
        samples: How many plants.
        seed: The draw's seed.
        beyond: Draw from the box this many times as wide about its centre (1: the box).
        client: A ``dask.distributed.Client``; None starts a ``LocalCluster`` of ``workers``
            processes (default: the machine's cores) for this call. The workers of another
            cluster need powervalve and the scenario's URDF at the same path.
        progress: Called as ``progress(done, samples)``.

    Returns:
        The table: ``sample``, one column per drawn parameter (``link.parameter``),
        ``peak_ratio`` (the plant's true peak E_u over E_umax, on its fine grid),
        ``settle_1`` … (each move's settle time [s], inf when it does not),
        ``final_energy`` [J], ``target_error`` (the largest |q_a − target| at the end),
        the counts of ``cannot_hold``, ``unresolved`` and ``recovering`` steps, and
        ``seconds``, the sample's own run time on its worker.

    Raises:
        ScenarioError: The scenario has no ``[uncertainty]`` table.
        ConfigurationError: samples < 1, beyond ≤ 0 or workers < 1.
    """
    if not isinstance(scenario, Scenario):  # absolute paths: workers may run elsewhere
        scenario = load_scenario(Path(scenario).resolve())
    if scenario.uncertainty is None:
        raise ScenarioError(
            "montecarlo needs an [uncertainty.<link>] table: the box to draw plants from",
            str(scenario.path) if scenario.path else None,
            "uncertainty",
        )
    samples = _count("samples", samples)
    beyond = float(beyond)
    if not math.isfinite(beyond) or beyond <= 0.0:
        raise ConfigurationError(f"beyond must be a positive factor, got {beyond}", "beyond")
    scenario.valve(scenario.system())  # errors here, once, rather than in every worker
    box = scenario.uncertainty if beyond == 1.0 else scenario.uncertainty.widened(beyond)
    rng = np.random.default_rng(seed)
    draws = [box.sample(rng) for _ in range(samples)]
    names = [f"{link}.{p}" for link, p in box.names]
    own = client is None
    cluster = None
    if own:
        client, cluster = _local_client(_count("workers", workers or os.cpu_count() or 1))
    try:
        rows, seconds, failures = _run_all(client, scenario, draws, progress)
        n_workers = len(client.scheduler_info().get("workers", {})) or 1
    finally:
        if cluster is not None:
            client.close()
            cluster.close()
    moves = len(scenario.targets)
    columns = ["sample", *names, "peak_ratio", *[f"settle_{i + 1}" for i in range(moves)],
               "final_energy", "target_error", *[c.lower() for c in _COUNTED], "seconds"]  # fmt: skip
    return MonteCarloResult(columns, rows, seconds, n_workers, beyond, failures)


def _count(name: str, value: Any) -> int:
    n = int(value)
    if n < 1:
        raise ConfigurationError(f"{name} must be ≥ 1, got {value}", name, value)
    return n


def _local_client(workers: int) -> tuple[Any, Any]:
    require("montecarlo")
    from dask.distributed import Client, LocalCluster

    # the workers' own logs stay quiet: montecarlo() reports each sample that failed
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address="127.0.0.1:0",
                           silence_logs=logging.CRITICAL)  # fmt: skip
    return Client(cluster), cluster


def _run_all(client: Any, scenario: Scenario, draws: Sequence[dict[str, dict[str, float]]],
             progress: Callable[[int, int], None] | None) -> tuple[list[list[float]], float, list[str]]:  # fmt: skip
    from dask.distributed import as_completed

    client.run(_warm, scenario)  # each worker imports and builds once, off the clock
    shared = client.scatter(scenario, broadcast=True)
    t0 = time.perf_counter()
    futures = [client.submit(run_sample, shared, i, p, pure=False) for i, p in enumerate(draws)]
    rows: list[list[float]] = [[] for _ in draws]
    failures: list[str] = []
    where = {f.key: i for i, f in enumerate(futures)}
    for done, fut in enumerate(as_completed(futures), start=1):
        i = where[fut.key]
        try:
            rows[i] = fut.result()
        except Exception as exc:  # a plant that fails is a finding, not a crash
            failures.append(f"sample {i}: {type(exc).__name__}: {exc}")
        if progress is not None:
            progress(done, len(draws))
    return [r for r in rows if r], time.perf_counter() - t0, failures


_CACHE: dict[str, Any] = {}


def _warm(scenario: Scenario) -> None:
    _prepared(scenario)


def _prepared(scenario: Scenario) -> Any:
    """The scenario's nominal system and valve, built once per worker process."""
    key = repr(scenario)
    if key not in _CACHE:
        system = scenario.system()
        _CACHE.clear()
        _CACHE[key] = (system, scenario.valve(system))
    return _CACHE[key]


def run_sample(
    scenario: Scenario, index: int, parameters: dict[str, dict[str, float]]
) -> list[float]:
    """One plant in closed loop: the row of :func:`montecarlo` (runs on a worker)."""
    from ..model.joint_values import resolve_targets
    from ..model.uncertainty import perturbed_system
    from ..sim.metrics import move_settle_times
    from ..sim.plants import ModelPlant
    from ..sim.rollout import rollout
    from ..valve import ValveStatus

    t0 = time.perf_counter()
    system, valve = _prepared(scenario)
    plant = ModelPlant(perturbed_system(system, parameters), scenario.substeps)
    tr = rollout(valve, scenario.reference(system), scenario.initial_configuration(system),
                 duration=scenario.duration, plant=plant)  # fmt: skip
    drawn = [x for table in parameters.values() for x in table.values()]
    goals = resolve_targets(system, scenario.targets, tr.q[0])  # each with the earlier ones'
    goal = goals[-1][1] if goals else tr.q[0]
    error = float(np.max(np.abs(tr.q[-1][system.sqa] - goal[system.sqa]), initial=0.0))
    counts = [int(np.sum(tr.status == int(ValveStatus[c]))) for c in _COUNTED]
    return [index, *drawn, float(np.max(tr.energy_peak)) / scenario.energy_limit,
            *move_settle_times(tr, scenario.targets), float(tr.energy[-1]), error, *counts,
            time.perf_counter() - t0]  # fmt: skip
