"""The records of the compiled search: float arrays whose columns these constants name.

`astar.py` is the search and `footholds.py` its foothold rules; both read these layouts.
"""

from quadstep.interfaces import DIAGONAL_FEET

# the scalar settings (one array, from `_parameters`),
(GOAL_X, GOAL_Y, HORIZON, GOAL_TOL, LATERAL_TOL, INV_COM, INV_YAW, ORIGIN_X, ORIGIN_Y,
 INV_GRID, STEP_COST, W_GOAL, W_FOOT, D_MAX, W_HEADING, HEADING_RAMP, CLEARANCE,
 CLEARANCE_PER_MPS, MAX_DH, STEP_UP_H, STEP_UP_MARGIN, STEP_UP_BOTH, LEVEL_DV, FROM_REST,
 REVERSE_SPEED, TERRAIN, STEER, DEADLINE, ERROR_SIGMAS, W_RISK, ERROR_COEF, ERROR_TAIL,
 W_FALL, FALL_TABLE, LURCH_COEF, LURCH_SPREAD, IN_PLACE_ENDS, SHORTFALL_COEF, EXPANSION_CAP,
 W_CONSISTENCY, N_PARAMS) = (*range(31), 38, 39, 40, 57, 62, 63, 64, 70, 71, 72)   # ERROR_COEF: 8 slots, the
# foothold error model's coefficients (motion_models.foothold_error.FEATURES); ERROR_TAIL: 1
# for its Laplace tail, 2 for the mixture, 0 for the Gaussian; FALL_TABLE: 17 slots, the fall risk table (4 step-down edges,
# 4 speed edges, 3 x 3 rates); LURCH_COEF: 5 slots, the mixture's lurch coefficients
# (motion_models.foothold_error.LURCH_FEATURES), LURCH_SPREAD its lurch's per-axis spread;
# IN_PLACE_ENDS: 1 if a node that steps in place ends the search (0: the escape search's);
# SHORTFALL_COEF: 6 slots, the foothold error model's shortfall scale coefficients
# (motion_models.foothold_error.SHORTFALL_FEATURES); EXPANSION_CAP: the search's expansion
# budget (inf: none); W_CONSISTENCY: the cost of a footstep whose command differs from the
# previous plan's for that footstep (PlannerConfig.plan_consistency_cost);
# a node (expanded: its state, g, and where it came from; the start is node 0),
(N_POSE, N_FEET, N_HEIGHTS, N_V, N_VPREV, N_VREF, N_SWING, N_DEPTH, N_G, N_BATCH, N_ROW,
 N_NODE) = 0, 3, 11, 15, 18, 21, 24, 25, 26, 27, 28, 29
# a successor (one row per action in its expansion's batch): CoM pose; the swing pair's
# footholds A, B; CoM velocity; CoM minus goal (times the goal weight); the pair's usable
# distances and heights; f; the pair's risk of an unsafe foothold (footholds.unsafe_risk),
(C_POSE, C_A, C_B, C_V, C_GOAL, C_USABLE, C_HEIGHT, C_F, C_RISK,
 N_COLUMNS) = 0, 3, 5, 7, 10, 12, 14, 16, 17, 18
# a batch (one expansion): safe successors, parent node, depth, diagonal that swung, parent key,
B_SAFE, B_PARENT, B_DEPTH, B_SWING, B_KEY, N_BATCH_INFO = range(6)
# and a plan's footstep: CoM pose; footholds A, B; CoM velocity; command; step cost; swing; f.
P_POSE, P_FEET, P_V, P_COMMAND, P_STEP, P_SWING, P_F, N_PLAN = 0, 3, 7, 10, 13, 14, 15, 16
# Duplicate keys: CoM x cell 20 bits, y cell 20 bits, yaw cell 14 bits, action 9 bits.
XY_OFFSET, YAW_OFFSET = float(1 << 19), float(1 << 13)
# interfaces.DIAGONAL_FEET as a constant of the compiled code.
FEET_OF_DIAGONAL = tuple(tuple(int(foot) for foot in pair) for pair in DIAGONAL_FEET)
