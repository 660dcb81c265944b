"""The fold check of the default valve, where E_u is measured from a moving equilibrium
(docs/design.md §2).

Where gravity couples q_a and q_u, E_u's potential is measured from the stable equilibrium
q_u*(q_a) that the system follows. An equilibrium branch can end at a fold: past it, the
well the unactuated joints hang in no longer exists, they fall into another, and E_u,
measured from that lower well, jumps by the difference of the two wells' potentials within
one sample. That jump is not a power: the one-sample prediction, which integrates P_u,
cannot see it. So the valve follows the branch to where the chosen acceleration takes q_a
by the end of the sample (exactly: a_a is held over it), and on to where the hardest stop
within the limits would leave it. Where the branch ends before and E_u measured from the
next well would exceed the target, it stops the actuated joints as hard as the actuators
allow (ValveStatus.AT_FOLD); where even that stop passes the fold, it reports CANNOT_HOLD.
The braking lookahead, where its rollouts run, sees folds within the brake's reach
earlier (its rollouts follow the equilibrium too).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..model.equilibrium import STEP_TOLERANCE
from ..model.linalg import norm
from ..model.system import UnderactuatedSystem
from .kernel import Evaluator, State
from .lookahead import brake, brake_samples, fitting_radius
from .output import ValveOutput, ValveStatus
from .tuning import BRAKE_BETA, PREDICTION_TOLERANCE, TARGET_MARGIN


class FoldCheck:
    """Keeps the sample's end within the equilibrium branch the system follows, where
    leaving it would lift E_u over the target."""

    def __init__(self, system: UnderactuatedSystem, ev: Evaluator, energy_limit: float,
                 dt: float, acceleration_limit: np.ndarray | None = None) -> None:  # fmt: skip
        self.system, self._ev, self.dt, self.limit = system, ev, dt, acceleration_limit
        self.target = energy_limit * (1.0 - TARGET_MARGIN)
        self.tolerated = energy_limit * (1.0 + PREDICTION_TOLERANCE)
        # to the system's own tolerance: near a fold, Newton converges slowly and a looser
        # follower would still find the branch where the system's tracker no longer does
        follower = system.equilibrium_follower(STEP_TOLERANCE)
        assert follower is not None, "the fold check needs a moving equilibrium"
        self._follower = follower
        self._dq = np.zeros(system.nv)

    def check(self, st: State, out: ValveOutput) -> tuple[ValveOutput, bool]:
        """(the output, or the hardest stop from now where the output would leave no stop
        short of a fold into a well from which E_u exceeds the target; whether it changed)."""
        if not self._crosses(st, out.acceleration):
            return out, False
        a = self._stop(st.v[self.system.sa])
        if self._crosses(st, a):  # even stopping from now ends past the fold
            return out._replace(status=ValveStatus.CANNOT_HOLD), True
        ev = self._ev
        P = float(st.w.dot(a)) + st.b
        peak = ev.predict(st, a, P, self.dt, ev.unactuated(st, a)).peak
        status = ValveStatus.AT_FOLD if peak <= self.tolerated else ValveStatus.CANNOT_HOLD
        stop = out._replace(acceleration=a, beta=BRAKE_BETA, power=P, active=True,
                            status=status, predicted_peak=peak)  # fmt: skip
        return stop, True

    def _stop(self, v_a: np.ndarray) -> np.ndarray:
        """The hardest stop's first sample: along −v_a, within the actuators' limits."""
        return brake(v_a, fitting_radius(v_a, self.limit, math.inf), self.dt)

    def _crosses(self, st: State, a_a: np.ndarray) -> bool:
        """One sample under a_a, then the hardest stop, passes a fold into a well from which
        E_u (with the kinetic part and q_u of the sample's start) exceeds the target. q_a is
        exact under a held a_a; the stop is one constant deceleration over whole samples."""
        s, dt, follower = self.system, self.dt, self._follower
        v_a = st.v[s.sa]
        v1 = v_a + a_a * dt
        speed, radius = norm(v1), fitting_radius(v1, self.limit, math.inf)
        n = brake_samples(speed, radius, dt) if speed > 0.0 and radius > 0.0 else 0
        follower.restart()
        q = st.q
        for dq_a in ((v_a + 0.5 * dt * a_a) * dt, v1 * (0.5 * n * dt)):  # the sample, the stop
            dq = self._dq
            dq[s.sa] = dq_a
            q = pin.integrate(s.model, q, dq)  # q_u kept
            if not follower.follows(q):
                return self._energy_past(st, q) > self.target
        return False

    def _energy_past(self, st: State, q: np.ndarray) -> float:
        """E_u at q's actuated posture, measured from the well past the fold, with the
        kinetic part and q_u of the state ``st``."""
        s, follower = self.system, self._follower
        m, d = s.model, follower.data
        well = pin.computePotentialEnergy(m, d, follower.posture(q))
        v_u = st.v[s.su]
        kinetic = 0.5 * float(v_u.dot(st.M[s.ix_uu]).dot(v_u))
        return kinetic + pin.computePotentialEnergy(m, d, q) - well
