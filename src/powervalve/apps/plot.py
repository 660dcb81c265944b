"""Figures (matplotlib is imported here only, with the non-interactive Agg backend)."""

from __future__ import annotations

import io
import os
from typing import Any

import numpy as np

from ..extras import require
from ..sim.files import write_atomically
from ..sim.trajectory import Trajectory

ORIGINAL = dict(color="#ff7f0e", linestyle=":", linewidth=2.0, label="original")
PLANNED = dict(color="#1f77b4", linestyle="-", linewidth=1.6, label="power valve")
LIMIT: dict[str, Any] = dict(color="#d62728", linestyle="-.", linewidth=1.4)
PLANNER = dict(color="#2ca02c", linestyle="--", linewidth=1.6, label="planned move + valve")


def figure2(
    original: Trajectory,
    planned: Trajectory,
    path: str | os.PathLike[str],
    title: str | None = None,
    planner: Trajectory | None = None,
    original_label: str = "original",
) -> None:
    """The paper's Fig. 2 for any run pair, written atomically as PNG (see :func:`figure`)."""
    require("plot")
    import matplotlib.pyplot as plt

    fig = figure(original, planned, title, planner, original_label)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_atomically(path, lambda fh: fh.write(buf.getvalue()))


def figure(
    original: Trajectory,
    planned: Trajectory,
    title: str | None = None,
    planner: Trajectory | None = None,
    original_label: str = "original",
) -> Any:
    """The panels of the paper's Fig. 2 for any chain: the first two actuated coordinates
    and the first two unactuated ones (a continuous joint, stored as (cos, sin), as its
    unwrapped angle; angles in degrees), P_u with P_umax, and E_u with E_umax; no empty
    panel. Original motion dotted orange, planned motion solid blue, limits dash-dotted
    red; ``planner``, a run of the move planner, dashed green. ``original_label`` names the
    run without the valve ("original": the reference unfiltered; a planned scenario's is the
    plan without the valve). An odd number of coordinate panels: the last spans the row.
    Returns the figure."""
    require("plot")
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    coords = _coords(planned, planned.actuated)[:2] + _coords(planned, planned.unactuated)[:2]
    rows = (len(coords) + 1) // 2 + 1
    fig = plt.figure(figsize=(11, 3 * rows))
    grid = fig.add_gridspec(rows, 2)
    first: dict[str, Any] = dict(ORIGINAL, label=original_label)
    runs: list[tuple[Trajectory, dict[str, Any]]] = [(original, first), (planned, PLANNED)] + (
        [(planner, PLANNER)] if planner is not None else []
    )
    slots: list[Any] = []
    for i, (name, unit) in enumerate(coords):
        cell = grid[i // 2, :] if i == len(coords) - 1 and i % 2 == 0 else grid[i // 2, i % 2]
        ax = fig.add_subplot(cell, sharex=slots[0] if slots else None)
        slots.append(ax)
        for tr, style in runs:
            ax.plot(tr.t, coordinate_series(tr, name), **style)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    share = slots[0] if slots else None
    power_ax = fig.add_subplot(grid[rows - 1, 0], sharex=share)
    energy_ax = fig.add_subplot(grid[rows - 1, 1], sharex=share or power_ax)
    _power_panel(power_ax, runs, planned)
    ax = energy_ax
    for tr, style in runs:
        ax.plot(tr.t, tr.energy, **style)
    ax.axhline(planned.energy_limit, label="$E_{u\\max}$", **LIMIT)
    ax.set_ylabel("$E_u$ [J]")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    if slots:
        slots[0].legend(loc="best", fontsize=8)
    fig.suptitle(
        title
        or (
            f"Power valve ({planned.mode}): peak $E_u$ {planned.peak_energy:.4f} J vs "
            f"{original.peak_energy:.4f} J ({original_label}), $E_{{u\\max}}$ = {planned.energy_limit:g} J"
        )
    )
    fig.tight_layout()
    return fig


def _power_panel(
    ax: Any, runs: list[tuple[Trajectory, dict[str, Any]]], planned: Trajectory
) -> None:
    """P_u of each run, and P_umax where it falls within the panel (it is huge while E_u is
    small: drawn there, it would only stretch the axis or cross it as vertical strokes)."""
    for tr, style in runs:
        ax.plot(tr.t[:-1], tr.power, **style)
    hi = max(max(float(np.max(tr.power)) for tr, _ in runs), 1e-9)
    lo = min(min(float(np.min(tr.power)) for tr, _ in runs), 0.0)
    pad = 0.15 * (hi - lo)
    ylo, yhi = lo - pad, hi + pad
    limit = np.where(
        (planned.power_limit >= ylo) & (planned.power_limit <= yhi), planned.power_limit, np.nan
    )
    ax.plot(planned.t[:-1], limit, label="$P_{u\\max}$ (where within the panel)", **LIMIT)
    ax.set_ylim(ylo, yhi)
    ax.set_ylabel("$P_u$ [W]")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)


def coordinate_series(tr: Trajectory, joint: str) -> np.ndarray:
    """A joint's position over time, for plotting: metres for prismatic joints, degrees for
    the others; a continuous joint's (cos, sin) as its unwrapped angle."""
    if joint in tr.q_names:
        x = tr.q[:, tr.q_names.index(joint)]
        return x if joint in tr.prismatic else np.degrees(x)
    c, s = tr.q[:, tr.q_names.index(f"{joint}:0")], tr.q[:, tr.q_names.index(f"{joint}:1")]
    return np.degrees(np.unwrap(np.arctan2(s, c)))


def _coords(tr: Trajectory, joints: list[str]) -> list[tuple[str, str]]:
    """(name, unit) of the joints among ``joints`` that have one angle or length: 1-coordinate
    joints, and continuous joints (nq = 2: cos, sin; nv = 1)."""
    out = []
    for j in joints:
        if j in tr.q_names:
            out.append((j, "m" if j in tr.prismatic else "deg"))
        elif f"{j}:1" in tr.q_names and f"{j}:2" not in tr.q_names and j in tr.v_names:
            out.append((j, "deg"))
    return out


def peak_histogram(result: Any, path: str | os.PathLike[str]) -> None:
    """A :class:`powervalve.apps.montecarlo.MonteCarloResult`'s peak E_u / E_umax per plant, as a
    histogram with the limit marked, written atomically as PNG."""
    require("plot")
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    peak = result.column("peak_ratio")
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.hist(peak, bins=min(60, max(10, peak.size // 10)), color=str(PLANNED["color"]), alpha=0.8)
    ax.axvline(1.0, label="$E_{u\\max}$", **LIMIT)  # type: ignore[arg-type]
    ax.set_xlabel("true peak $E_u$ / $E_{u\\max}$ of the plant")
    ax.set_ylabel("plants")
    ax.set_title(
        f"{peak.size} plants (box x{result.beyond:g}): {result.held} hold the bound, "
        f"max {np.max(peak):.4f}"
    )
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_atomically(path, lambda fh: fh.write(buf.getvalue()))
