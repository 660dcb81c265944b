"""The default valve with actuator limits on random serial chains from two generators that
differ (axes, joint mixes, masses, limits, dt), neither of which the tests use.

For each chain: the unfiltered PD run gives its peak E_u and the largest |a_ref,j| per joint;
E_umax is that peak over a random ratio, and ``acceleration_limit`` is 3× those largest
|a_ref,j| (the issue's setting). Then the default valve runs with the limit. Per run:
- an *unreported excess*: a sample whose fine-grid peak exceeds E_umax (1 + 1e-3) without
  CANNOT_HOLD or UNRESOLVED reported at it or before it in the run;
- *early*: the first report comes at least one sample before the first excess;
- |a_j| ≤ limit_j on every sample; the filtered peak against the unfiltered one;
- the CPU time of the closed loop with the limits over the same loop without them
  (``limits_cpu_ratio``, over the runs of a generator where both loops ran to their end).

The same loop without the limits is judged the same way (the ``*_no_limits`` fields and the
summary's ``no_limits``): the default valve as most users run it, without an actuator model.

    python benchmarks/random_chains.py [--runs 215] [--workers 2] [--json benchmarks/results/random_chains.json]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass

import numpy as np

TOLERANCE = 1e-3


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _inertial(rng: np.random.Generator, mass: float, com: np.ndarray, spread: float) -> str:
    R = _rotation(rng)
    moments = rng.uniform(0.2, 1.0, 3) * spread * mass
    moments[2] = min(moments[2], moments[0] + moments[1])  # triangle inequality
    I = R @ np.diag(moments) @ R.T
    return (f'<inertial><origin xyz="{com[0]:.4f} {com[1]:.4f} {com[2]:.4f}"/><mass value="{mass:.4f}"/>'
            f'<inertia ixx="{I[0, 0]:.6g}" ixy="{I[0, 1]:.6g}" ixz="{I[0, 2]:.6g}" iyy="{I[1, 1]:.6g}" '
            f'iyz="{I[1, 2]:.6g}" izz="{I[2, 2]:.6g}"/></inertial>')  # fmt: skip


def _joint(
    name: str, kind: str, parent: str, child: str, axis: np.ndarray, xyz: np.ndarray, passive: bool
) -> str:
    limit = (
        ""
        if kind == "continuous"
        else f'<limit lower="-10" upper="10" effort="{0 if passive else 50}" velocity="20"/>'
    )
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz[0]:.4f} {xyz[1]:.4f} {xyz[2]:.4f}"/>'
            f'<axis xyz="{axis[0]:.5f} {axis[1]:.5f} {axis[2]:.5f}"/>{limit}</joint>')  # fmt: skip


@dataclass
class Chain:
    urdf: str
    unactuated: list[str]
    targets: list[tuple[float, dict[str, float]]]
    kp: float
    kd: float
    dt: float
    duration: float
    ratio: float
    gravity: list[float]


def generator_a(rng: np.random.Generator) -> Chain:
    """The issue's kind: 2–5 joints of any kind, random 3-D axes, origins and rotated
    inertias, gravity in 70 %, two target switches, dt of 2, 5 or 10 ms, limit 2–97× below."""
    n = int(rng.integers(2, 6))
    kinds = list(rng.choice(["revolute", "prismatic", "continuous"], n, p=[0.5, 0.25, 0.25]))
    return _chain(rng, kinds, axes=lambda: _unit(rng), masses=rng.uniform(0.2, 3.0, n),
                  dt=float(rng.choice([0.002, 0.005, 0.01])), ratio=float(np.exp(rng.uniform(np.log(2), np.log(97)))),
                  gravity=[0.0, 0.0, -9.81] if rng.random() < 0.7 else [0.0, 0.0, 0.0],
                  switches=2, kp=(2.0, 8.0), kd=(1.5, 5.0), spread=0.02)  # fmt: skip


def generator_b(rng: np.random.Generator) -> Chain:
    """Written to differ: 3–6 joints, mostly revolute, axes along ±x/±y/±z only, a heavy
    distal link (a payload, 2–10× the others), gravity always on and tilted up to 30°,
    three target switches, dt of 1, 4 or 8 ms, limit 1.5–300× below the unfiltered peak."""
    n = int(rng.integers(3, 7))
    kinds = list(rng.choice(["revolute", "prismatic", "continuous"], n, p=[0.7, 0.2, 0.1]))
    masses = rng.uniform(0.3, 1.5, n)
    masses[-1] *= rng.uniform(2.0, 10.0)
    axes = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    tilt = _rotation(rng) if rng.random() < 0.5 else np.eye(3)
    g = tilt @ np.array([0.0, 0.0, -9.81])
    g = g if g[2] < -9.81 * math.cos(math.radians(30)) else np.array([0.0, 0.0, -9.81])
    return _chain(rng, kinds, axes=lambda: axes[rng.integers(3)] * rng.choice([-1.0, 1.0]), masses=masses,
                  dt=float(rng.choice([0.001, 0.004, 0.008])), ratio=float(np.exp(rng.uniform(np.log(1.5), np.log(300)))),
                  gravity=list(g), switches=3, kp=(1.0, 15.0), kd=(1.0, 8.0), spread=0.05)  # fmt: skip


def _unit(rng: np.random.Generator) -> np.ndarray:
    x = rng.normal(size=3)
    return x / np.linalg.norm(x)


def _chain(rng, kinds, axes, masses, dt, ratio, gravity, switches, kp, kd, spread) -> Chain:  # type: ignore[no-untyped-def]
    n = len(kinds)
    rotary = [i for i, k in enumerate(kinds) if k != "prismatic"]
    if not rotary or (len(rotary) == n and n == 1):
        kinds[0] = "revolute"
        rotary = [0]
    k_u = int(rng.integers(1, min(len(rotary), n - 1) + 1))
    unact = sorted(int(i) for i in rng.choice(rotary, k_u, replace=False))
    links, joints = ['<link name="l0"/>'], []
    for i, kind in enumerate(kinds):
        length = rng.uniform(0.15, 0.6)
        xyz = rng.uniform(-0.3, 0.3, 3) * (1.0 if i else 0.0) + np.array(
            [0.0, 0.0, -length if i else 0.0]
        )
        joints.append(_joint(f"j{i}", str(kind), f"l{i}", f"l{i + 1}", axes(), xyz, i in unact))
        com = rng.uniform(-0.1, 0.1, 3) + np.array([0.0, 0.0, -length])
        links.append(
            f'<link name="l{i + 1}">{_inertial(rng, float(masses[i]), com, spread)}</link>'
        )
    urdf = '<robot name="random">' + "".join(links) + "".join(joints) + "</robot>"
    duration = 4.0 * switches
    targets = []
    for s in range(switches):
        goal = {f"j{i}": float(rng.uniform(-0.4, 0.4) if kinds[i] == "prismatic" else rng.uniform(-1.5, 1.5))
                for i in range(n) if i not in unact}  # fmt: skip
        targets.append((s * duration / switches, goal))
    return Chain(urdf, [f"j{i}" for i in unact], targets, float(rng.uniform(*kp)), float(rng.uniform(*kd)),
                 dt, duration, ratio, [float(x) for x in gravity])  # fmt: skip


@dataclass
class Outcome:
    generator: str
    seed: int
    ok: bool
    """The chain was usable (a positive unfiltered peak, a regular M_uu)."""
    nv: int = 0
    n_u: int = 0
    dt: float = 0.0
    ratio: float = 0.0
    unfiltered_peak_ratio: float = 0.0
    peak_ratio: float = 0.0
    active: bool = False
    """The valve changed the reference at some step."""
    excess: bool = False
    unreported: bool = False
    early: bool = True
    within_limits: bool = True
    above_unfiltered: bool = False
    nan: bool = False
    error: str = ""
    seconds: float = 0.0
    cpu_limits: float = 0.0
    """CPU time of the closed loop with the limits [s]."""
    cpu_no_limits: float = 0.0
    """... of the same closed loop without them [s]."""
    peak_ratio_no_limits: float = 0.0
    """The loop without the limits: its peak over E_umax, and its verdicts as above."""
    excess_no_limits: bool = False
    unreported_no_limits: bool = False
    above_unfiltered_no_limits: bool = False
    nan_no_limits: bool = False
    error_no_limits: str = ""


def run(generator: str, seed: int) -> Outcome:
    import powervalve as pv

    rng = np.random.default_rng(seed)
    chain = (generator_a if generator == "a" else generator_b)(rng)
    t0 = time.perf_counter()
    try:
        model = pv.urdf.build_model(chain.urdf)
        system = pv.UnderactuatedSystem(model, chain.unactuated, gravity=chain.gravity)
    except pv.PowerValveError as exc:
        return Outcome(generator, seed, False, error=str(exc)[:120])
    q0 = system.neutral()
    ref = lambda: pv.PDReference(system, chain.targets, chain.kp, chain.kd, start=q0)  # noqa: E731
    try:
        free = pv.rollout(
            pv.PowerValve(system, 1.0, chain.dt, mode="none"), ref(), q0, duration=chain.duration
        )
    except pv.PowerValveError as exc:
        return Outcome(generator, seed, False, error=str(exc)[:120])
    peak0 = float(np.max(free.energy_peak))
    if not (math.isfinite(peak0) and peak0 > 1e-9):
        return Outcome(generator, seed, False, error="no unactuated energy")
    limit = peak0 / chain.ratio
    accel = 3.0 * np.max(np.abs(free.a_ref), axis=0)
    accel = np.maximum(accel, 1e-3 * max(float(np.max(accel)), 1e-6))  # a joint the PD never moves
    out = Outcome(generator, seed, True, system.nv, system.n_u, chain.dt, chain.ratio, chain.ratio)
    runs = {}
    for key, box in (("limits", accel), ("no_limits", None)):
        c0 = time.process_time()
        try:
            valve = pv.PowerValve(system, limit, chain.dt, acceleration_limit=box)
            runs[key] = pv.rollout(valve, ref(), q0, duration=chain.duration)
        except pv.NonFiniteError as exc:
            runs[key] = str(exc)[:120]
        setattr(out, f"cpu_{key}", time.process_time() - c0)
    tr, free_tr = runs["limits"], runs["no_limits"]
    if isinstance(free_tr, str):
        out.nan_no_limits, out.error_no_limits = True, free_tr
    else:
        v = _verdicts(free_tr, limit, peak0)
        for name in ("peak_ratio", "excess", "unreported", "above_unfiltered", "nan"):
            setattr(out, f"{name}_no_limits", v[name])
    if isinstance(tr, str):
        out.nan, out.error = True, tr
        return out
    for name, value in _verdicts(tr, limit, peak0).items():
        setattr(out, name, value)
    out.within_limits = bool(np.all(np.abs(tr.a[:, system.idx_a]) <= accel * (1.0 + 1e-9)))
    out.seconds = time.perf_counter() - t0
    return out


def _verdicts(tr, limit: float, peak0: float) -> dict:  # type: ignore[no-untyped-def, type-arg]
    """A closed loop's peak over E_umax and its verdicts (see the module doc)."""
    import powervalve as pv

    peak = tr.energy_peak
    over = np.nonzero(peak > limit * (1.0 + TOLERANCE))[0]
    flagged = np.isin(tr.status, [int(pv.ValveStatus.CANNOT_HOLD), int(pv.ValveStatus.UNRESOLVED)])
    first_flag = int(np.argmax(flagged)) if flagged.any() else len(flagged)
    return {
        "peak_ratio": float(np.max(peak)) / limit,
        "nan": not bool(np.all(np.isfinite(peak))),
        "active": bool(tr.active.any()),
        "excess": bool(over.size),
        "unreported": bool(over.size and over[0] < first_flag),
        "early": bool(not over.size or first_flag < over[0]),
        "above_unfiltered": bool(np.max(peak) > peak0 * (1.0 + TOLERANCE)),
    }


