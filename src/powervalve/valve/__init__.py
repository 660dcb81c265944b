"""The power valve: an online filter of actuated reference accelerations that keeps the
unactuated mechanical energy E_u at or below E_umax.

Modes
-----
``"predictive"`` (default)
    The library's valve. It predicts E_u over the coming sample (trapezoid rule on P_u at
    the sample and at a predicted end state: a Taylor step far from the limit, a Heun step
    near it; so the bound holds between samples, not only at them) and, when the
    reference would break the bound, takes in order:
    the largest β ∈ [0, 1] toward the isolating acceleration a_iso (F_u = 0, damped least
    squares); energy extraction toward the point of the ball with the lowest P_u; a
    Gauss-Newton projection of the reference onto the predicted-safe set. Every candidate
    lies in the ball of radius max(‖a_ref‖, ‖a_iso‖), on any chain (M_ua singular or not
    square). Above E_umax it never lets E_u rise, and damping injection on the time scale
    recovery_time brings it down. Where the potential couples q_a and q_u, a braking
    lookahead (:mod:`powervalve.valve.guard`) also checks that braking the actuated joints to
    rest after the sample would keep the bound, and blends toward that brake where it
    would not. Where nothing fits it applies the lowest prediction and reports
    ``ValveStatus.CANNOT_HOLD``; where the motion is too fast for the sampling period to
    predict, ``ValveStatus.UNRESOLVED``. Known limits: docs/valve.md.
``"paper"``
    Eqs. (10)–(11) exactly as published. Needs a square M_ua; where M_ua is singular it
    falls back to the minimum-norm least-squares solution and reports
    ``ValveStatus.SINGULAR_COUPLING``; where β leaves [0, 1] it reports
    ``ValveStatus.UNBOUNDED_BETA`` (and where P_u → 0 makes β unbounded it clips |β| at 1e6).
``"none"``
    Passes the reference through, and still reports E_u and P_u.

Each mode is a :class:`~powervalve.valve.modes.base.ValveMode` in its own file under
:mod:`powervalve.valve.modes`; a new mode is one new file there.

The package, along the data flow of a step: :mod:`~powervalve.valve.power_valve` (the
facade, :class:`PowerValve`), :mod:`~powervalve.valve.modes` (one file per mode),
:mod:`~powervalve.valve.kernel` (E_u, P_u, eq. 7 and the one-sample prediction at a state),
:mod:`~powervalve.valve.robust_kernel` (the kernel over an uncertainty box's vertex models),
:mod:`~powervalve.valve.candidates` (the predictive mode's candidate search),
:mod:`~powervalve.valve.admissible` (the ball or the actuators' box),
:mod:`~powervalve.valve.guard` (the braking guard) and :mod:`~powervalve.valve.lookahead`
(its rollout of a brake to rest), :mod:`~powervalve.valve.output` (:class:`ValveOutput`,
:class:`ValveStatus`) and :mod:`~powervalve.valve.tuning` (the constants, each with its
reason). It depends on :mod:`powervalve.model` only.
"""

from .modes import MODES, ValveMode
from .output import ValveOutput, ValveStatus
from .power_valve import PowerValve
from .tuning import DEFAULT_MODE

__all__ = ["DEFAULT_MODE", "MODES", "PowerValve", "ValveMode", "ValveOutput", "ValveStatus"]
