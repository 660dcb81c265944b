"""Mode "paper": eqs. (10)–(11) exactly as published (docs/design.md §3), beside their
coupling solve."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ...exceptions import ValveModeError
from ...model.system import UnderactuatedSystem
from ..output import ValveOutput, ValveStatus
from ..tuning import PAPER_BETA_CLIP, PAPER_RCOND
from .base import ValveMode


class PaperValve(ValveMode):
    """Mode "paper": eqs. (10)–(11), which invert M_ua, so it must be square."""

    name = "paper"
    order = 1

    @classmethod
    def check_system(cls, system: UnderactuatedSystem) -> None:
        if system.n_u != system.n_a:
            raise ValveModeError(
                "mode 'paper' needs a square M_ua, because eq. (10) inverts it; this system "
                f"has M_ua of shape ({system.n_u}, {system.n_a}) ({system.n_u} unactuated × "
                f"{system.n_a} actuated coordinates). Use the default mode 'predictive'.",
                "mode",
                cls.name,
            )

    def step(
        self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, certified: bool = False
    ) -> ValveOutput:
        ev = self._ev
        e = ev.energy_power(q, v, a_ref)
        E = e.E
        P_max = (self.energy_limit - E) / self.dt  # eq. (11)
        # eq. (9): the paper's P_u = v_uᵀ F_u (it has no gravity-coupling term P_g)
        P_paper = e.P_paper
        if not P_paper > P_max:  # eq. (10), "otherwise" branch
            return ValveOutput(acceleration=a_ref.copy(), beta=1.0, power=e.P_ref, power_limit=P_max,
                               energy=E, active=False, reference_power=e.P_ref)  # fmt: skip
        status = ValveStatus.OK
        if abs(P_max) < PAPER_BETA_CLIP * abs(P_paper):
            beta = P_max / P_paper  # eq. (10)
            if not 0.0 <= beta <= 1.0:  # outside the range the paper's argument assumes
                status = ValveStatus.UNBOUNDED_BETA
        else:
            beta = math.copysign(PAPER_BETA_CLIP, P_max) * (1.0 if P_paper >= 0 else -1.0)
            status = ValveStatus.UNBOUNDED_BETA
        # eq. (10): a = β a_ref + (β − 1) M_ua⁻¹ C_ua v_a = a_ref + (β − 1) M_ua⁻¹ r_u, with
        # r_u = M_ua a_ref + C_ua v_a from the RNEA passes; then P_u = β P_paper + P_g
        a = solve_coupling(pin.crba(ev.model, ev.data, q)[ev.ix_ua], e.r[ev.su], a_ref, beta - 1.0)
        if a is not None:
            return ValveOutput(acceleration=a, beta=beta, power=beta * P_paper + e.Pg, power_limit=P_max,
                               energy=E, active=True, reference_power=e.P_ref, status=status)  # fmt: skip
        st = ev.blocks(e)  # singular M_ua: the least-squares M_ua⁺ C_ua v_a in eq. (10)
        x = np.linalg.lstsq(st.M_ua, st.C_ua_va, rcond=1e-10)[0]
        status = ValveStatus.SINGULAR_COUPLING  # the one status: the graver of the two
        a = beta * a_ref + (beta - 1.0) * x
        P = float(st.w.dot(a)) + st.b
        return ValveOutput(acceleration=a, beta=beta, power=P, power_limit=P_max, energy=E,
                           active=True, reference_power=e.P_ref, status=status)  # fmt: skip


def solve_coupling(
    A: np.ndarray, rhs: np.ndarray, a_ref: np.ndarray, c: float
) -> np.ndarray | None:
    """a_ref + c A⁻¹ rhs for the square M_ua (eq. 10), or None where A is singular (1-norm
    reciprocal condition number below PAPER_RCOND). Closed form in Python floats for
    n ≤ 2, where numpy's per-call overhead dominates."""
    n = A.shape[0]
    if n == 1:
        a = A[0, 0]
        return None if a == 0.0 else a_ref + c * (rhs / a)
    if n == 2:
        (a, b), (d, e) = A.tolist()
        r0, r1 = rhs.tolist()
        det = a * e - b * d
        norm = max(abs(a) + abs(d), abs(b) + abs(e))
        inv_norm = max(abs(e) + abs(d), abs(b) + abs(a)) / abs(det) if det != 0.0 else math.inf
        if not norm * inv_norm < 1.0 / PAPER_RCOND:
            return None
        s0, s1 = a_ref.tolist()
        c /= det
        return np.array([s0 + c * (e * r0 - b * r1), s1 + c * (a * r1 - d * r0)])
    try:
        inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return None
    cond = np.abs(A).sum(axis=0).max() * np.abs(inv).sum(axis=0).max()
    if not (np.isfinite(cond) and cond < 1.0 / PAPER_RCOND):
        return None
    return a_ref + c * inv.dot(rhs)
