"""The power valve beside its peers, on the paper's scenario and where shapers degrade.

Rows: the unfiltered PD; the paper's valve; the default valve; the move planner (minimum
time, planned on the design model, under the default valve on the plant); ZV and ZVD input shaping of
the targets (designed for the pendulum's natural frequency); PD with an acceleration limit
tuned by bisection until it just meets the energy limit; a CBF-QP solved by a QP solver
(qpsolvers + DAQP) with the paper's power constraint, as the cost reference for a projection.
Where the plant is not the design model, also: a robust plan over the box BOX, and that plan
followed by model-predictive replanning on the identified model, both under the valve over
BOX (the valve, the planner and the shapers know only the design model and the box).

Columns: peak E_u on the fine grid over E_umax; the settle time of each move (within 2 % of
the move, and staying there); the residual E_u at the end; the median per-step cost of the
filter (for the shapers and the limited PD: of the reference itself).

Variants: the paper's crane ("nominal"); the rope 20 % longer than the shapers' design
("rope +20 %"); the payload 50 % heavier ("payload +50 %"); the double-pendulum crane of the
battery ("double pendulum").

    pip install -e '.[bench]'
    python benchmarks/peers.py [--json benchmarks/results/peers.json] [--plot benchmarks/peers.png]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import powervalve as pv
from powervalve.sim import metrics
from powervalve.sim.plants import ModelPlant

ROOT = Path(__file__).resolve().parents[1]


class TimedValve(pv.PowerValve):
    """A valve that records how long each filter() call takes."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.times: list[float] = []

    def filter(self, q, v, a_ref, **kwargs):
        t0 = time.perf_counter_ns()
        out = super().filter(q, v, a_ref, **kwargs)
        self.times.append((time.perf_counter_ns() - t0) / 1e3)
        return out


class CBFQPValve(TimedValve):
    """min ½|a − a_ref|² s.t. wᵀa + b ≤ P_umax (the discrete CBF on h = E_umax − E_u with the
    paper's rate), solved by DAQP through qpsolvers. Reports E_u and P_u like mode "none"."""

    def __init__(self, system, energy_limit, dt):
        super().__init__(system, energy_limit, dt, mode="none")
        import qpsolvers  # noqa: F401  (fail early when the bench extra is missing)

    def filter(self, q, v, a_ref, **kwargs):
        import qpsolvers

        t0 = time.perf_counter_ns()
        dyn = self.system.dynamics(q, v)
        P_max = (self.energy_limit - dyn.energy) / self.dt
        n = a_ref.size
        bound = 50.0 * (1.0 + np.abs(a_ref).max())
        a = qpsolvers.solve_qp(np.eye(n), -a_ref, dyn.w[None, :], np.array([P_max - dyn.b]),
                               lb=-bound * np.ones(n), ub=bound * np.ones(n), solver="daqp")  # fmt: skip
        if a is None:  # infeasible within the box: the least-power corner
            a = -bound * np.sign(dyn.w)
        out = pv.PowerValve.filter(self, q, v, a)
        self.times.append((time.perf_counter_ns() - t0) / 1e3)
        return out._replace(
            active=bool(np.any(np.abs(a - a_ref) > 1e-12)),
            reference_power=float(dyn.w @ a_ref + dyn.b),
        )


class TimedReference:
    def __init__(self, ref):
        self.ref, self.times = ref, []

    def acceleration(self, t, q_a, v_a):
        t0 = time.perf_counter_ns()
        a = self.ref.acceleration(t, q_a, v_a)
        self.times.append((time.perf_counter_ns() - t0) / 1e3)
        return a


class LimitedPD:
    """The PD reference with every actuated acceleration clipped to ±limit."""

    def __init__(self, ref, limit):
        self.ref, self.limit = ref, limit

    def acceleration(self, t, q_a, v_a):
        return np.clip(self.ref.acceleration(t, q_a, v_a), -self.limit, self.limit)


