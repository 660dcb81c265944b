"""The extension point of the valve: :class:`ValveMode`, and the registry of modes.

A mode is one file in this package that defines a subclass of :class:`ValveMode` with a
``name``: defining it registers it, and :data:`powervalve.MODES`, the CLI's ``--valve``
choices and the scenario's ``[valve] mode`` check all come from the registry.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ...exceptions import ValveModeError, did_you_mean
from ...model.system import UnderactuatedSystem
from ..budget import DEFAULT_ROLLOUT_BUDGET
from ..kernel import Evaluator
from ..output import ValveOutput


@dataclass(frozen=True)
class ValveSettings:
    """What :class:`powervalve.PowerValve` was built with, checked (docs in its docstring).

    Attributes:
        system: The underactuated system.
        energy_limit: E_umax [J].
        dt: Sampling period T_s [s].
        recovery_time: Time scale of the damping injection above E_umax [s].
        shed_time: Time scale of the optional shedding [s], or None.
        auto_shed: Shed on the recovery time scale where the equilibrium moves with q_a
            (``shed_time="auto"``).
        braking_lookahead: Whether the user asked for the braking lookahead (None: the
            mode's default).
        acceleration_limit: Per actuated coordinate [rad/s², m/s²], or None.
        velocity_limit: Per actuated coordinate [rad/s, m/s], or None.
        rollout_budget: Rollouts per step of the braking guard once certified, or None.
    """

    system: UnderactuatedSystem
    energy_limit: float
    dt: float
    recovery_time: float
    shed_time: float | None
    braking_lookahead: bool | None
    acceleration_limit: np.ndarray | None
    velocity_limit: np.ndarray | None
    rollout_budget: int | None = DEFAULT_ROLLOUT_BUDGET
    auto_shed: bool = False


class ValveMode(ABC):
    """One way of filtering the reference: built once per valve, then :meth:`step` each
    sample.

    Class attributes:
        name: The mode's name (``PowerValve(..., mode=name)``); defining a subclass with a
            name registers it.
        order: Where the mode stands in :data:`MODES` (lower first).
        options: The :class:`powervalve.PowerValve` options it honours beyond E_umax and
            T_s (``acceleration_limit``, ``uncertainty``, ...); the valve refuses the others.
    """

    name: ClassVar[str] = ""
    order: ClassVar[int] = 100
    options: ClassVar[frozenset[str]] = frozenset()

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        if cls.name:
            _REGISTRY[cls.name] = cls

    def __init__(self, ev: Evaluator, settings: ValveSettings) -> None:
        self._ev, self.settings = ev, settings
        self.energy_limit, self.dt = settings.energy_limit, settings.dt

    @classmethod
    def check_system(cls, system: UnderactuatedSystem) -> None:
        """Raise :class:`powervalve.ValveModeError` where this mode cannot run on the
        system (the default: it runs on any)."""
        return None

    @abstractmethod
    def step(
        self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, certified: bool = False
    ) -> ValveOutput:
        """One sample: the filtered acceleration at (q, v) for the reference ``a_ref``.
        ``certified``: the reference certifies that following it keeps the bound."""

    def reset(self) -> None:
        """Forget what the mode carries between samples (a new run starts)."""
        return None

    @property
    def braking_lookahead(self) -> bool:
        """Whether this mode checks each step against a brake to rest."""
        return False


_REGISTRY: dict[str, type[ValveMode]] = {}


def registered() -> tuple[str, ...]:
    """The registered modes' names, in their order."""
    return tuple(sorted(_REGISTRY, key=lambda n: (_REGISTRY[n].order, n)))


def mode_class(name: str) -> type[ValveMode]:
    """The mode registered as ``name``.

    Raises:
        ValveModeError: No such mode (the message lists them).
    """
    if name not in _REGISTRY:
        modes = registered()
        raise ValveModeError(
            f"unknown valve mode '{name}'{did_you_mean(str(name), modes)}; "
            f"modes are: {', '.join(modes)}",
            "mode",
            name,
        )
    return _REGISTRY[name]


def honouring(option: str) -> tuple[str, ...]:
    """The modes that honour a :class:`powervalve.PowerValve` option."""
    return tuple(n for n in registered() if option in _REGISTRY[n].options)
