"""Braking lookahead: a backup policy that keeps the valve's promise where the potential
couples q_a and q_u.

There, P_u = wᵀ a_a + b contains P_g = v_aᵀ (g_a(q) − g_a(q_a, q_u⁰)), which depends on the
actuated acceleration only through v_a. A valve that looks one sample ahead notices too
late: by the time the one-sample prediction reaches E_umax, P_g carries E_u over it
whatever the valve commands. The cure is a *backup policy* whose end is known to be safe:
brake the actuated joints to rest (a_a = −v_a / (n T_s), the fewest whole samples n at
which |a_a| ≤ r; see :func:`brake`). Once v_a = 0 and
a_a = 0, q_a is frozen, the unactuated subsystem is conservative, and E_u stays constant.
So a state is safe when braking from it keeps E_u within the bound until v_a = 0, and an
acceleration is safe when the state it leads to after one sample is safe. Applying the
brake from a safe state leads to a safe state (the tail of its own rollout), so the set of
safe states is invariant: this is the backup-set construction of control-barrier-function
safety filters, here with a closed-form backup policy and a rollout of the model's own
dynamics.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.held_dynamics import HeldDynamics
from ..model.integrate import integrator, rk4_step
from ..model.system import UnderactuatedSystem

#: The lookahead brakes for at most this long [s]; a brake that needs longer is checked
#: over this horizon only.
HORIZON = 1.0
#: RK4 steps per sample for the first sample and the brake's first; E_u is checked at each
#: (the bound is on the fine grid).
SUBSTEPS = 2
#: The brake is one constant deceleration along −v_a over whole samples (v_a falls along a
#: straight line to zero), integrated in steps of half a sample, or in at most this many
#: steps when it is longer (the cost of a check stays bounded on slow brakes).
BRAKE_STEPS = 32
#: The brake's rest merges its steps where they matter least. Where E_u at a node lies
#: COARSE_HEADROOM of E_umax or more below the limit, and a step twice as long would change
#: a_u by at most COARSE_CHANGE of it, the next step spans twice as many of them, up to
#: COARSE_MERGE; elsewhere one. Where E_u rises it must also stay below that threshold at
#: the longer step's end were it to rise on at COARSE_RISE times the last step's rate, and
#: a_u change by at most COARSE_RISE_CHANGE: a rise merges only where the dynamics are
#: nearly uniform (a free-flyer's base rising slowly), and an approach to the limit keeps
#: single steps. On 12 random states each of the pendubot and the 3-link arm, with merging
#: wherever allowed, the peak errs by 8.8e-5 J and 1.85e-3 J against the unmerged rollout's
#: 8.2e-5 J and 1.83e-3 J (tests/test_braking.py); rises merged where a_u changes by up to
#: 3 % err by 3.4e-4 J on the pendubot. Merging up to 8 steps passes that test but let
#: random chain B/33 (benchmarks/random_chains.py) reach 1.89 E_umax unreported.
COARSE_HEADROOM = 0.1
COARSE_MERGE = 4
COARSE_CHANGE = 0.5
COARSE_RISE = 2.0
COARSE_RISE_CHANGE = 0.01


def brake_samples(speed: float, radius: float, dt: float) -> int:
    """How many whole samples the brake takes from |v_a| = ``speed``: the fewest at which a
    deceleration of at most ``radius`` stops it (the acceleration is held per sample)."""
    return max(1, math.ceil(speed / (radius * dt) - 1e-9))


def fitting_radius(v_a: np.ndarray, limit: np.ndarray | None, radius: float) -> float:
    """``radius``, or less where a deceleration of that size along −v_a would exceed an
    actuator's limit: the largest r ≤ radius with r |v_j| / |v_a| ≤ limit_j for every j."""
    if limit is None:
        return radius
    n = math.sqrt(float(v_a.dot(v_a)))
    if n == 0.0:
        return radius
    share = np.abs(v_a) / n
    return float(
        min(radius, np.min(np.where(share > 0.0, limit / np.maximum(share, 1e-300), np.inf)))
    )


def brake(v_a: np.ndarray, radius: float, dt: float) -> np.ndarray:
    """The backup policy over one sample: a constant deceleration along −v_a, of at most
    ``radius``, that brings v_a to zero at the end of a whole sample. Applied at the next
    sample, it gives the same deceleration again: the brake is one constant acceleration."""
    n = math.sqrt(float(v_a.dot(v_a)))
    if n == 0.0 or radius <= 0.0:
        return np.zeros_like(v_a)
    return v_a * (-1.0 / (brake_samples(n, radius, dt) * dt))