def summary(rows: list[Outcome], generator: str) -> dict[str, float]:
    used = [r for r in rows if r.ok and r.generator == generator]
    both = [r for r in used if not (r.nan or r.nan_no_limits)]  # both loops ran to their end
    n = len(used)
    return {
        "runs": n,
        "unreported_excess": sum(r.unreported for r in used),
        "nan": sum(r.nan for r in used),
        "outside_limits": sum(not r.within_limits for r in used),
        "above_unfiltered_peak": sum(r.above_unfiltered for r in used),
        "reported_excess": sum(r.excess and not r.unreported for r in used),
        "active_runs": sum(r.active for r in used),
        "reported_excess_percent_of_active": 100.0
        * sum(r.excess for r in used)
        / max(sum(r.active for r in used), 1),
        "report_not_early": sum(r.excess and not r.early for r in used),
        "worst_peak_ratio": max((r.peak_ratio for r in used), default=0.0),
        "median_seconds": float(np.median([r.seconds for r in used])) if used else 0.0,
        "limits_cpu_ratio": sum(r.cpu_limits for r in both)
        / max(sum(r.cpu_no_limits for r in both), 1e-12),
        "no_limits": {
            "unreported_excess": sum(r.unreported_no_limits for r in used),
            "reported_excess": sum(r.excess_no_limits and not r.unreported_no_limits for r in used),
            "nan": sum(r.nan_no_limits for r in used),
            "above_unfiltered_peak": sum(r.above_unfiltered_no_limits for r in used),
            "worst_peak_ratio": max((r.peak_ratio_no_limits for r in used), default=0.0),
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=215, help="chains per generator")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", help="write the summary and every run here")
    args = parser.parse_args()
    jobs = [(g, s) for g in ("a", "b") for s in range(args.runs)]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run, *zip(*jobs, strict=True), chunksize=4))
    result = {g: summary(rows, g) for g in ("a", "b")}
    for g, s in result.items():
        print(
            f"generator {g}: "
            + ", ".join(
                f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in s.items()
            )
        )
    bad = [
        r
        for r in rows
        if r.ok
        and (
            r.unreported
            or r.nan
            or not r.within_limits
            or r.above_unfiltered
            or r.unreported_no_limits
            or r.nan_no_limits
            or r.above_unfiltered_no_limits
        )
    ]
    for r in bad[:20]:
        print("  ", asdict(r))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                {
                    "summary": result,
                    "machine": platform.platform(),
                    "runs": [asdict(r) for r in rows],
                },
                fh,
                indent=1,
            )


if __name__ == "__main__":
    main()
