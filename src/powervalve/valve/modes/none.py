"""Mode "none": the reference passes through; E_u and P_u are still reported."""

from __future__ import annotations

import numpy as np

from ..output import ValveOutput
from .base import ValveMode


class NoValve(ValveMode):
    """Mode "none": the unfiltered baseline."""

    name = "none"
    order = 2

    def step(
        self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, certified: bool = False
    ) -> ValveOutput:
        e = self._ev.energy_power(q, v, a_ref)
        P = e.P_ref
        return ValveOutput(acceleration=a_ref.copy(), beta=1.0, power=P,
                           power_limit=(self.energy_limit - e.E) / self.dt, energy=e.E,
                           active=False, reference_power=P)  # fmt: skip