def natural_frequencies(system: pv.UnderactuatedSystem, q: np.ndarray) -> np.ndarray:
    """Swing frequencies [rad/s] with the actuated joints held: eig(M_uu⁻¹ K_uu) at q."""
    m, d = system.model, system.data
    u = system.idx_u
    M = pin.crba(m, d, q)[np.ix_(u, u)]
    K = np.zeros((u.size, u.size))
    h = 1e-6
    for i, iv in enumerate(u):
        dv = np.zeros(m.nv)
        dv[iv] = h
        gp = pin.computeGeneralizedGravity(m, d, pin.integrate(m, q, dv))[u].copy()
        gm = pin.computeGeneralizedGravity(m, d, pin.integrate(m, q, -dv))[u].copy()
        K[:, i] = (gp - gm) / (2 * h)
    return np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real))


def shaped_targets(targets, impulses):
    """Convolve piecewise-constant targets with a shaper's impulses [(amplitude, delay)]."""
    out = [targets[0]]
    prev = dict(targets[0][1])
    for t0, goal in targets[1:]:
        acc = 0.0
        for amp, delay in impulses:
            acc += amp
            out.append((t0 + delay, {j: prev[j] + acc * (goal[j] - prev[j]) for j in goal}))
        prev = dict(goal)
    return out


def shaped_first(targets, impulses, start):
    """The first move too (from the start configuration), then the rest."""
    t0, goal = targets[0]
    first = []
    acc = 0.0
    for amp, delay in impulses:
        acc += amp
        first.append((t0 + delay, {j: start[j] + acc * (goal[j] - start[j]) for j in goal}))
    return first + shaped_targets(targets, impulses)[1:]


def settle_times(tr: pv.Trajectory, system, targets, start) -> list[float]:
    """Per move: time after the move's start until every actuated coordinate stays within
    2 % of the move's travel of its goal (until the next move starts)."""
    return metrics.settle_times(tr, targets, start)


def note_row(label: str, note: str) -> dict:
    """A row without figures: the method was refused or diverged."""
    return {
        "method": label,
        "peak_ratio": None,
        "settle_s": [],
        "residual_J": None,
        "step_us": None,
        "note": note,
    }


#: The box the plant is known to lie in, for the variants whose plant is not the design
#: model: the robust plan and the identified MPC rows plan over it, under the valve over it.
BOX = {"payload": {"mass": (0.5, 1.5), "com_scale": (0.8, 1.2)}}


