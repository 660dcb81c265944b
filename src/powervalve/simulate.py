"""Simulation in the paper's convention.

At each sample t_k the reference gives a_ref, the valve plans a_a*, and a_a* is held
constant over [t_k, t_k + T_s): the actuated joints follow it exactly. The unactuated
joints follow eq. (7), a_u = −M_uu⁻¹ (M_ua a_a + nle_u), integrated with classical RK4 on
``substeps`` substeps, with ``pin.integrate`` for q (so continuous joints and free-flyers
stay on their manifolds). E_u is evaluated on every substep: ``energy_peak`` is the
largest value inside each sample.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .exceptions import ConfigurationError, NonFiniteError
from .integrate import DEFAULT_SUBSTEPS, held_acceleration, rk4_step
from .references import Reference, as_reference
from .system import UnderactuatedSystem
from .trajectory import Trajectory
from .valve import PowerValve

if TYPE_CHECKING:
    from .scenario import Scenario


def simulate(
    scenario: Scenario,
    mode: str | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> Trajectory:
    """Run a scenario.

    Args:
        scenario: From :func:`powervalve.load_scenario`.
        mode: Valve mode; ``None`` takes the scenario's ``[valve] mode`` (or the default).
        progress: Called as ``progress(k, N)`` after each sample (for progress bars).
    """
    system = scenario.system()
    valve = scenario.valve(system, mode)
    return rollout(
        system,
        valve,
        scenario.reference(system),
        scenario.initial_configuration(system),
        duration=scenario.duration,
        substeps=scenario.substeps,
        progress=progress,
    )


def rollout(
    system: UnderactuatedSystem,
    valve: PowerValve,
    reference: Reference | Callable[[float, np.ndarray, np.ndarray], np.ndarray],
    q0: np.ndarray,
    v0: np.ndarray | None = None,
    *,
    duration: float,
    substeps: int = DEFAULT_SUBSTEPS,
    progress: Callable[[int, int], None] | None = None,
) -> Trajectory:
    """Simulate ``system`` from (q0, v0) for ``duration`` [s] with the valve's T_s.

    Returns:
        The :class:`Trajectory`, with N = round(duration / dt) samples.
    """
    if valve.system is not system:
        raise ConfigurationError("the valve was built for another system", "valve")
    ref = as_reference(reference)
    try:
        substeps = int(substeps)
    except (TypeError, ValueError):
        raise ConfigurationError(
            f"substeps must be an integer ≥ 1, got {substeps!r}", "substeps", substeps
        ) from None
    if substeps < 1:
        raise ConfigurationError(
            f"substeps must be an integer ≥ 1, got {substeps}", "substeps", substeps
        )
    duration = float(duration)
    if not np.isfinite(duration) or duration <= 0:
        raise ConfigurationError(
            f"duration must be positive and finite [s], got {duration}", "duration", duration
        )
    dt = valve.dt
    valve.reset()
    N = max(1, int(round(duration / dt)))
    m, d = system.model, system.data
    q, v = system.check_state(q0, np.zeros(system.nv) if v0 is None else v0)
    q, v = q.copy(), v.copy()
    nq, nv, na = system.nq, system.nv, system.n_a
    sa, sqa = system.sa, system.sqa

    T = np.arange(N + 1) * dt
    Q = np.empty((N + 1, nq))
    V = np.empty((N + 1, nv))
    A = np.empty((N, nv))
    A_ref = np.empty((N, na))
    energy = np.empty(N + 1)
    peak = np.empty(N)
    power = np.empty(N)
    power_limit = np.empty(N)
    beta = np.empty(N)
    active = np.zeros(N, dtype=bool)
    status = np.zeros(N, dtype=np.int8)
    Q[0], V[0] = q, v
    h = dt / substeps
    acc = np.zeros(nv)

    energy_at = system.energy  # E_u(q, v, M): reuses the M that the stage computed
    observe = getattr(ref, "observe", None)  # a reference that reads the full state
    certify = getattr(ref, "certified_limit", None)  # ... and may certify its continuation
    accel = held_acceleration(system, acc)  # [a_a, a_u] with a_a = acc[sa], and M

    # Divergence is detected and reported below; numpy need not warn on the way there.
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(N):
            t = k * dt
            if observe is not None:
                observe(t, q, v)
            a_ref = np.asarray(ref.acceleration(t, q[sqa], v[sa]), dtype=float)
            if a_ref.shape != (na,):
                raise ConfigurationError(
                    f"the reference returned shape {a_ref.shape}, expected ({na},)", "reference"
                )
            if not math.isfinite(a_ref.dot(a_ref)):  # NaN or inf anywhere (a scalar test)
                raise NonFiniteError(
                    f"the reference returned a non-finite acceleration at t = {t:g} s", "reference"
                )
            bound = None if certify is None else certify(t, q, v)
            if bound is not None and bound <= valve.energy_limit:
                out = valve.filter(q, v, a_ref, certified=True)
            else:
                out = valve.filter(q, v, a_ref)
            if k == 0:
                energy[0] = out.energy
            a_a = out.acceleration
            A_ref[k] = a_ref
            power[k], power_limit[k], beta[k] = out.power, out.power_limit, out.beta
            active[k] = out.active
            status[k] = int(out.status)
            e_peak = out.energy
            acc[:] = 0.0
            acc[sa] = a_a
            for j in range(substeps):
                k1, M1 = accel(q, v)
                if j == 0:
                    A[k] = k1
                else:  # E_u on the fine grid, from the M that k1 needed anyway
                    e = energy_at(q, v, M1)
                    if e > e_peak:
                        e_peak = e
                q, v = rk4_step(m, q, v, h, accel, k1)
            e = energy_at(q, v, pin.crba(m, d, q))
            if e > e_peak:
                e_peak = e
            if not math.isfinite(q.dot(q) + v.dot(v)):
                raise NonFiniteError(f"the simulation diverged at t = {t + dt:g} s", "state")
            Q[k + 1], V[k + 1] = q, v
            energy[k + 1] = e
            peak[k] = e_peak
            if progress is not None:
                progress(k + 1, N)

    summary = getattr(ref, "plan_summary", None)  # a planned reference reports its planning
    plan = summary() if summary is not None else {}
    return Trajectory(
        t=T, q=Q, v=V, a=A, a_ref=A_ref, energy=energy, energy_peak=peak, power=power,
        power_limit=power_limit, beta=beta, active=active, status=status,
        q_names=system.coordinate_names("q"), v_names=system.coordinate_names("v"),
        actuated=list(system.actuated), unactuated=list(system.unactuated),
        energy_limit=valve.energy_limit, dt=dt, gravity=system.gravity, mode=valve.mode,
        substeps=substeps, prismatic=system.prismatic_joints(), urdf=system.urdf_path or "", **plan,
    )  # fmt: skip
