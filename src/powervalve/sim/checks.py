"""Warnings for questionable input: what runs, but perhaps not as the user meant.

- initial positions or targets outside the URDF's joint limits;
- a sampling period too coarse for the chain: the fastest swing of the unactuated joints
  (held actuated joints, small motion) lasts fewer than MIN_SAMPLES_PER_PERIOD samples, or
  a run's E_u moves by more than MAX_SAMPLE_FRACTION of E_umax within one sample near the
  limit;
- accelerations that would need more torque than the URDF's effort limits (where given).

They are logged (logger ``powervalve``, level WARNING) and the CLI prints them.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..model.system import UnderactuatedSystem
from ..valve.output import ValveStatus
from .trajectory import Trajectory

log = logging.getLogger("powervalve")

#: The fastest unactuated swing should last at least this many samples.
MIN_SAMPLES_PER_PERIOD = 10
#: One sample should move E_u by at most this fraction of E_umax, where it ends or starts
#: above NEAR_FRACTION of E_umax.
MAX_SAMPLE_FRACTION = 0.5
NEAR_FRACTION = 0.5
#: A run is said to be held back when the valve holds the reference back at the limit for
#: longer than this [s] at a stretch.
HELD_BACK_TIME = 1.0


def outside_limits(system: UnderactuatedSystem, q: np.ndarray, what: str) -> list[str]:
    """Joints of q outside the model's position limits (where finite; continuous joints
    and free-flyers have none)."""
    m, out = system.model, []
    for name in system.joint_names:
        j = m.joints[m.getJointId(name)]
        if j.nq != j.nv:
            continue
        sl = slice(j.idx_q, j.idx_q + j.nq)
        lo, hi, x = m.lowerPositionLimit[sl], m.upperPositionLimit[sl], q[sl]
        bad = (np.isfinite(lo) & (x < lo - 1e-12)) | (np.isfinite(hi) & (x > hi + 1e-12))
        if np.any(bad) and np.all(np.abs(np.concatenate([lo, hi])) < 1e300):
            out.append(f"{what}: {name} = {', '.join(f'{v:g}' for v in x)} lies outside its URDF limits "
                       f"[{', '.join(f'{v:g}' for v in lo)}, {', '.join(f'{v:g}' for v in hi)}]")  # fmt: skip
    return out


def coarse_period(system: UnderactuatedSystem, q: np.ndarray, dt: float) -> list[str]:
    """The fastest swing period of the unactuated joints at q, with the actuated ones held,
    against the sampling period."""
    m, d = system.model, system.data
    M = pin.crba(m, d, q)[system.ix_uu]
    K = pin.computeGeneralizedGravityDerivatives(m, d, q)[system.ix_uu]
    w2 = float(np.max(np.linalg.eigvals(np.linalg.solve(M, K)).real, initial=0.0))
    if w2 <= 0.0:
        return []
    period = 2.0 * math.pi / math.sqrt(w2)
    if period >= MIN_SAMPLES_PER_PERIOD * dt:
        return []
    return [f"dt = {dt:g} s is coarse for this chain: its fastest unactuated swing lasts {period:.3g} s, "
            f"{period / dt:.1f} samples (fewer than {MIN_SAMPLES_PER_PERIOD}); the valve's one-sample "
            "prediction and the bound may not hold"]  # fmt: skip


def trajectory_warnings(system: UnderactuatedSystem, tr: Trajectory) -> list[str]:
    """What a run shows: E_u moving by a large part of E_umax within single samples, and
    actuated torques beyond the URDF's effort limits."""
    out = []
    # near the limit only (where E_u lies far below it, as a pendubot's potential part can,
    # a large move within a sample threatens nothing)
    E = tr.energy
    near = np.maximum(E[:-1], E[1:]) > NEAR_FRACTION * tr.energy_limit
    jump = float(np.max(np.abs(np.diff(E))[near], initial=0.0))
    if jump > MAX_SAMPLE_FRACTION * tr.energy_limit:
        out.append(f"one sample moved E_u by {jump:.3g} J, {jump / tr.energy_limit:.2g} x E_umax: "
                   "dt is coarse for this motion")  # fmt: skip
    out += _effort(system, tr)
    out += _held_back(tr)
    at_fold = np.nonzero(tr.status == int(ValveStatus.AT_FOLD))[0]
    if at_fold.size:
        out.append(f"the valve stopped the actuated joints short of a fold of the moving equilibrium on "
                   f"{at_fold.size} samples (first at t = {tr.t[at_fold[0]]:.2f} s): past it E_u, measured "
                   "from the next well, would exceed E_umax, so the move stalls there")  # fmt: skip
    return out


def _held_back(tr: Trajectory) -> list[str]:
    """A run that the valve held back at the limit for longer than HELD_BACK_TIME in all."""
    held = np.nonzero(tr.held_back())[0]
    if held.size * tr.dt <= HELD_BACK_TIME:
        return []
    first, last = tr.t[held[0]], tr.t[held[-1]] + tr.dt
    return [f"the valve held the reference back for {tr.held_back_time:.2f} s in all while E_u sat at "
            f"E_umax (between t = {first:.2f} and {last:.2f} s): the motion lags the reference's there; "
            "a planned move (reference type \"planned\"), a slower reference or shed_time would end it"]  # fmt: skip


def _effort(system: UnderactuatedSystem, tr: Trajectory) -> list[str]:
    m, d = system.model, system.data
    limit = np.asarray(m.effortLimit)[system.idx_a]
    given = limit > 0.0
    if not np.any(given):
        return []
    if tr.torque.shape == (tr.a.shape[0], system.n_a):
        peak = np.max(np.abs(tr.torque), axis=0, initial=0.0)
    else:  # a result file written before torques were recorded
        peak = np.zeros(system.n_a)
        for k in range(tr.a.shape[0]):
            peak = np.maximum(peak, np.abs(pin.rnea(m, d, tr.q[k], tr.v[k], tr.a[k])[system.sa]))
    out = []
    names = system.coordinate_names("v")
    actuated = [names[i] for i in system.idx_a]
    for i in np.nonzero(given & (peak > limit))[0]:
        out.append(f"the motion needs {peak[i]:.3g} of effort on {actuated[i]}, beyond its URDF effort "
                   f"limit {limit[i]:g}")  # fmt: skip
    return out


def report(messages: Sequence[str]) -> list[str]:
    """Log each message (logger ``powervalve``, WARNING); return them."""
    for msg in messages:
        log.warning(msg)
    return list(messages)