def run_variant(name: str, scenario: pv.Scenario, urdf: Path | None, design_system=None):
    system = pv.UnderactuatedSystem.from_urdf(
        urdf or scenario.urdf, scenario.unactuated, gravity=scenario.gravity
    )
    design = design_system or system
    q0 = scenario.initial_configuration(system)
    start = {
        j: float(q0[system.model.joints[system.model.getJointId(j)].idx_q]) for j in system.actuated
    }
    base = pv.PDReference(system, scenario.targets, scenario.kp, scenario.kd, start=q0)
    L, dt, T = scenario.energy_limit, scenario.dt, scenario.duration
    omega = natural_frequencies(design, design.neutral())[0]
    period = 2 * np.pi / omega
    rows = []

    def record(label, tr, times):
        s = settle_times(tr, system, scenario.targets, start)
        rows.append({
            "method": label, "peak_ratio": tr.peak_ratio, "settle_s": s, "residual_J": float(tr.energy[-1]),
            "step_us": statistics.median(times) if times else float("nan"),
        })  # fmt: skip
        return tr

    trajectories = {}
    for label, mode, shed in (
        ("PD unfiltered", "none", None),
        ("paper valve", "paper", None),
        ("power valve (default)", None, "auto"),
        ("power valve, shed_time = 0.5 s", None, 0.5),
    ):
        try:
            valve = TimedValve(system, L, dt, mode=mode, shed_time=shed)
        except pv.ValveModeError:
            rows.append(note_row(label, "refused: M_ua not square"))
            continue
        try:
            tr = pv.rollout(valve, base, q0, duration=T)
        except pv.NonFiniteError:
            rows.append(note_row(label, "diverged"))
            continue
        trajectories[label] = record(label, tr, valve.times if mode != "none" else [])
    # the move planner (minimum time, the PD's own peak accelerations as limits), planned on
    # the design model from the state measured at each target's time, under the default
    # valve on the plant; the PD's a_ref depends on the actuated state only, so its peaks
    # are the same on every plant
    peaks = np.abs(trajectories["PD unfiltered"].a_ref).max(axis=0)
    limits = dict(zip(system.actuated, map(float, peaks), strict=True))
    # ... and with replanning from the measured state (every 0.5 s at most) once the motion
    # has left the plan: on the model it never does
    for key, label, replan in (
        ("planner", "planner, minimum time, + default valve", None),
        ("planner, replan", "planner, replan ≤ 2 Hz, + default valve", 0.5),
    ):
        planner = pv.PlannedReference(design, scenario.targets, energy_limit=L, acceleration_limit=limits,
                                      dt=dt, start=q0, kp=scenario.kp, kd=scenario.kd, replan=replan)  # fmt: skip
        valve = TimedValve(system, L, dt)
        tr = pv.rollout(valve, planner, q0, duration=T)
        trajectories[key] = record(label, tr, valve.times)
        rows[-1]["plan_s"] = tr.plan_time
        rows[-1]["plan_status"] = tr.plan_status
    # a plant that is not the design model but lies in BOX: a robust plan over the box, and
    # model-predictive replanning on the model the motion identifies, under the valve over BOX
    for key, label, extra in (
        () if design_system is None else (
            ("robust plan", "robust plan over the box, + valve over the box", {}),
            ("MPC identified", "robust plan, then MPC 5 Hz identified, + valve over the box",
             {"replan": 0.2, "iterations": 3, "identify": BOX}),
        )
    ):  # fmt: skip
        planner = pv.PlannedReference(design, scenario.targets, energy_limit=L, acceleration_limit=limits,
                                      dt=dt, start=q0, kp=scenario.kp, kd=scenario.kd,
                                      uncertainty=BOX, **extra)  # fmt: skip
        valve = TimedValve(design, L, dt, uncertainty=BOX)
        tr = pv.rollout(valve, planner, q0, duration=T, plant=ModelPlant(system, scenario.substeps))
        trajectories[key] = record(label, tr, valve.times)
        rows[-1]["plan_s"] = tr.plan_time
        rows[-1]["plan_status"] = tr.plan_status
    for label, imp in (
        ("ZV shaper", [(0.5, 0.0), (0.5, period / 2)]),
        ("ZVD shaper", [(0.25, 0.0), (0.5, period / 2), (0.25, period)]),
    ):
        ref = TimedReference(
            pv.PDReference(
                system,
                shaped_first(scenario.targets, imp, start),
                scenario.kp,
                scenario.kd,
                start=q0,
            )
        )
        tr = pv.rollout(pv.PowerValve(system, L, dt, mode="none"), ref, q0, duration=T)
        trajectories[label] = record(f"{label} (ω = {omega:.2f} rad/s)", tr, ref.times)
    # PD with |a| <= A, A by bisection to the largest value that meets the bound
    lo, hi = 1e-3, 1.0
    while (
        pv.rollout(
            pv.PowerValve(system, L, dt, mode="none"), LimitedPD(base, hi), q0, duration=T
        ).peak_ratio
        <= 1.0
    ):
        hi *= 2
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        ok = (
            pv.rollout(
                pv.PowerValve(system, L, dt, mode="none"),
                LimitedPD(base, mid),
                q0,
                duration=T,
            ).peak_ratio
            <= 1.0
        )
        lo, hi = (mid, hi) if ok else (lo, mid)
    ref = TimedReference(LimitedPD(base, lo))
    tr = pv.rollout(pv.PowerValve(system, L, dt, mode="none"), ref, q0, duration=T)
    trajectories["limited PD"] = record(f"PD with |a| ≤ {lo:.3f} (bisection)", tr, ref.times)
    try:
        valve = CBFQPValve(system, L, dt)
        tr = pv.rollout(valve, base, q0, duration=T)
        trajectories["CBF-QP"] = record("CBF-QP (qpsolvers/DAQP)", tr, valve.times)
    except ImportError:
        rows.append({"method": "CBF-QP", "note": "pip install -e '.[bench]'"})
    return {"variant": name, "energy_limit": L, "omega_design": omega, "rows": rows}, trajectories


