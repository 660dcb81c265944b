"""How close energy shedding gets to issue 7's targets on the paper's scenario, and what
stands in the way.

Targets: peak E_u ≤ 1.0 × the limit, both moves settled within 3.3 s, E_u at 20 s ≤ 0.0012 J.

Rows, all measured with the harness of ``benchmarks/peers.py`` (the same settle criterion and
grid):

* the shipped shedding option over its time scale, and with the valve's limit lowered (the
  peak column is always over the scenario's 0.025 J);
* two prototypes of causal shedding that are not shipped (see their classes), at settings
  from the sweeps recorded in ``benchmarks/README.md``;
* ZV shaping with the model's first swing frequency, on the PD and on the PD made faster
  (gains scaled for 1.2× the speed): what frequency knowledge buys when time is short;
* ``--optimum``: the PD plus a perturbation Δa(t) of the actuated accelerations, optimised
  with foresight of the whole reference (open loop, per move: knots every 0.1 s over the
  first 2.5 s of the move; L-BFGS on E_u at the end of the move with penalties on the settle
  band and the peak). It shows that trajectories near the PD meet the targets, and what
  they look like. It takes a few minutes.

    pip install -e '.[bench]'
    python benchmarks/shedding_frontier.py [--optimum] [--json benchmarks/results/shedding_frontier.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

import powervalve as pv
from powervalve.model.held_dynamics import HeldDynamics
from powervalve.model.integrate import rk4_step

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from peers import natural_frequencies, settle_times, shaped_first  # noqa: E402

KNOT = 0.1  # [s] spacing of the perturbation's knots
WINDOW = 2.5  # [s] the perturbation acts over the first WINDOW seconds of each move
SETTLE_BY = 3.3  # [s] the settle target
HORIZON = 5.0  # [s] each move is optimised on its first HORIZON seconds (it is at rest after)
RESIDUAL = 0.0012  # [J] the residual target
GRID = np.arange(0.0, WINDOW + 1e-9, KNOT)  # knot times after a move's start [s]


def knot_value(P: np.ndarray, s: float) -> np.ndarray:
    """The piecewise-linear Δa at s seconds after a move's start (knots P, GRID × n_a)."""
    return np.array([np.interp(s, GRID, P[:, j]) for j in range(P.shape[1])])


class PerturbedReference:
    """A reference plus a piecewise-linear Δa(t) per move (zero outside its window)."""

    def __init__(self, base, starts: list[float], knots: list[np.ndarray]):
        self.base, self.starts, self.knots = base, starts, knots

    def perturbation(self, t: float) -> np.ndarray | None:
        for t0, P in zip(self.starts, self.knots, strict=True):
            if t0 <= t < t0 + WINDOW:
                return knot_value(P, t - t0)
        return None

    def acceleration(self, t, q_a, v_a):
        a = self.base.acceleration(t, q_a, v_a)
        d = self.perturbation(t)
        return a if d is None else a + d


class CLFShedValve(pv.PowerValve):
    """Prototype, not shipped: before the default valve, project the reference onto
    P_u ≤ −E_u / tau (a control-Lyapunov condition on E_u, minimum-norm Δa along w) with
    every |Δa_j| ≤ cap |a_ref,j|."""

    def __init__(self, *args, tau: float, cap: float, **kwargs):
        super().__init__(*args, **kwargs)
        self.tau, self.cap = tau, cap

    def filter(self, q, v, a_ref):
        dyn = self.system.dynamics(q, v)
        w, P_ref, P_want = dyn.w, float(dyn.w @ a_ref + dyn.b), -dyn.energy / self.tau
        if P_ref > P_want and w @ w > 0.0:
            limit = self.cap * np.abs(a_ref)
            a_ref = a_ref + np.clip(w * ((P_want - P_ref) / (w @ w)), -limit, limit)
        return super().filter(q, v, a_ref)


