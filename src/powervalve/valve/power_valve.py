"""The power valve: one object per system, limit and sampling period, whose mode picks
its strategy (docs/design.md §3–§5)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np

from ..exceptions import (
    ConfigurationError,
    NonFiniteError,
    ValveModeError,
    check_count,
    check_positive,
)
from ..model.limits import Limit, checked_limit
from ..model.system import UnderactuatedSystem
from ..model.uncertainty import ParameterBox, contained_box, perturbed_system
from .budget import DEFAULT_ROLLOUT_BUDGET
from .kernel import Evaluator
from .modes import ValveMode, ValveSettings, honouring, mode_class
from .output import ValveOutput
from .robust_kernel import RobustEvaluator
from .tuning import DEFAULT_MODE, DIVERGED_MAGNITUDE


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
            by damping injection added to the reference; None: off; ``"auto"`` (the
            default): on where the unactuated joints' equilibrium moves with q_a (an arm with
            passive joints in gravity, where swing left at the limit would hold every later
            move back), on the ``recovery_time`` scale and within the ball or the box as
            recovery is, except on steps a plan certifies; off elsewhere.
        braking_lookahead: Mode "predictive": check each step against a brake of the
            actuated joints to rest (:mod:`powervalve.valve.guard`). None (the default): on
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

        rollout_budget: Mode "predictive", where the braking lookahead runs: at most this
            many rollouts per step once a check has certified the brake that follows
            (:mod:`powervalve.valve.budget`); the tail of that brake is the fallback. None:
            the full search on every step (its worst step costs several rollouts).

        energy_reference: Where E_u's potential is measured from, "rest" or "equilibrium"
            (:class:`powervalve.UnderactuatedSystem`); None (the default): the system's. A
            reference other than the system's makes ``valve.system`` a copy with it.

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
        shed_time: float | Literal["auto"] | None = "auto",
        braking_lookahead: bool | None = None,
        acceleration_limit: Limit | None = None,
        velocity_limit: Limit | None = None,
        uncertainty: Mapping[str, Any] | ParameterBox | None = None,
        energy_reference: str | None = None,
        rollout_budget: int | None = DEFAULT_ROLLOUT_BUDGET,
    ) -> None:
        if energy_reference is not None and energy_reference != system.energy_reference:
            system = system.with_energy_reference(energy_reference)
        self.system = system
        self.energy_limit = check_positive("energy_limit", energy_limit, "J")
        self.dt = check_positive("dt", dt, "s")
        self.recovery_time = check_positive("recovery_time", recovery_time, "s")
        auto_shed = isinstance(shed_time, str) and shed_time == "auto"
        if auto_shed or shed_time is None:
            shed: float | None = None
        else:
            shed = check_positive("shed_time", shed_time, "s")  # type: ignore[arg-type]
        self.shed_time: float | str | None = "auto" if auto_shed else shed
        self.mode: str = DEFAULT_MODE if mode is None else mode
        kind = mode_class(self.mode)
        kind.check_system(system)
        _honoured(kind, shed_time=shed, acceleration_limit=acceleration_limit,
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
        self.uncertainty = contained_box(uncertainty, system)
        if self.uncertainty is None:
            self._ev = Evaluator(system)
            self._models: tuple[UnderactuatedSystem, ...] = (system,)
        else:
            vertices = [perturbed_system(system, p) for p in self.uncertainty.vertices()]
            self._ev = RobustEvaluator(system, vertices)
            self._models = tuple(vertices)
        self._shape_q, self._shape_v, self._shape_a = (system.nq,), (system.nv,), (system.n_a,)
        self.rollout_budget = check_count("rollout_budget", rollout_budget)
        settings = ValveSettings(system=system, energy_limit=self.energy_limit, dt=self.dt,
                                 recovery_time=self.recovery_time, shed_time=shed,
                                 auto_shed=auto_shed,
                                 braking_lookahead=braking_lookahead,
                                 acceleration_limit=self.acceleration_limit,
                                 velocity_limit=self.velocity_limit,
                                 rollout_budget=self.rollout_budget)  # fmt: skip
        self._mode: ValveMode = kind(self._ev, settings)

    @property
    def models(self) -> tuple[UnderactuatedSystem, ...]:
        """The models whose E_u the valve bounds: its system, or over an uncertainty box the
        box's vertex models (the same tuple every time)."""
        return self._models

    @property
    def kernel(self) -> Evaluator:
        """The valve's kernel (:class:`~powervalve.valve.kernel.Evaluator`, or the robust
        one over an uncertainty box): E_u, P_u and eq. (7) at a state."""
        return self._ev

    @property
    def strategy(self) -> ValveMode:
        """The mode's object (:class:`~powervalve.valve.modes.base.ValveMode`)."""
        return self._mode

    @property
    def braking_lookahead(self) -> bool:
        """Whether the braking lookahead is on (mode "predictive"; by default where the
        potential couples q_a and q_u, and wherever there are acceleration limits)."""
        return self._mode.braking_lookahead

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
        # an infinite, NaN or diverged v: raise before numpy warns on a product with it (v·v
        # never warns; about 0.4 µs)
        if not v.dot(v) < _DIVERGED_SQUARED:
            self.system.check_state(q, v)
            raise _non_finite_output(q, v, a_ref)
        try:
            out = self._mode.step(q, v, a_ref, certified)
        except np.linalg.LinAlgError:
            self.system.check_state(q, v)
            self.system.check_actuated(a_ref)
            raise
        # Non-finite input shows in E_u or P_u (they depend on all of q, v, a_ref and the
        # output acceleration): scalar tests instead of array scans on the hot path.
        if not math.isfinite(out.energy + out.reference_power + out.power):
            self.system.check_state(q, v)
            self.system.check_actuated(a_ref)
            raise _non_finite_output(q, v, a_ref)
        return out

    def reset(self) -> None:
        """Forget what the mode carries between samples (the braking radius of
        :mod:`powervalve.valve.guard`), and follow a moving equilibrium afresh
        (:meth:`UnderactuatedSystem.restart_equilibrium`, the vertex models' too).
        :func:`powervalve.rollout` calls it at the start of every run."""
        self._mode.reset()
        ev = self._ev
        for system in [self.system, *(ev.systems if isinstance(ev, RobustEvaluator) else [])]:
            system.restart_equilibrium()


_DIVERGED_SQUARED = DIVERGED_MAGNITUDE**2


def _non_finite_output(q: np.ndarray, v: np.ndarray, a_ref: np.ndarray) -> NonFiniteError:
    """The error for a non-finite output at a finite state: a diverged run where the state
    is beyond the range in which the valve's products fit a float, else a bug to report."""
    size = max(float(np.abs(x).max(initial=0.0)) for x in (q, v, a_ref))
    if size > DIVERGED_MAGNITUDE:
        return NonFiniteError(
            f"the state has diverged (max |q|, |v|, |a_ref| = {size:.3g}): the valve's "
            "power overflows a float there",
            "state",
        )
    return NonFiniteError(
        "the valve produced a non-finite value at a finite state; please report it", "output"
    )


def _honoured(kind: type[ValveMode], **options: Any) -> None:
    """A ValveModeError for the first option given that the mode does not honour, naming
    the modes that do."""
    for name, value in options.items():
        if value is not None and name not in kind.options:
            modes = " or ".join(f"'{m}'" for m in honouring(name))
            raise ValveModeError(f"{name} works with mode {modes} only", name, value)
