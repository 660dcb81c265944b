"""The plant of a closed loop: what the valve's commands drive, and what its sensors read
(docs/design.md §8).

A plant holds the true state. Each sample the loop reads :meth:`Plant.measure` (with the
sensors' noise), the valve plans a_a from it, and :meth:`Plant.advance` runs the plant over
the sample with a_a commanded to its actuated joints (through the actuators' lag, if any).
E_u is judged on the plant, with the plant's own parameters. :func:`powervalve.rollout`
runs the loop; without a plant it drives the valve's own model exactly.

- :class:`ModelPlant`: a Pinocchio model, for example a copy of the valve's with other link
  parameters (:func:`powervalve.model.uncertainty.perturbed_system`);
- :class:`powervalve.sim.mujoco_plant.MujocoPlant`: the same URDF in MuJoCo, an independent
  engine (the ``[mujoco]`` extra).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError, check_positive
from ..model.integrate import DEFAULT_SUBSTEPS, FineGrid, checked_substeps
from ..model.system import UnderactuatedSystem


class Plant(Protocol):
    """What :func:`powervalve.rollout` needs of a plant. States are in the order of the
    valve's system (q of shape (nq,), v of shape (nv,))."""

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start from the true state (q, v), the actuators at rest."""

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """The measured state (q, v), as the valve and the reference see it."""

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The true state (q, v)."""

    def energy(self) -> float:
        """The true E_u [J] at the true state, from the plant's own parameters."""

    def advance(self, a_cmd: np.ndarray, dt: float) -> tuple[np.ndarray, float]:
        """Run the plant for dt [s] with the actuated acceleration ``a_cmd`` commanded.
        Returns (the full acceleration at the sample's start, in v order; the largest true
        E_u inside the sample, on the plant's own grid, end point included)."""


class Sensors:
    """Measurement noise and actuator lag, shared by the plants.

    Args:
        position_noise: Standard deviation of a Gaussian noise on each velocity-space
            coordinate of q [m or rad] (applied with ``pin.integrate``); 0: none.
        velocity_noise: Standard deviation of a Gaussian noise on each v [m/s or rad/s].
        lag: Time constant τ [s] of a first-order lag between the commanded and the actual
            actuated acceleration; None: none.
        seed: The noise generator's seed (:meth:`reset` restarts it).
    """

    def __init__(self, position_noise: float = 0.0, velocity_noise: float = 0.0,
                 lag: float | None = None, seed: int = 0) -> None:  # fmt: skip
        self.position_noise = _non_negative("position_noise", position_noise)
        self.velocity_noise = _non_negative("velocity_noise", velocity_noise)
        self.lag = None if lag is None else check_positive("lag", lag, "s")
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def noisy(
        self, model: pin.Model, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        if self.position_noise > 0.0:
            q = pin.integrate(model, q, self.rng.normal(0.0, self.position_noise, model.nv))
        else:
            q = q.copy()
        if self.velocity_noise > 0.0:
            v = v + self.rng.normal(0.0, self.velocity_noise, v.shape)
        else:
            v = v.copy()
        return q, v

    def lagged(
        self, actual: np.ndarray, command: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(the actual acceleration's mean over the next h [s], its value after h) under the
        lag, exact for a held command: holding the mean over h gives the exact change of v_a."""
        if self.lag is None:
            return command, command
        decay = math.exp(-h / self.lag)
        gap = actual - command
        return command + gap * (self.lag / h * (1.0 - decay)), command + gap * decay


class ModelPlant:
    """A plant that is a Pinocchio model, integrated as the simulator does: RK4 on
    ``substeps`` substeps per sample with the actuated acceleration held over each substep,
    E_u on every substep.

    Args:
        system: The plant's model, with the valve's joints (for another parameter set, see
            :func:`powervalve.model.uncertainty.perturbed_system`).
        substeps: RK4 substeps per sample.
        sensors: Noise and lag (:class:`Sensors`); None: exact.
    """

    def __init__(self, system: UnderactuatedSystem, substeps: int = DEFAULT_SUBSTEPS,
                 sensors: Sensors | None = None) -> None:  # fmt: skip
        self.system, self.substeps, self.sensors = system, checked_substeps(substeps), sensors
        self._grid = FineGrid(system, self.substeps)
        self._actual = np.zeros(system.n_a)
        self.q, self.v = system.neutral(), np.zeros(system.nv)
        self._energy = 0.0

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        self.system.restart_equilibrium()  # E_u from the equilibrium this run follows
        self.q, self.v = self.system.check_state(q, v)
        self.q, self.v = self.q.copy(), self.v.copy()
        self._actual = np.zeros(self.system.n_a)
        self._energy = self.system.energy(self.q, self.v)
        if self.sensors is not None:
            self.sensors.reset()

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        if self.sensors is None:
            return self.q, self.v
        return self.sensors.noisy(self.system.model, self.q, self.v)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q, self.v

    def energy(self) -> float:
        return self._energy

    def advance(self, a_cmd: np.ndarray, dt: float) -> tuple[np.ndarray, float]:
        sensors = self.sensors
        actuation: Callable[[float], np.ndarray] | None = None
        if sensors is not None and sensors.lag is not None:
            lag = sensors

            def lagged(h: float) -> np.ndarray:  # the lag's mean over each substep
                mean, self._actual = lag.lagged(self._actual, a_cmd, h)
                return mean

            actuation = lagged

        self.q, self.v, first, peak, self._energy = self._grid.sample(
            self.q, self.v, a_cmd, dt, actuation
        )
        return first, peak


def _non_negative(name: str, value: float) -> float:
    x = float(value)
    if not math.isfinite(x) or x < 0.0:
        raise ConfigurationError(f"{name} must be ≥ 0 and finite, got {value!r}", name, value)
    return x
