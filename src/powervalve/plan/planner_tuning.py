"""The planner's constants, each with its reason."""

from __future__ import annotations

#: The planner aims E_u at E_umax (1 − ENERGY_MARGIN) on its nodes, so that the peak
#: between nodes, on the fine grid, stays within E_umax (and below the valve's target).
ENERGY_MARGIN = 5e-3
#: A plan reaches the target when, at its end, E_u exceeds the rest posture's by at most
#: this fraction of E_umax, and the actuated joints are within POSITION_TOLERANCE of the
#: travel (and at rest to the same fraction of travel / duration).
RESIDUAL_FRACTION = 2e-5
POSITION_TOLERANCE = 1e-5
#: A robust plan (over an uncertainty box's models) ends with E_u on every model at most
#: this fraction of E_umax above its rest posture's: one motion brings several swings
#: near rest, not exactly, and the closer, the longer it takes. On the paper's crane over
#: mass [0.5, 1.5] kg × rope ×[0.8, 1.2], run on the rope +20 % and payload +50 % plants
#: (docs/planner.md): 1e-3 took 2.55 / 2.70 s moves, settled in 2.41 / 2.56 s, left
#: 1.8e-3 / 1.2e-3 E_umax; 2e-3 2.45 / 2.60 s, 2.31 / 2.46 s, 3.9e-3 / 2.4e-3; 3e-3
#: 2.45 / 2.55 s, 2.31 / 2.41 s, 5.5e-3 / 3.4e-3.
ROBUST_RESIDUAL = 2e-3
#: Weight of a robust plan's terminal cost, w Σ E_u / E_umax over its models (against the
#: control's cost, CONTROL_WEIGHT, of order 1e-2 per second of move).
ROBUST_WEIGHT = 1e2
#: A robust plan's terminal energy rows allow this fraction of the residual (the fine
#: grid then has the rest).
TERMINAL_SLACK = 0.5
#: Node spacing: the largest whole number of valve samples not above this fraction of
#: the fastest swing period of the unactuated joints (and not above MAX_NODE_DT). Every
#: plan is judged on the fine grid, so the nodes' RK4 (2π/15 = 0.42 rad of the fastest
#: swing per node, a local error near 1e-4) sets how fast the solver converges, not the
#: bound. On the double-pendulum crane (fastest period 0.488 s; both moves, 2026-12-24):
#: 15 ms nodes (25 per period, the value before) gave 3.555 s moves in 2.9-3.2 s of
#: planning each; 20 ms 3.56 s, 1.8-1.9 s; 25 ms 3.55 s, 1.2-1.3 s; 30 ms (15 per period)
#: 3.57 s, 1.3-1.6 s; 40 ms 3.60 s, 1.0 s. The cranes and the other battery chains sit at
#: MAX_NODE_DT either way, but for the pendubot (40 -> 50 ms: 1.68 / 2.36 s -> 1.70 /
#: 2.35 s moves, 0.83 -> 0.96 s of planning).
NODES_PER_PERIOD = 15
MAX_NODE_DT = 0.05
#: Weight of the cost ½ w Σ (a_j / limit_j)²: smooth motion within the constraints.
CONTROL_WEIGHT = 1e-2
#: SQP iterations of one solve, for a fixed horizon and for each try of the search.
FIXED_ITERATIONS = 100
SEARCH_ITERATIONS = 30
#: The search grows the horizon by this factor until a plan is feasible.
GROWTH = 1.35
#: Minimum time, below a bracket whose lower end failed only cold: each step down, warm
#: from the last feasible plan, shortens the move to this fraction. On the passive elbow
#: arm a step to 0.87 of 9.45 s stalled where steps of 0.9 converged down to 6.25 s.
DESCENT = 0.9
#: Where the fewest nodes the search found on the nodes alone fail on the fine grid even
#: when solved again with it in the loop, the next longer plans it found are checked, up
#: to this many in all, before the search runs again on the fine grid.
FINE_CANDIDATES = 3
#: ... up to this many times the acceleration limits' own lower bound (and MAX_HORIZON).
MAX_HORIZON_FACTOR = 20.0
MAX_HORIZON = 120.0
#: ... or up to this many of the slowest swing periods at the goal, where that is longer.
#: On random chains (benchmarks/random_chains.py's generators, seeds 100-109) a move of
#: 0.013 m under a bound 119 times below the unfiltered peak had a limits' bound of 0.08 s
#: and a feasible plan at 5 s (2 periods of 2.52 s), beyond 20 times that bound.
MAX_PERIODS = 10.0
#: SQP iterations between checks of the plan; a chunk that leaves the violation
#: (constraints + dynamics gaps) above STALL times the last one's ends the solve.
CHUNK = 5
STALL = 0.7
#: Where the fine grid exceeds E_umax between nodes, the nodes' bound is lowered by twice
#: the excess, down to this fraction of E_umax.
MIN_BOUND_FRACTION = 0.5
#: CSQP's KKT tolerance, and its QP's (ADMM) tolerances: the QP's default 1e-4 gives
#: inexact steps that stall the SQP on the crane (60 iterations instead of 3).
TERMINATION_TOLERANCE = 1e-5
#: Where CSQP stops at that tolerance on an iterate that the plan's check refuses (its
#: rollout's end still off the target), the next chunk runs to a tolerance this many times
#: tighter, down to MIN_TERMINATION_TOLERANCE.
TIGHTENING = 10.0
MIN_TERMINATION_TOLERANCE = 1e-8
QP_TOLERANCE = 1e-6
#: ADMM iterations at most per QP (CSQP's default 1000; it checks its tolerance every 25).
#: Where the QP does not reach QP_TOLERANCE, more iterations mostly cost time: the QPs of
#: a horizon too short to be feasible never reach it. On the battery's planned chains and
#: the paper's crane (12 minimum-time moves), 125 gave the minimum times of 200 in 20-35 %
#: less planning time; 100 and 150 each lengthened one move by one node (the 3-D overhead
#: crane's first, 3.40 -> 3.45 s, a plan at the edge of what the search finds), 50 the
#: tower crane's.
QP_ITERATIONS = 125
#: ... and per QP of a solve of at most CHUNK SQP iterations (a real-time replan): there
#: no later iteration corrects an inexact step. With 125, model-predictive replans of the
#: paper's crane on a rope 20 % longer failed 32 and 61 times instead of 18 and 19
#: (benchmarks/replanning.py, 3 and 2 iterations).
REPLAN_QP_ITERATIONS = 200
#: The line search of CSQP: merit (False) or filter (True).
FILTER_LINE_SEARCH = False
