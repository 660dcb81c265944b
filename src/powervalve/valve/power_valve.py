"""The power valve: one object per system, limit and sampling period, whose mode picks
its strategy (docs/design.md §3–§5)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError, NonFiniteError, ValveModeError, check_positive
from ..limits import Limit, checked_limit
from ..system import UnderactuatedSystem
from ..uncertainty import ParameterBox, perturbed_system
from .ensemble import RobustEvaluator
from .output import ValveOutput
from .paper import PaperValve
from .passthrough import PassThrough
from .prediction import Evaluator
from .predictive import PredictiveValve
from .tuning import DEFAULT_MODE, MODES


class PowerValve:
    """The power valve, built once per system, limit and sampling period.

    Args:
        system: The underactuated system.
        energy_limit: E_umax [J], > 0.
        dt: Sampling period T_s [s], > 0.
        mode: ``"predictive"`` (default), ``"paper"`` or ``"none"``; see the module doc.
        recovery_time: Mode "predictive", above E_umax: the time scale [s] of the damping
            injection that brings E_u down (it never lets E_u rise on the way).
        shed_time: Mode "predictive": also shed unactuated energy, on this time scale [s],
            by damping injection added to the reference (None, the default: off).
        braking_lookahead: Mode "predictive": check each step against a brake of the
            actuated joints to rest (:mod:`powervalve.valve.braking`). None (the default): on
            where the potential couples q_a and q_u, and wherever ``acceleration_limit`` is
            given. Off saves its
            cost (about 1–2 ms on an active step of a 6-joint arm) and loses the bound there.
        acceleration_limit: Mode "predictive": the actuators' limits [rad/s², m/s²]: a
            number, ``{joint: value}`` or one per actuated coordinate. The valve then chooses
            in the box |a_j| ≤ limit_j (and may brake harder than the reference, up to it),
            and every output stays in it; without it, in the ball of the reference's and the
            isolating acceleration's magnitudes (docs/design.md §4).
        velocity_limit: Mode "predictive", with ``acceleration_limit``: no sample ends with
            |v_j| beyond this [rad/s, m/s] (same forms).
        uncertainty: Mode "predictive": hold the bound for every plant whose link parameters
            lie in this box, ``{link: {"mass": (lo, hi), "com_scale": (lo, hi),
            "inertia_scale": (lo, hi)}}`` or a :class:`powervalve.ParameterBox`
            (docs/design.md §8). E_u is then the largest over the box, and each step costs
            about 1 + 2^k nominal steps for k uncertain parameters; the braking lookahead,
            where it runs, rolls its brake out on every vertex model.

    Raises:
        ConfigurationError: energy_limit or dt is not a positive finite number.
        ValveModeError: Unknown mode, or mode "paper" on a system whose M_ua is not square.
    """

    def __init__(
        self,
        system: UnderactuatedSystem,
        energy_limit: float,
        dt: float,
        mode: str | None = None,
        *,
        recovery_time: float = 1.0,
        shed_time: float | None = None,
        braking_lookahead: bool | None = None,
        acceleration_limit: Limit | None = None,
        velocity_limit: Limit | None = None,
        uncertainty: Mapping[str, Any] | ParameterBox | None = None,
    ) -> None:
        self.system = system
        self.energy_limit = check_positive("energy_limit", energy_limit, "J")
        self.dt = check_positive("dt", dt, "s")
        self.recovery_time = check_positive("recovery_time", recovery_time, "s")
        self.shed_time = None if shed_time is None else check_positive("shed_time", shed_time, "s")
        self.mode: str = _checked_mode(system, mode)
        _predictive_only(self.mode, shed_time=shed_time, acceleration_limit=acceleration_limit,
                         velocity_limit=velocity_limit, uncertainty=uncertainty,
                         braking_lookahead=braking_lookahead or None)  # fmt: skip
        if velocity_limit is not None and acceleration_limit is None:
            raise ConfigurationError(
                "velocity_limit needs acceleration_limit (the box it narrows)", "velocity_limit"
            )
        self.acceleration_limit = checked_limit(
            system, acceleration_limit, "acceleration_limit", "rad/s², m/s²"
        )
        self.velocity_limit = checked_limit(system, velocity_limit, "velocity_limit", "rad/s, m/s")
        self.uncertainty = None if uncertainty is None else ParameterBox.from_mapping(uncertainty)
        if self.uncertainty is None:
            self._ev = Evaluator(system)
        else:
            vertices = [perturbed_system(system, p) for p in self.uncertainty.vertices()]
            self._ev = RobustEvaluator(system, vertices)
        self._shape_q, self._shape_v, self._shape_a = (system.nq,), (system.nv,), (system.n_a,)
        if braking_lookahead is None:
            # on where the potential couples q_a and q_u, and wherever the actuators have
            # limits: there the valve's choice can saturate, and a chain whose potential
            # separates can still run away through its velocity coupling
            braking_lookahead = self.mode == "predictive" and (
                not self._ev.gravity_separates or self.acceleration_limit is not None
            )
        self._strategy: PredictiveValve | PaperValve | PassThrough
        if self.mode == "predictive":
            self._strategy = PredictiveValve(system, self._ev, self.energy_limit, self.dt,
                                             recovery_time=self.recovery_time, shed_time=self.shed_time,
                                             braking_lookahead=bool(braking_lookahead),
                                             acceleration_limit=self.acceleration_limit,
                                             velocity_limit=self.velocity_limit)  # fmt: skip
        elif self.mode == "paper":
            self._strategy = PaperValve(self._ev, self.energy_limit, self.dt)
        else:
            self._strategy = PassThrough(self._ev, self.energy_limit, self.dt)

    @property
    def braking_lookahead(self) -> bool:
        """Whether the braking lookahead is on (mode "predictive"; by default where the
        potential couples q_a and q_u, and wherever there are acceleration limits)."""
        return isinstance(self._strategy, PredictiveValve) and self._strategy.guard is not None

    def __repr__(self) -> str:
        return (
            f"PowerValve(mode={self.mode!r}, energy_limit={self.energy_limit}, dt={self.dt}, "
            f"system={self.system!r})"
        )

    def filter(
        self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, *, certified: bool = False
    ) -> ValveOutput:
        """Filter the reference actuated acceleration at state (q, v).

        Args:
            q: Configuration, shape (nq,).
            v: Velocity, shape (nv,).
            a_ref: Reference accelerations of the actuated joints, shape (n_a,), in the
                order of ``system.actuated`` [m/s² or rad/s²].
            certified: The reference certifies that following it from (q, v) keeps
                E_u ≤ E_umax to rest (a plan whose states the motion still follows: see
                :meth:`powervalve.PlanReference.certified_limit`). Mode "predictive" then
                skips the braking lookahead, whose brake is only a fallback for references
                that cannot say so; the one-sample prediction still guards the step.

        Raises:
            ShapeError, NonFiniteError: Bad input (never for a state the valve cannot
                handle: that is reported in the output's ``status``).
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        a_ref = np.asarray(a_ref, dtype=float)
        if q.shape != self._shape_q or v.shape != self._shape_v or a_ref.shape != self._shape_a:
            self.system.check_state(q, v)
            self.system.check_actuated(a_ref)
        # an infinite or NaN v: raise before numpy warns on a product with it (v·v never
        # warns; about 0.4 µs)
        if not math.isfinite(v.dot(v)):
            self.system.check_state(q, v)
        try:
            out = self._strategy.step(q, v, a_ref, certified)
        except np.linalg.LinAlgError:
            self.system.check_state(q, v)
            self.system.check_actuated(a_ref)
            raise
        # Non-finite input shows in E_u or P_u (they depend on all of q, v, a_ref and the
        # output acceleration): scalar tests instead of array scans on the hot path.
        if not math.isfinite(out.energy + out.reference_power + out.power):
            self.system.check_state(q, v)
            self.system.check_actuated(a_ref)
            raise NonFiniteError(
                "the valve produced a non-finite value at a finite state; please report it",
                "output",
            )
        return out

    def reset(self) -> None:
        """Forget the braking radius carried between steps (see :mod:`powervalve.braking`).
        :func:`powervalve.rollout` calls it at the start of every run."""
        self._strategy.reset()


def _checked_mode(system: UnderactuatedSystem, mode: str | None) -> str:
    """The mode (None: the default), or a ValveModeError that says why not."""
    mode = DEFAULT_MODE if mode is None else mode
    if mode not in MODES:
        from ..exceptions import did_you_mean

        raise ValveModeError(
            f"unknown valve mode '{mode}'{did_you_mean(str(mode), MODES)}; "
            f"modes are: {', '.join(MODES)}",
            "mode",
            mode,
        )
    if mode == "paper" and system.n_u != system.n_a:
        raise ValveModeError(
            "mode 'paper' needs a square M_ua, because eq. (10) inverts it; this system "
            f"has M_ua of shape ({system.n_u}, {system.n_a}) ({system.n_u} unactuated × "
            f"{system.n_a} actuated coordinates). Use the default mode 'predictive'.",
            "mode",
            mode,
        )
    return mode


def _predictive_only(mode: str, **options: Any) -> None:
    """Options that only mode "predictive" has: a ValveModeError for the first one given."""
    for name, value in options.items():
        if value is not None and mode != "predictive":
            raise ValveModeError(f"{name} works with mode 'predictive' only", name, value)
