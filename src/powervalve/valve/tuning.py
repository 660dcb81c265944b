"""The valve's constants, each with its reason (docs/design.md §4–§5)."""

from __future__ import annotations

DEFAULT_MODE = "predictive"
#: A finite state whose largest |q|, |v| or |a_ref| exceeds this has diverged for the valve:
#: P_u is cubic in the velocities, and (1.8e308)^(1/3) ≈ 5.6e102, so its products overflow
#: a float there and the output is NaN. The valve then says the run diverged.
DIVERGED_MAGNITUDE = 1e100
#: Relative tolerance of the valve's one-sample energy prediction: a best effort predicted
#: within it of E_umax is reported as holding the bound (the test bound is 1e-3 too).
PREDICTION_TOLERANCE = 1e-3
#: The braking guard accepts a rollout whose peak lies this fraction of E_umax above its
#: target. E_u is a difference of two potential energies of the whole robot, so its
#: round-off scales with U, not with E_umax: on tiago_dual's bench run, every rollout from
#: a state held at the target peaked 1e-12 to 2.4e-12 E_umax above it, and 51 of 369 active
#: steps ran the full search (4 or 5 rollouts) on that alone.
ROUNDOFF_RISE = 1e-9
#: Mode "predictive" aims at E_umax (1 − TARGET_MARGIN), so that what the prediction misses
#: over a run of samples spent at the limit stays inside the bound.
TARGET_MARGIN = 5e-4
#: Safety margin of the prediction: it adds PREDICTION_MARGIN · dt · |P_u(dt) − P_u(0)|,
#: which bounds the O(dt³) error of the trapezoid rule where P_u varies within a sample.
PREDICTION_MARGIN = 0.05
#: Mode "predictive" accepts the reference on the cheap (Taylor) prediction only when the
#: predicted energy plus this fraction of the energy that flows over the sample stays
#: below the target; otherwise the step predicts from the Heun end state.
HEUN_FRACTION = 0.5
#: Mode "predictive" reports UNRESOLVED where the Taylor and Heun predictions of the
#: reference's sample differ by more than this fraction of E_umax (on the battery they
#: differ by at most 6e-5).
UNRESOLVED_GAP = 0.01
#: Where U couples q_a and q_u, the prediction also counts the energy that P_g > 0 would
#: still bring in while the actuated joints brake to rest at the reference's acceleration:
#: ½ P_g · min(|v_a| / |a_ref|, braking.HORIZON) (P_g falls linearly to zero as v_a does).
#: P_g depends on a_a only through v_a, so without this reserve the one-sample valve notices
#: too late; the braking lookahead, on by default there, does the rest.
BRAKING_RESERVE = 0.5
#: Relative error of the prediction in the energy that flows over a sample: it adds
#: FLOW_MARGIN · dt · (|P_u| + |P_g| at both ends, the kinetic part P_u − P_g apart), as the
#: Heun end state errs by a few 1e-4 of it on stiff chains, where one sample moves E_u by
#: several times E_umax.
FLOW_MARGIN = 1e-3
#: Where U couples q_a and q_u, the braking lookahead brakes at this fraction of |a_ref|
#: (of |a_iso| where a_ref = 0), so that the ball can shrink a little between samples and
#: still hold the brake; where that brake fails it tries the whole ball.
BRAKE_FRACTION = 0.8
#: ... and keeps that radius while its check comes within this fraction of E_umax (or of
#: the check's rise above E_u, when larger) of the target.
ENGAGED_FRACTION = 0.1
#: The braking lookahead is skipped where this many times a rough account of the energy
#: the brake could bring in (``BrakingGuard._far``) stays below the target.
STATIC_SAFETY = 10.0
#: Regula-falsi steps between the brake and the one-sample choice.
BRAKE_ITERATIONS = 3
#: ... aiming this fraction of the brake's headroom below the target.
BRAKE_SLACK = 0.1
#: ValveOutput.beta of the pure brake (a blend toward the one-sample choice lies between).
BRAKE_BETA = -2.0
#: Mode "predictive" skips the end-state prediction where E_u plus FAR_SAFETY times a bound
#: on the energy that can flow over the sample (|P_u| ≤ |v_u| |M_ua a + C_ua v_a| + |P_g|,
#: with v_u and P_g to first order in dt) stays below FAR_FRACTION of the target.
FAR_SAFETY = 4.0
FAR_FRACTION = 0.5
#: Mode "paper": |beta| is clipped here, so that eq. (10) stays finite as P_u → 0.
PAPER_BETA_CLIP = 1e6
#: Mode "paper" treats M_ua as singular below this reciprocal condition number.
PAPER_RCOND = 1e-10
#: The braking guard tries the whole ball only where it is at least this factor larger
#: than the radius the check used (else it is the same brake).
WHOLE_BALL_GAIN = 1.01
#: The lookahead's gate skips checks only while the brake's radius stays within this
#: fraction of the last check's.
RADIUS_DRIFT = 0.05
#: The search: where |w| times the ball's radius is below this fraction of the energy flow,
#: w is round-off and no acceleration moves P_u (no extracting candidate).
ROUNDOFF_COUPLING = 1e-9
#: The regula falsi of the segment search steps this fraction of the way to its estimate,
#: a hair inside, so that the accepted side is reached; and stops within SPAN_TOLERANCE of
#: the span of f.
INSIDE_FRACTION = 0.9995
SPAN_TOLERANCE = 1e-4
#: The Gauss-Newton projection: finite-difference step relative to the ball's radius, and
#: how far below the target it aims, as a fraction of the excess.
PROJECTION_STEP = 1e-4
PROJECTION_MARGIN = 0.02