class ShrinkingCapValve(pv.PowerValve):
    """Prototype, not shipped: the default valve with its limit lowered, at every step, to
    kappa × the energy a step to a_ref would leave about the new equilibrium,
    ½ (M_ua a_ref)ᵀ K⁻¹ (M_ua a_ref) with K = ∂g_u/∂q_u (never above E_umax)."""

    def __init__(self, *args, kappa: float, **kwargs):
        super().__init__(*args, **kwargs)
        self.kappa, self.limit = kappa, self.energy_limit

    def filter(self, q, v, a_ref):
        import pinocchio as pin

        u = self.system.idx_u
        K = pin.computeGeneralizedGravityDerivatives(self.system.model, self.system.data, q)[
            np.ix_(u, u)
        ]
        f = self.system.dynamics(q, v).M_ua @ a_ref
        E_step = 0.5 * float(f @ np.linalg.solve(K, f))
        self.energy_limit = min(self.limit, max(1e-9, self.kappa * E_step))
        return super().filter(q, v, a_ref)


class RadialShedValve(pv.PowerValve):
    """Prototype for the crane, not shipped: before the default valve (with shedding), add
    to the trolley's reference the acceleration that alone would give the radial swing
    a_u = −v_u / tau (its row of eq. 7), at most cap |a_ref| of the trolley."""

    def __init__(self, *args, tau: float, cap: float, **kwargs):
        super().__init__(*args, **kwargs)
        self.tau, self.cap = tau, cap
        self.row = list(self.system.unactuated).index("swing_radial")
        self.col = list(self.system.actuated).index("trolley")

    def filter(self, q, v, a_ref):
        dyn = self.system.dynamics(q, v)
        coupling = dyn.M_ua[self.row, self.col]
        if abs(coupling) > 1e-9:
            want = (dyn.M_uu @ v[self.system.idx_u])[self.row] / (self.tau * coupling)
            limit = self.cap * abs(a_ref[self.col])
            a_ref = a_ref.copy()
            a_ref[self.col] += min(max(want, -limit), limit)
        return super().filter(q, v, a_ref)


def tangential_work(system, tr, t0: float, t1: float) -> dict[str, float]:
    """Where the tangential swing's energy comes from over [t0, t1]: the work on it, per
    term of its forcing in the rotating jib frame (small angles, point payload of mass m at
    rope length l): m ẏ · −(η α̈ + 2 η̇ α̇ + 2 α̇ ẋ + α̈ x), with x, y the payload's radial
    and tangential offsets from the trolley. The Coriolis term 2 α̇ ẋ does no work on E_u:
    it only turns radial swing into tangential swing."""
    model = system.model
    payload = model.getJointId("swing_tangential")
    m, l = model.inertias[payload].mass, float(np.linalg.norm(model.inertias[payload].lever))
    iq = {
        j: model.joints[model.getJointId(j)].idx_q
        for j in ("slew", "trolley", "swing_radial", "swing_tangential")
    }
    iv = {j: model.joints[model.getJointId(j)].idx_v for j in iq}
    k0, k1 = int(round(t0 / tr.dt)), int(round(t1 / tr.dt))
    q, v, a = tr.q[k0:k1], tr.v[k0:k1], tr.a[k0:k1]
    eta, deta = q[:, iq["trolley"]], v[:, iv["trolley"]]
    dal, ddal = v[:, iv["slew"]], a[:, iv["slew"]]
    x = l * np.sin(q[:, iq["swing_radial"]])
    dx = l * np.cos(q[:, iq["swing_radial"]]) * v[:, iv["swing_radial"]]
    dy = l * v[:, iv["swing_tangential"]]
    terms = {"lever η α̈": eta * ddal, "trolley Coriolis 2 η̇ α̇": 2 * deta * dal,
             "radial swing turned by the slew 2 α̇ ẋ": 2 * dal * dx, "α̈ x": ddal * x}  # fmt: skip
    return {k: float(-m * np.sum(f * dy) * tr.dt) for k, f in terms.items()}


def measure(system, scenario, start, valve, reference, q0, label):
    t0 = time.perf_counter()
    tr = pv.rollout(valve, reference, q0, duration=scenario.duration)
    s = settle_times(tr, system, scenario.targets, start)
    row = {"method": label, "peak_ratio": float(tr.peak_energy / scenario.energy_limit), "settle_s": s,
           "residual_J": float(tr.energy[-1]), "cannot_hold": tr.cannot_hold_steps,
           "run_s": time.perf_counter() - t0}  # fmt: skip
    return row, tr


