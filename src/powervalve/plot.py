"""Figures (matplotlib is imported here only, with the non-interactive Agg backend)."""

from __future__ import annotations

import io
import os

import numpy as np

from .io import write_atomically
from .trajectory import Trajectory

ORIGINAL = dict(color="#ff7f0e", linestyle=":", linewidth=2.0, label="original")
PLANNED = dict(color="#1f77b4", linestyle="-", linewidth=1.6, label="power valve")
LIMIT = dict(color="#d62728", linestyle="-.", linewidth=1.4)
PLANNER = dict(color="#2ca02c", linestyle="--", linewidth=1.6, label="planned move + valve")


def figure2(
    original: Trajectory,
    planned: Trajectory,
    path: str | os.PathLike[str],
    title: str | None = None,
    planner: Trajectory | None = None,
) -> None:
    """The six panels of the paper's Fig. 2 for any run pair, written atomically as PNG.

    Panels: the first two actuated coordinates, the first two unactuated coordinates
    (angles in degrees), P_u with P_umax, and E_u with E_umax. Original motion dotted
    orange, planned motion solid blue, limits dash-dotted red; ``planner``, a run of the
    move planner, dashed green.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    act = _coords(planned, planned.actuated)[:2]
    una = _coords(planned, planned.unactuated)[:2]
    panels = act + una
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    t = planned.t
    for ax, (name, idx, angular) in zip(axes.flat[:4], panels, strict=False):
        scale = 180.0 / np.pi if angular else 1.0
        ax.plot(original.t, original.q[:, idx] * scale, **ORIGINAL)
        ax.plot(t, planned.q[:, idx] * scale, **PLANNED)
        if planner is not None:
            ax.plot(planner.t, planner.q[:, idx] * scale, **PLANNER)
        ax.set_ylabel(f"{name} [{'deg' if angular else 'm'}]")
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(panels) : 4]:
        ax.set_visible(False)

    ax = axes[2, 0]
    tk = t[:-1]
    ax.plot(original.t[:-1], original.power, **ORIGINAL)
    ax.plot(tk, planned.power, **PLANNED)
    if planner is not None:
        ax.plot(planner.t[:-1], planner.power, **PLANNER)
    ax.plot(tk, planned.power_limit, label="$P_{u\\max}$", **LIMIT)
    runs = [original, planned] + ([planner] if planner is not None else [])
    hi = max(max(float(np.max(r.power)) for r in runs), 1e-9)
    lo = min(min(float(np.min(r.power)) for r in runs), 0.0)
    pad = 0.15 * (hi - lo)
    ax.set_ylim(lo - pad, hi + pad)  # P_umax is huge when E_u is small: clip to P_u's range
    ax.set_ylabel("$P_u$ [W]")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)

    ax = axes[2, 1]
    ax.plot(original.t, original.energy, **ORIGINAL)
    ax.plot(t, planned.energy, **PLANNED)
    if planner is not None:
        ax.plot(planner.t, planner.energy, **PLANNER)
    ax.axhline(planned.energy_limit, label="$E_{u\\max}$", **LIMIT)
    ax.set_ylabel("$E_u$ [J]")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(
        title
        or (
            f"Power valve ({planned.mode}): peak $E_u$ {planned.peak_energy:.4f} J vs "
            f"{original.peak_energy:.4f} J unfiltered, $E_{{u\\max}}$ = {planned.energy_limit:g} J"
        )
    )
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_atomically(path, lambda fh: fh.write(buf.getvalue()))


def _coords(tr: Trajectory, joints: list[str]) -> list[tuple[str, int, bool]]:
    """(name, q index, is angular) of the 1-coordinate joints among ``joints``."""
    out = []
    for j in joints:
        if j in tr.q_names:
            out.append((j, tr.q_names.index(j), not _is_prismatic_name(tr, j)))
    return out


def _is_prismatic_name(tr: Trajectory, joint: str) -> bool:
    return joint in tr.prismatic