def print_table(result) -> None:
    print(
        f"\n## {result['variant']} (E_umax = {result['energy_limit']:g} J, shaper ω = {result['omega_design']:.3f} rad/s)"
    )
    n = max((len(r.get("settle_s", [])) for r in result["rows"]), default=2)
    head = (
        "| method | peak E_u ÷ limit | "
        + " | ".join(f"settle, move {i + 1} [s]" for i in range(n))
        + " | E_u at end [J] | per step [µs] |"
    )
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for r in result["rows"]:
        if r.get("peak_ratio") is None:
            print(f"| {r['method']} | {r.get('note', '')} |" + " |" * (n + 2))
            continue
        settle = " | ".join(
            "not settled" if s == float("inf") else f"{s:.2f}" for s in r["settle_s"]
        )
        cost = "—" if r["step_us"] != r["step_us"] else f"{r['step_us']:.1f}"
        ratio = (
            f"{r['peak_ratio']:.3f}"
            if r["peak_ratio"] < 1e3
            else f"{r['peak_ratio']:.3g} (diverging)"
        )
        print(f"| {r['method']} | {ratio} | {settle} | {r['residual_J']:.4g} | {cost} |")
    for r in result["rows"]:
        if "plan_s" in r:
            print(
                f"\n{r['method']}: planning took {r['plan_s']:.2f} s for {len(r['plan_status'])} plans "
                f"({r['plan_status'].count('converged')} converged)"
            )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "results" / "peers.json"))
    ap.add_argument("--plot", default=str(ROOT / "benchmarks" / "peers.png"))
    args = ap.parse_args()
    paper = pv.load_scenario(ROOT / "examples" / "tower_crane_paper.toml")
    results, plots = [], {}
    r, trajs = run_variant("nominal", paper, None)
    results.append(r)
    plots["nominal"] = trajs
    with tempfile.TemporaryDirectory() as tmp:
        longer = Path(tmp) / "tower_crane_l06.urdf"
        text = (ROOT / "urdf" / "tower_crane.urdf").read_text()
        head, tail = text.split('<link name="payload">')
        longer.write_text(
            head + '<link name="payload">' + tail.replace('xyz="0 0 -0.5"', 'xyz="0 0 -0.6"')
        )
        design = pv.UnderactuatedSystem.from_urdf(
            paper.urdf, paper.unactuated, gravity=paper.gravity
        )
        r, trajs = run_variant(
            "rope +20 % (0.6 m; shapers designed for 0.5 m)", paper, longer, design_system=design
        )
        results.append(r)
        heavier = Path(tmp) / "tower_crane_m15.urdf"
        heavier.write_text(
            head
            + '<link name="payload">'
            + tail.replace('<mass value="1"/>', '<mass value="1.5"/>', 1)
        )
        r, trajs = run_variant("payload +50 % (1.5 kg)", paper, heavier, design_system=design)
        results.append(r)
    dp = pv.load_scenario(ROOT / "examples" / "battery" / "double_pendulum_crane.toml")
    r, trajs = run_variant("double pendulum (shapers designed for the first mode)", dp, None)
    results.append(r)
    for r in results:
        print_table(r)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    import platform

    Path(args.json).write_text(json.dumps({"machine": {"platform": platform.platform(), "python": platform.python_version(),
                                                       "processor": platform.processor() or platform.machine()},
                                           "results": results}, indent=2))  # fmt: skip
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4.5))
    for label, tr in plots["nominal"].items():
        ax.plot(tr.t, tr.energy, label=label, linewidth=1.3)
    ax.axhline(paper.energy_limit, color="#d62728", linestyle="-.", label="$E_{u\\max}$")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("$E_u$ [J]")
    ax.set_title("Paper's scenario: unactuated energy under each method")
    ax.legend(fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.plot, dpi=110)
    print(f"\nwrote {args.json} and {args.plot}")


if __name__ == "__main__":
    main()
