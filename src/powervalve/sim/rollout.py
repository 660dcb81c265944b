"""The closed loop in the paper's convention (:func:`rollout`).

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
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError, NonFiniteError, ShapeError
from ..model.integrate import DEFAULT_SUBSTEPS, checked_substeps
from ..model.system import UnderactuatedSystem
from ..valve import PowerValve, ValveOutput
from .plants import ModelPlant, Plant
from .references import Reference, as_reference
from .trajectory import Trajectory


def rollout(
    valve: PowerValve,
    reference: Reference | Callable[[float, np.ndarray, np.ndarray], np.ndarray],
    q0: np.ndarray,
    v0: np.ndarray | None = None,
    *,
    duration: float,
    substeps: int = DEFAULT_SUBSTEPS,
    progress: Callable[[int, int], None] | None = None,
    plant: Plant | None = None,
) -> Trajectory:
    """Simulate the valve's system from (q0, v0) for ``duration`` [s] with the valve's T_s.

    With ``plant`` (:mod:`powervalve.sim.plants`), the loop is closed on it: the valve and the
    reference read the plant's measured state, the plant runs the valve's commands, and the
    trajectory holds the plant's true state and its true E_u (``substeps`` is then the
    plant's business).

    Returns:
        The :class:`Trajectory`, with N = round(duration / dt) samples.

    Raises:
        ConfigurationError: The first argument is not a :class:`powervalve.PowerValve` (it
            carries the system), or the plant's state does not fit the valve's system.
    """
    if not isinstance(valve, PowerValve):
        raise ConfigurationError(
            "rollout's first argument is the valve, which carries the system: "
            "rollout(valve, reference, q0, v0=None, duration=...)",
            "valve",
        )
    ref = as_reference(reference)
    substeps, duration = _checked(substeps, duration)
    system = valve.system
    valve.reset()
    N = max(1, int(round(duration / valve.dt)))
    q, v = system.check_state(q0, np.zeros(system.nv) if v0 is None else v0)
    if plant is None:
        plant = ModelPlant(system, substeps)
    plant.reset(q, v)
    try:  # a plant of another system: say so before the first sample
        system.check_state(*plant.state())
    except ShapeError as exc:
        raise ConfigurationError(
            f"the plant's state does not fit the valve's system: {exc}", "plant"
        ) from None
    record = _Record(system, N, *plant.state())
    record.energy[0] = plant.energy()
    step = _Sampler(valve, ref, plant)
    # Divergence is detected and reported below; numpy need not warn on the way there.
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(N):
            step(k, record)
            if progress is not None:
                progress(k + 1, N)
    return record.trajectory(valve, substeps, ref.plan_summary())


def _checked(substeps: Any, duration: Any) -> tuple[int, float]:
    substeps = checked_substeps(substeps)
    duration = float(duration)
    if not np.isfinite(duration) or duration <= 0:
        raise ConfigurationError(
            f"duration must be positive and finite [s], got {duration}", "duration", duration
        )
    return substeps, duration


class _Record:
    """The arrays of a run, filled sample by sample."""

    def __init__(self, system: UnderactuatedSystem, N: int, q: np.ndarray, v: np.ndarray) -> None:
        self.system = system
        nq, nv, na = system.nq, system.nv, system.n_a
        self.Q = np.empty((N + 1, nq))
        self.V = np.empty((N + 1, nv))
        self.A = np.empty((N, nv))
        self.A_ref = np.empty((N, na))
        self.energy = np.empty(N + 1)
        self.peak = np.empty(N)
        self.power = np.empty(N)
        self.power_limit = np.empty(N)
        self.beta = np.empty(N)
        self.active = np.zeros(N, dtype=bool)
        self.status = np.zeros(N, dtype=np.int8)
        self.Q[0], self.V[0] = q, v

    def valve_step(self, k: int, a_ref: np.ndarray, out: ValveOutput) -> None:
        self.A_ref[k] = a_ref
        self.power[k], self.power_limit[k], self.beta[k] = out.power, out.power_limit, out.beta
        self.active[k] = out.active
        self.status[k] = int(out.status)

    def trajectory(self, valve: PowerValve, substeps: int, plan: dict[str, Any]) -> Trajectory:
        s, N = self.system, self.A.shape[0]
        return Trajectory(
            t=np.arange(N + 1) * valve.dt, q=self.Q, v=self.V, a=self.A, a_ref=self.A_ref,
            energy=self.energy, energy_peak=self.peak, power=self.power,
            power_limit=self.power_limit, beta=self.beta, active=self.active, status=self.status,
            q_names=s.coordinate_names("q"), v_names=s.coordinate_names("v"),
            actuated=list(s.actuated), unactuated=list(s.unactuated),
            energy_limit=valve.energy_limit, dt=valve.dt, gravity=s.gravity, mode=valve.mode,
            substeps=substeps, prismatic=s.prismatic_joints(), urdf=s.urdf_path or "", **plan,
            torque=self.torques(), energy_reference=s.energy_reference,
        )  # fmt: skip

    def torques(self) -> np.ndarray:
        """τ_a at each sample's start: the model's inverse dynamics of the recorded motion."""
        s, N = self.system, self.A.shape[0]
        m, d, out = s.model, s.data, np.empty((N, s.n_a))
        for k in range(N):
            out[k] = pin.rnea(m, d, self.Q[k], self.V[k], self.A[k])[s.sa]
        return out


class _Sampler:
    """One sample: the reference and the valve on the measured state, then the plant over
    the sample (by default the valve's own model, on the fine grid)."""

    def __init__(self, valve: PowerValve, ref: Reference, plant: Plant) -> None:
        self.valve, self.ref, self.plant = valve, ref, plant
        self.system = valve.system

    def __call__(self, k: int, record: _Record) -> None:
        valve, plant = self.valve, self.plant
        t = k * valve.dt
        q, v = plant.measure()
        a_ref, out = self._filtered(t, q, v)
        record.valve_step(k, a_ref, out)
        record.A[k], e_peak = plant.advance(out.acceleration, valve.dt)
        q, v = plant.state()
        if not math.isfinite(q.dot(q) + v.dot(v)):
            raise NonFiniteError(f"the simulation diverged at t = {t + valve.dt:g} s", "state")
        record.Q[k + 1], record.V[k + 1] = q, v
        e = plant.energy()
        record.energy[k + 1] = e
        record.peak[k] = max(e_peak, e, record.energy[k])

    def _filtered(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ValveOutput]:
        s, na = self.system, self.system.n_a
        self.ref.observe(t, q, v)
        a_ref = np.asarray(self.ref.acceleration(t, q[s.sqa], v[s.sa]), dtype=float)
        if a_ref.shape != (na,):
            raise ConfigurationError(
                f"the reference returned shape {a_ref.shape}, expected ({na},)", "reference"
            )
        if not math.isfinite(a_ref.dot(a_ref)):  # NaN or inf anywhere (a scalar test)
            raise NonFiniteError(
                f"the reference returned a non-finite acceleration at t = {t:g} s", "reference"
            )
        bound = self.ref.certified_limit(t, q, v)
        valve = self.valve
        if bound is not None and bound <= valve.energy_limit and self.ref.certifies(valve.models):
            return a_ref, valve.filter(q, v, a_ref, certified=True)
        return a_ref, valve.filter(q, v, a_ref)