class BrakingLookahead:
    """Rolls a candidate acceleration over one sample and then the brake out on the model's
    dynamics (classical RK4; a_a is constant on each step, so q_a and v_a are integrated
    exactly, and v_a reaches zero exactly); E_u at every step."""

    def __init__(self, system: UnderactuatedSystem, dt: float, horizon: float = HORIZON,
                 limit: np.ndarray | None = None, energy_limit: float | None = None) -> None:  # fmt: skip
        self.system = system
        # below this E_u the brake's rest may take merged steps (None: never)
        self._coarse_below = (
            None if energy_limit is None else (1.0 - COARSE_HEADROOM) * energy_limit
        )
        self.dt = dt
        self.horizon = horizon
        self.limit = limit  # the actuators' acceleration limits: the brake stays within them
        # eq. (7) by one ABA, E_u without M (the moving equilibrium followed per rollout)
        self._held = HeldDynamics(system, follow=True)
        self._integrate = integrator(system.model)

    def _run(
        self,
        q: np.ndarray,
        v: np.ndarray,
        h: float,
        n: int,
        peak: float,
        stop: bool,
        below: float | None = None,
    ) -> tuple:  # type: ignore[type-arg]
        """n RK4 steps of h under the held a_a; the largest E_u after each. With ``stop``,
        v_a ends at zero. With ``below``, steps merge where E_u lies below it and a_u
        changes slowly, and where E_u rises only as the COARSE_* rules above allow."""
        m, held, integrate, su = self.system.model, self._held, self._integrate, self.system.su
        accel, energy = held.acceleration, held.energy
        left, k, last = n, 1, math.inf
        k1 = accel(q, v)
        while True:
            q, v = rk4_step(m, q, v, k * h, accel, k1, integrate)
            left -= k
            if stop and left == 0:
                v[self.system.sa] = 0.0  # the brake ends at rest (removes the rounding)
            e = energy(q, v)
            peak = max(peak, e)
            if left == 0:
                return q, v, peak, e
            k0, k1 = k1, accel(q, v)
            longer = min(2 * k, COARSE_MERGE, left)
            rising = e > last
            # below the threshold, and (rising) still below it at the end of the longer
            # step were E_u to rise on at COARSE_RISE times the last step's rate
            grow = (
                below is not None
                and e + (COARSE_RISE * (e - last) * longer / k if rising else 0.0) < below
            )
            if grow:  # ... and a step twice as long changes a_u by at most COARSE_CHANGE of
                # it, or by COARSE_RISE_CHANGE where E_u rises
                a0, da = k0[su], k1[su] - k0[su]
                change = COARSE_RISE_CHANGE if rising else COARSE_CHANGE
                grow = 4.0 * float(da.dot(da)) <= change**2 * float(a0.dot(a0))
            k = longer if grow else 1
            last = e

    def peak(
        self, q: np.ndarray, v: np.ndarray, a_first: np.ndarray, radius: float
    ) -> tuple[float, float]:
        """(the largest E_u on the steps of: one sample under ``a_first``, then the brake at
        ``radius`` until v_a = 0 (or the horizon); E_u after the first sample). The first
        two samples are integrated on SUBSTEPS steps each, the rest of the brake on at most
        BRAKE_STEPS."""
        sa, held = self.system.sa, self._held
        held.start()
        held.hold(a_first)
        h = self.dt / SUBSTEPS
        q, v, peak, first = self._run(q, v, h, SUBSTEPS, -math.inf, False)
        va = v[sa]
        speed = math.sqrt(float(va.dot(va)))
        if speed == 0.0:
            return peak, first  # at rest: E_u stays constant from here
        radius = fitting_radius(va, self.limit, radius)
        if radius > 0.0:
            duration = brake_samples(speed, radius, self.dt) * self.dt
            held.hold(brake(va, radius, self.dt))
        else:  # no brake allowed: coast for the horizon
            duration = math.inf
            held.hold(np.zeros_like(va))
        horizon = min(duration, self.horizon)
        # the brake's first sample on the fine steps too: the next step may apply it as
        # this rollout's tail without a rollout of its own (powervalve.valve.budget)
        fine = min(self.dt, horizon)
        q, v, peak, _ = self._run(q, v, fine / SUBSTEPS, SUBSTEPS, peak, duration <= fine)
        rest = horizon - fine
        if rest <= 1e-9 * self.dt:
            return peak, first
        n = min(BRAKE_STEPS, max(1, math.ceil(rest / h - 1e-9)))
        stop = duration <= self.horizon
        return self._run(q, v, rest / n, n, peak, stop, self._coarse_below)[2], first


class WorstLookahead:
    """The braking lookahead over an uncertainty box: the same candidate and brake rolled
    out on each vertex model (:mod:`powervalve.model.uncertainty`), each judged on its own E_u;
    the worst peak and the worst E_u after the first sample."""

    def __init__(
        self, members: list[UnderactuatedSystem], dt: float, limit: np.ndarray | None = None,
        energy_limit: float | None = None,
    ) -> None:  # fmt: skip
        self.members = [
            BrakingLookahead(m, dt, limit=limit, energy_limit=energy_limit) for m in members
        ]

    def peak(
        self, q: np.ndarray, v: np.ndarray, a_first: np.ndarray, radius: float
    ) -> tuple[float, float]:
        G = first = -math.inf
        for look in self.members:
            g, f = look.peak(q, v, a_first, radius)
            G, first = max(G, g), max(first, f)
        return G, first