def optimise(system, scenario, base, q0, start: dict[str, float], iterations: int):
    """Δa knots per move, one move after the other, each from the state the optimised
    earlier moves leave."""
    from scipy.optimize import minimize

    ia, iq, dt, L = system.idx_a, system.iq_a, scenario.dt, scenario.energy_limit
    held = HeldDynamics(system)  # eq. (7) under the held a_a
    accel = held.acceleration
    moves = [float(t) for t, _ in scenario.targets]
    ends = moves[1:] + [scenario.duration]
    q, v = q0.copy(), np.zeros(system.nv)
    prev = dict(start)
    goals = []
    knots: list[np.ndarray] = []
    for _, goal in scenario.targets:
        g = np.array([goal.get(j, prev[j]) for j in system.actuated])
        travel = np.abs(g - np.array([prev[j] for j in system.actuated]))
        goals.append((g, np.where(travel > 0, travel, np.inf)))
        prev.update(goal)
    for k, (t0, t1) in enumerate(zip(moves, ends, strict=True)):
        g, travel = goals[k]
        n_move = int(round((t1 - t0) / dt))
        n = min(n_move, int(round(HORIZON / dt)))
        k_settle = int(round(SETTLE_BY / dt))

        def simulate(x, n=n, q_start=q, v_start=v, t0=t0):
            # as pv.rollout does: the acceleration held over each sample (one RK4 step here)
            P = x.reshape(GRID.size, ia.size)
            q, v = q_start.copy(), v_start.copy()
            E = np.empty(n + 1)
            Q = np.empty((n + 1, ia.size))
            E[0], Q[0] = system.energy(q, v), q[iq]
            for i in range(n):
                a_a = base.acceleration(t0 + i * dt, q[iq], v[ia])
                if i * dt < WINDOW:
                    a_a = a_a + knot_value(P, i * dt)
                held.hold(a_a)
                q, v = rk4_step(system.model, q, v, dt, accel, accel(q, v))
                E[i + 1], Q[i + 1] = system.energy(q, v), q[iq]
            return E, Q, q, v

        def cost(x, g=g, travel=travel, k_settle=k_settle):
            E, Q, _, _ = simulate(x)
            band = np.maximum(np.abs(Q[k_settle:] - g) / travel - 0.0195, 0.0)
            over = np.maximum(E / L - 0.999, 0.0)
            return E[-1] / RESIDUAL + 1e4 * float(np.sum(band**2)) + 1e3 * float(np.sum(over**2))

        def cost_grad(x, eps=1e-4):
            f0 = cost(x)
            grad = np.empty_like(x)
            for i in range(x.size):
                xp = x.copy()
                xp[i] += eps
                grad[i] = (cost(xp) - f0) / eps
            return f0, grad

        x0 = np.zeros(GRID.size * ia.size)
        res = minimize(cost_grad, x0, jac=True, method="L-BFGS-B", options={"maxiter": iterations})
        P = res.x.reshape(GRID.size, ia.size)
        knots.append(P)
        _, _, q, v = simulate(res.x, n=n_move)
        print(
            f"  move {k + 1}: cost {cost(x0):.3g} -> {res.fun:.3g} in {res.nit} iterations, max |Δa| {np.abs(P).max():.3f}",
            flush=True,
        )
    return PerturbedReference(base, moves, knots), max(float(np.abs(P).max()) for P in knots)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--optimum", action="store_true", help="also optimise with foresight (minutes)")
    ap.add_argument("--iterations", type=int, default=20, help="L-BFGS iterations per move")
    ap.add_argument(
        "--json", default=str(ROOT / "benchmarks" / "results" / "shedding_frontier.json")
    )
    args = ap.parse_args()
    sc = pv.load_scenario(ROOT / "examples" / "tower_crane_paper.toml")
    system = pv.UnderactuatedSystem.from_urdf(sc.urdf, sc.unactuated, gravity=sc.gravity)
    q0 = sc.initial_configuration(system)
    start = {
        j: float(q0[system.model.joints[system.model.getJointId(j)].idx_q]) for j in system.actuated
    }
    base = pv.PDReference(system, sc.targets, sc.kp, sc.kd, start=q0)
    L, dt = sc.energy_limit, sc.dt
    rows = []
    shedding = {}
    for shed in (0.2, 0.5, 1.0):
        row, shedding[shed] = measure(system, sc, start, pv.PowerValve(system, L, dt, shed_time=shed), base, q0,
                                      f"default valve, shed_time = {shed} s")  # fmt: skip
        rows.append(row)
    for limit in (0.015, 0.01, 0.0075):
        rows.append(measure(system, sc, start, pv.PowerValve(system, limit, dt, shed_time=0.5), base, q0,
                            f"shed_time = 0.5 s, valve limit {limit} J")[0])  # fmt: skip
    for tau, cap in ((0.5, 0.4), (0.5, 0.8)):
        rows.append(measure(system, sc, start, CLFShedValve(system, L, dt, tau=tau, cap=cap), base, q0,
                            f"prototype: P_u ≤ −E_u/{tau} s, |Δa_j| ≤ {cap} |a_ref,j|")[0])  # fmt: skip
    row, radial = measure(system, sc, start, RadialShedValve(system, L, dt, tau=0.1, cap=1.0, shed_time=0.5), base, q0,
                          "prototype: radial swing damped by the trolley (τ = 0.1 s), shed_time = 0.5 s")  # fmt: skip
    rows.append(row)
    rows.append(measure(system, sc, start, ShrinkingCapValve(system, L, dt, kappa=1.0, shed_time=0.5), base, q0,
                        "prototype: limit shrinking with the reference, shed_time = 0.5 s")[0])  # fmt: skip
    omega = natural_frequencies(system, system.neutral())[0]
    impulses = [(0.5, 0.0), (0.5, np.pi / omega)]
    for speed in (1.0, 1.2):
        ref = pv.PDReference(
            system,
            shaped_first(sc.targets, impulses, start),
            sc.kp * speed**2,
            sc.kd * speed,
            start=q0,
        )
        rows.append(measure(system, sc, start, pv.PowerValve(system, L, dt, mode="none"), ref, q0,
                            f"ZV (ω = {omega:.2f} rad/s), PD ×{speed} speed")[0])  # fmt: skip
    plain = pv.rollout(pv.PowerValve(system, L, dt), base, q0, duration=sc.duration)
    work = {
        label: tangential_work(system, tr, 7.0, 11.0)
        for label, tr in (("default valve", plain), ("default valve, shed_time = 0.5 s", shedding[0.5]),
                          ("radial prototype", radial))
    }  # fmt: skip
    if args.optimum:
        print("optimising with foresight ...", flush=True)
        ref, peak_da = optimise(system, sc, base, q0, start, args.iterations)
        row, _ = measure(system, sc, start, pv.PowerValve(system, L, dt, mode="none"), ref, q0,
                         f"PD + Δa(t) optimised with foresight (max |Δa| {peak_da:.2f})")  # fmt: skip
        # the optimised perturbation, per move: knot times after the move's start and Δa
        row["knots"] = {"t_s": GRID.tolist(), "joints": list(system.actuated),
                        "delta_a": [P.tolist() for P in ref.knots]}  # fmt: skip
        rows.append(row)
    print(
        "\n| method | peak E_u ÷ 0.025 J | settle, move 1 [s] | settle, move 2 [s] | E_u at 20 s [J] |"
    )
    print("|---|---|---|---|---|")
    for r in rows:
        s = " | ".join("not settled" if x == float("inf") else f"{x:.2f}" for x in r["settle_s"])
        print(f"| {r['method']} | {r['peak_ratio']:.3f} | {s} | {r['residual_J']:.4g} |")
    print("\nWork on the tangential swing over the second move (7–11 s) [J]:")
    for label, terms in work.items():
        print(
            f"  {label}: "
            + ", ".join(f"{k} {x:+.4f}" for k, x in terms.items())
            + f"; sum {sum(terms.values()):+.4f}"
        )
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"machine": {"platform": platform.platform(), "python": platform.python_version()},
                                           "targets": {"peak_ratio": 1.0, "settle_s": SETTLE_BY, "residual_J": RESIDUAL},
                                           "tangential_work_J": work,
                                           "rows": [{**r, "settle_s": [None if x == float("inf") else x for x in r["settle_s"]]}
                                                    for r in rows]}, indent=2))  # fmt: skip
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
