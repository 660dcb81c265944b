"""Mode "none": the reference passes through; E_u and P_u are still reported."""

from __future__ import annotations

import numpy as np

from .output import ValveOutput
from .prediction import Evaluator


class Strategy:
    """What a mode needs: the kernel, E_umax [J] and T_s [s]; a stateless mode's reset()
    has nothing to forget."""

    def __init__(self, ev: Evaluator, energy_limit: float, dt: float) -> None:
        self._ev, self.energy_limit, self.dt = ev, energy_limit, dt

    def reset(self) -> None:
        pass


class PassThrough(Strategy):
    """Mode "none"."""

    def step(
        self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, certified: bool = False
    ) -> ValveOutput:
        e = self._ev.energy_power(q, v, a_ref)
        P = e.P_ref
        return ValveOutput(a_ref.copy(), 1.0, P, (self.energy_limit - e.E) / self.dt, e.E, False, P)
