"""The paper's A* over discrete velocity commands (Section III-B, Algorithm 1).

A node is the robot's state at a touchdown (eq. (1), `PlannerState`) and its depth, the
footsteps from the start. Expanding a node predicts its M successors, one per action,
with the motion models (eqs. (3)-(5)): the CoM and the swinging diagonal's feet move by
the predicted base-frame displacements rotated into the world, the stance feet stay, and
the CoM velocity at the next touchdown comes from the CVM. A successor is kept only if
the foothold rules (`FootholdRules`) accept both predicted swing footholds; nothing
unsafe is ever returned. The CoM itself is not checked: only footholds touch the terrain.

Cost, per footstep and in total (the weights are PlannerConfig's fields):

    step  = step_cost + foot_weight_per_m * sum over the swing pair of max(0, d_max - d)
            [+ steer_cost if the command has a lateral or yaw-rate component]
    h     = goal_weight_per_m * |p_com - goal|
            [+ heading_weight_per_rad * |bearing to the goal - yaw| * min(1, |p_com - goal| / heading_ramp_m)]
    f     = g + h,  g = sum of the steps; d is the foothold's distance to the nearest unsafe cell.

h weighs progress about 30 times more than an admissible heuristic would, so the search is
a greedy weighted A*: it dives towards the goal and backtracks where footholds are unsafe.

Duplicates: a node's key is its CoM cell (`com_resolution_m`), yaw cell
(`yaw_resolution_rad`, 0: none) and command; a popped node whose key is closed is dropped
(lazy deletion, so the cheaper of two open duplicates wins). A popped node with its
parent's key steps in place and would repeat to the horizon, so it ends the search.

The search ends with status
    "goal": a popped node is within `goal_tolerance_m` of the goal (along the heading, and
        within `goal_lateral_tolerance_m` across, where that is set); a start at the goal
        gives an empty plan;
    "horizon": a node of depth N (or one stepping in place) is popped; the plan leads to it;
    "time_budget" / "exhausted": the budget ran out / the open list emptied; the plan leads
        to the deepest node generated, ties broken by the lowest f;
    "no_safe_step": the start has no safe successor: an empty plan, a zero command.

The search itself is one compiled function (numba, cached on disk); `astar_plan` packs
the problem into arrays for it and unpacks the Plan.
"""

import dataclasses as dc
import functools
import heapq
import math
import time
import typing

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.extending import intrinsic

from quadstep.motion_models.terrain import HEIGHT_SCALE_M, MAX_LEVEL_CHANGE_M
from quadstep.planning.actions import ActionSet, action_set_from_config, make_action_set
from quadstep.planning.state import DIAGONAL_FEET, PlannerState

STATUSES = ("goal", "horizon", "time_budget", "exhausted", "no_safe_step")
# Plan.status_code: 0 for "none" (no plan yet: PlannerSystem's initial value), else 1 + index.
NO_PLAN = "none"
MAX_ACTIONS = 1 << 9


@dc.dataclass(frozen=True)
class Plan:
    """The result of one search; an immutable value (its arrays are read-only).

    Attributes:
        commands: (k, 3) velocity commands (vx, vy, yaw_rate), one per planned footstep;
            only commands[0] is sent (k = 0: send `first_command`, a stop).
        com_poses_W: (k, 3) predicted CoM x, y, yaw after each footstep.
        footholds_W: (k, 2, 2) predicted world x, y of the swing pair's feet per footstep.
        swing_diagonals: (k,) the diagonal that swings at each footstep (0: FL+RR, 1: FR+RL).
        com_velocities_B: (k, 3) predicted CoM velocity at each touchdown (base frame).
        step_costs: (k,) each footstep's contribution to g.
        first_step_cost: step_costs[0] (0 when k = 0): the paper's per-replan cost.
        cost: f = g + h of the node that the plan leads to.
        expansions: nodes expanded.
        planning_time_ms: wall-clock time of the search.
        status: one of STATUSES (see the module docstring), or "none" (no plan yet).
        replan_index: PlannerSystem's count of replans (1 for the first; 0: no plan yet).
        time_s: the simulation time of the replan (PlannerSystem; NaN otherwise).
    """
    commands: np.ndarray
    com_poses_W: np.ndarray
    footholds_W: np.ndarray
    swing_diagonals: np.ndarray
    com_velocities_B: np.ndarray
    step_costs: np.ndarray
    first_step_cost: float
    cost: float
    expansions: int
    planning_time_ms: float
    status: str
    replan_index: int = 0
    time_s: float = math.nan

    def __post_init__(self):
        for field in ("commands", "com_poses_W", "footholds_W", "swing_diagonals",
                      "com_velocities_B", "step_costs"):
            getattr(self, field).setflags(write=False)

    def __deepcopy__(self, memo):
        # An immutable value is its own copy (as tuples are). Drake copies the planner's
        # abstract state at every stance poll; copying the arrays took 6 % of a run.
        return self

    @property
    def status_code(self) -> int:
        """0 for "none", else 1 + the status's index in STATUSES (for numeric logs)."""
        return 0 if self.status == NO_PLAN else 1 + STATUSES.index(self.status)

    @classmethod
    def empty(cls, status: str = NO_PLAN, expansions: int = 0,
              planning_time_ms: float = 0.0) -> "Plan":
        """A plan without footsteps (its first_command is a stop)."""
        return cls(commands=np.zeros((0, 3)), com_poses_W=np.zeros((0, 3)),
                   footholds_W=np.zeros((0, 2, 2)), swing_diagonals=np.zeros(0, int),
                   com_velocities_B=np.zeros((0, 3)), step_costs=np.zeros(0),
                   first_step_cost=0.0, cost=0.0, expansions=expansions,
                   planning_time_ms=planning_time_ms, status=status)

    @property
    def first_command(self) -> np.ndarray:
        """The command to send now: commands[0], or zero for an empty plan."""
        return self.commands[0].copy() if len(self.commands) else np.zeros(3)

    @property
    def depth(self) -> int:
        return len(self.commands)


class FootholdRules(typing.NamedTuple):
    """The rules a predicted swing foothold must pass, from a PlannerConfig (`from_config`).

    Each rule is one small function in the search (`_clear`, `_height_change_ok`,
    `_step_up_ok`, `_level_change_ok`); a rule that is off passes everything.
    """
    clearance_m: float              # usable at least this far from unsafe cells
    clearance_per_mps: float        # + this times |command vx - CoM vx| (s)
    max_height_change_m: float      # at most this far above or below where the foot was
    step_up_height_m: float         # a level change beyond this is a step up / down
    step_up_margin_m: float         # a foot stepping up: also usable this far behind
    step_up_both: bool              # ... only where both swing feet step up
    level_change_max_dv_mps: float  # at a level change: |command vx - CoM vx| at most this

    @classmethod
    def from_config(cls, config) -> "FootholdRules":
        rules = config.foothold_rules
        return cls(max(float(config.min_foot_clearance_m), 1e-12),
                   float(rules.clearance_per_speed_change_s),
                   float(rules.max_foot_height_change_m), float(rules.step_up_height_m),
                   float(rules.step_up_margin_m), rules.step_up_margin_feet == "both",
                   float(rules.level_change_max_speed_change_mps))


# ----------------------------------------------------------------------------------------
# The compiled search. Its scalar settings travel in one float array, indexed by these:
(GOAL_X, GOAL_Y, HORIZON, GOAL_TOL, LATERAL_TOL, INV_COM, INV_YAW, ORIGIN_X, ORIGIN_Y,
 INV_GRID, STEP_COST, W_GOAL, W_FOOT, D_MAX, W_HEADING, HEADING_RAMP, CLEARANCE,
 CLEARANCE_PER_MPS, MAX_DH, STEP_UP_H, STEP_UP_MARGIN, STEP_UP_BOTH, LEVEL_DV, FROM_REST,
 REVERSE_SPEED, TERRAIN, STEER, DEADLINE, N_PARAMS) = range(29)
# The start state's layout: CoM x, y, yaw; feet x, y (FL FR RL RR); v_com; v_com_prev;
# v_ref; the diagonal that swings next.
S_POSE, S_FEET, S_V, S_VREF, S_SWING = 0, 3, 11, 17, 20
# The plan's rows: CoM pose; footholds A, B; CoM velocity; command; step cost; swing; f.
P_POSE, P_FEET, P_V, P_COMMAND, P_STEP, P_SWING, P_F, N_PLAN = 0, 3, 7, 10, 13, 14, 15, 16
# A successor's row: CoM pose; the swing pair's footholds A, B; CoM velocity; CoM - goal.
C_POSE, C_A, C_B, C_V, C_GOAL, N_COLUMNS = 0, 3, 5, 7, 10, 12
# Duplicate keys: CoM x cell 20 bits, y cell 20 bits, yaw cell 14 bits, action 9 bits.
XY_OFFSET, YAW_OFFSET = float(1 << 19), float(1 << 13)


@intrinsic
def _monotonic_s(typingctx):
    """clock_gettime(CLOCK_MONOTONIC) in seconds: time.perf_counter's clock on Linux."""
    def codegen(context, builder, signature, args):
        i32, i64, f64 = ir.IntType(32), ir.IntType(64), ir.DoubleType()
        spec_type = ir.LiteralStructType([i64, i64])
        clock = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(i32, [i32, spec_type.as_pointer()]), "clock_gettime")
        spec = cgutils.alloca_once(builder, spec_type)
        builder.call(clock, [ir.Constant(i32, 1), spec])
        seconds = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, spec, 0, 0)), f64)
        nanos = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, spec, 0, 1)), f64)
        return builder.fadd(seconds, builder.fmul(nanos, ir.Constant(f64, 1e-9)))
    return numba.types.float64(), codegen


_jit = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy")


@_jit
def _cell(x, y, p, grid):
    """The grid cell (clipped onto the window) nearest to world (x, y), and if it lies inside."""
    ix = int(math.floor((x - p[ORIGIN_X]) * p[INV_GRID] + 0.5))
    iy = int(math.floor((y - p[ORIGIN_Y]) * p[INV_GRID] + 0.5))
    nx, ny = grid.shape
    inside = 0 <= ix < nx and 0 <= iy < ny
    return min(max(ix, 0), nx - 1), min(max(iy, 0), ny - 1), inside


@_jit
def _usable(x, y, p, usable):
    """The usable distance at (x, y): > 0 only on known safe cells, -1 outside the window."""
    ix, iy, inside = _cell(x, y, p, usable)
    return usable[ix, iy] if inside else -1.0


@_jit
def _clear(d_a, d_b, dv, p):
    """Both footholds at least the clearance (+ per speed change) from unsafe cells."""
    needed = p[CLEARANCE] + p[CLEARANCE_PER_MPS] * abs(dv)
    return d_a >= needed and d_b >= needed


@_jit
def _height_change_ok(h_new, h_old, p):
    """No foot lands more than max_foot_height_change_m above or below where it was (a foot
    whose old height is unknown may land anywhere known)."""
    if p[MAX_DH] == math.inf:
        return True
    if h_old != h_old:
        return abs(h_new) <= math.inf
    return abs(h_new - h_old) <= p[MAX_DH]


@_jit
def _step_up_ok(up_a, up_b, row, c, s, p, usable):
    """A foot that steps up is also usable step_up_margin_m behind its foothold, along the
    heading (stepping up, the robot lands short); with "both", only where both step up."""
    if p[STEP_UP_BOTH] > 0.0 and not (up_a and up_b):
        return True
    for up, x, y in ((up_a, row[C_A], row[C_A + 1]), (up_b, row[C_B], row[C_B + 1])):
        back = p[STEP_UP_MARGIN]
        if up and _usable(x - back * c, y - back * s, p, usable) < p[CLEARANCE]:
            return False
    return True


@_jit
def _level_change_ok(dh_a, dh_b, dv, p):
    """Where a swing foot changes level, the command is close to the CoM's speed."""
    changes = abs(dh_a) > p[STEP_UP_H] or abs(dh_b) > p[STEP_UP_H]
    return not changes or abs(dv) <= p[LEVEL_DV]


@_jit
def _terrain_features(dh_a, dh_b, tilt, out):
    """motion_models.terrain.base_features for one successor, written into out (5,)."""
    dh_a = dh_a if abs(dh_a) <= MAX_LEVEL_CHANGE_M else 0.0
    dh_b = dh_b if abs(dh_b) <= MAX_LEVEL_CHANGE_M else 0.0
    tilt = tilt if abs(tilt) <= MAX_LEVEL_CHANGE_M else 0.0
    out[0], out[1] = max(dh_a, 0.0) / HEIGHT_SCALE_M, min(dh_a, 0.0) / HEIGHT_SCALE_M
    out[2], out[3] = max(dh_b, 0.0) / HEIGHT_SCALE_M, min(dh_b, 0.0) / HEIGHT_SCALE_M
    out[4] = tilt / HEIGHT_SCALE_M


@_jit
def _heading_h(gx, gy, yaw, p):
    """h's heading term from the scaled CoM-minus-goal offset (gx, gy)."""
    if p[W_HEADING] <= 0.0:
        return 0.0
    error = math.atan2(-gy, -gx) - yaw
    error = math.atan2(math.sin(error), math.cos(error))
    distance = math.hypot(gx, gy) / (p[W_GOAL] if p[W_GOAL] > 0 else 1.0)
    return p[W_HEADING] * abs(error) * min(1.0, distance / p[HEADING_RAMP])


@_jit
def _at_goal(dx, dy, yaw, p):
    """(dx, dy), goal minus CoM, within the goal tolerance (see the module docstring)."""
    if dx * dx + dy * dy <= p[GOAL_TOL] * p[GOAL_TOL]:
        return True
    if p[LATERAL_TOL] <= 0.0:
        return False
    c, s = math.cos(yaw), math.sin(yaw)
    return abs(c * dx + s * dy) <= p[GOAL_TOL] and abs(c * dy - s * dx) <= p[LATERAL_TOL]


@_jit
def _grow(a, n):
    """a with room for at least n rows along its first axis."""
    if n <= a.shape[0]:
        return a
    bigger = np.empty((2 * n,) + a.shape[1:], a.dtype)
    bigger[:a.shape[0]] = a
    return bigger


@_jit
def _search(state, p, bias, weights, quad, commands, from_rest, turning, usable, height, terrain):
    """The search of the module docstring. Returns (status index, expansions, the chain's
    batches, rows and the tables to read them from)."""
    m, horizon = commands.shape[0], int(p[HORIZON])
    quadratic = np.any(quad != 0.0)
    diagonals = np.array([[0, 3], [1, 2]])
    # Per node: its batch and row, g, feet (8), foot heights (4), v_com, v_com_prev, v_ref
    # (3 each), swing diagonal next, depth, CoM pose.
    node_link = np.zeros((64, 2), np.int64)
    node_real = np.zeros((64, 25))
    node_real[0, 1:9] = state[S_FEET:S_FEET + 8]
    for i in range(4):
        ix, iy, inside = _cell(state[S_FEET + 2 * i], state[S_FEET + 2 * i + 1], p, height)
        node_real[0, 9 + i] = height[ix, iy] if inside else math.nan
    node_real[0, 13:22] = state[S_V:S_VREF + 3]
    node_real[0, 22:25] = state[S_POSE:S_POSE + 3]
    node_int = np.zeros((64, 2), np.int64)          # swing next, depth
    node_int[0, 0] = int(state[S_SWING])
    start_action = 0      # the start's command, if it is an action (else any: see the key)
    for r in range(m):
        if (commands[r, 0] == state[S_VREF] and commands[r, 1] == state[S_VREF + 1]
                and commands[r, 2] == state[S_VREF + 2]):
            start_action = r
            break
    # Per batch (the M successors of one expansion): rows, usable distances and heights of
    # the pair, f, keys, the safe rows in f order; parent node, depth, swing, parent's key.
    tables = np.zeros((16, m, N_COLUMNS))
    clears = np.zeros((16, m, 2))
    heights = np.zeros((16, m, 2))
    fs = np.zeros((16, m))
    keys = np.zeros((16, m), np.int64)
    orders = np.zeros((16, m), np.int64)
    batch_info = np.zeros((16, 5), np.int64)        # n safe, parent, depth, swing, parent key
    x0, y0, yaw0 = state[S_POSE], state[S_POSE + 1], state[S_POSE + 2]
    if _at_goal(p[GOAL_X] - x0, p[GOAL_Y] - y0, yaw0, p):
        return 0, 0, np.zeros((0, N_PLAN))
    start_key = ((int(math.floor(x0 * p[INV_COM] + XY_OFFSET)) << 43)
                 + (int(math.floor(y0 * p[INV_COM] + XY_OFFSET)) << 23)
                 + (int(math.floor(yaw0 * p[INV_YAW] + YAW_OFFSET)) << 9) + start_action)
    closed = {start_key}
    heap = [(0.0, 0, 0)]
    heap.pop()
    n_nodes, n_batches, node, node_key, expansions = 1, 0, 0, start_key, 0
    status, result_batch, result_rank = 3, -1, -1           # "exhausted"
    best_depth, best_f, best_batch = 0, math.inf, -1
    w_goal = p[W_GOAL] if p[W_GOAL] > 0 else 1.0
    z = np.zeros(20)
    y = np.zeros((m, 8))
    base = np.zeros(5)
    f_new = np.zeros(m)
    safe = np.zeros(m, np.bool_)
    foot_cost_zero = p[STEP_COST] + 2.0 * p[W_FOOT] * p[D_MAX]
    action_terms = np.zeros((m, 8))       # the action-only quadratic terms
    if quadratic:
        for r in range(m):
            for o in range(8):
                for i in range(3):
                    for j in range(3):
                        action_terms[r, o] += commands[r, i] * quad[o, 6 + i, 6 + j] * commands[r, j]
    while True:
        expansions += 1
        g = node_real[node, 0]
        feet, feet_h = node_real[node, 1:9], node_real[node, 9:13]
        v_com, v_ref = node_real[node, 13:16], node_real[node, 19:22]
        px, py, yaw = node_real[node, 22], node_real[node, 23], node_real[node, 24]
        swing, depth = node_int[node, 0], node_int[node, 1]
        c, s = math.cos(yaw), math.sin(yaw)
        a, b = diagonals[swing, 0], diagonals[swing, 1]
        # The models' inputs (v_com, v_com_prev, v_ref = the action, v_ref_prev, feet
        # relative to the CoM, base frame: eq. (5)); the prediction for every action.
        z[0:6] = node_real[node, 13:19]
        z[6:9] = 0.0
        z[9:12] = v_ref
        for i in range(4):
            dx, dy = feet[2 * i] - px, feet[2 * i + 1] - py
            z[12 + 2 * i], z[13 + 2 * i] = c * dx + s * dy, c * dy - s * dx
        common = bias.copy()
        for i in range(20):
            for o in range(8):
                common[o] += z[i] * weights[i, o]
        gradient = weights[6:9].copy()
        if quadratic:
            for o in range(8):
                common[o] += z @ (quad[o] @ z)
                gradient[:, o] += 2.0 * (quad[o, 6:9] @ z)
        for r in range(m):
            for o in range(8):
                y[r, o] = common[o] + (commands[r, 0] * gradient[0, o] + commands[r, 1]
                                       * gradient[1, o] + commands[r, 2] * gradient[2, o]
                                       + action_terms[r, o])
        n_batches += 1
        if n_batches > tables.shape[0]:
            tables, clears, heights = (_grow(tables, n_batches), _grow(clears, n_batches),
                                       _grow(heights, n_batches))
            fs, keys, orders = _grow(fs, n_batches), _grow(keys, n_batches), _grow(orders, n_batches)
            batch_info = _grow(batch_info, n_batches)
        batch = n_batches - 1
        table, clear, hts = tables[batch], clears[batch], heights[batch]
        for r in range(m):
            row = table[r]
            for attempt in range(2):
                # Eqs. (3), (4): the predicted displacements rotated into the world.
                dxw, dyw = c * y[r, 0] - s * y[r, 1], s * y[r, 0] + c * y[r, 1]
                fxw, fyw = c * y[r, 3] - s * y[r, 4], s * y[r, 3] + c * y[r, 4]
                row[C_POSE], row[C_POSE + 1], row[C_POSE + 2] = px + dxw, py + dyw, yaw + y[r, 2]
                row[C_A], row[C_A + 1] = feet[2 * a] + fxw, feet[2 * a + 1] + fyw
                row[C_B], row[C_B + 1] = feet[2 * b] + fxw, feet[2 * b + 1] + fyw
                row[C_V:C_V + 3] = y[r, 5:8]
                row[C_GOAL] = p[W_GOAL] * (px - p[GOAL_X] + dxw) if p[W_GOAL] > 0 else px - p[GOAL_X] + dxw
                row[C_GOAL + 1] = (p[W_GOAL] * (py - p[GOAL_Y] + dyw) if p[W_GOAL] > 0
                                   else py - p[GOAL_Y] + dyw)
                for k, col in ((0, C_A), (1, C_B)):
                    ix, iy, inside = _cell(row[col], row[col + 1], p, usable)
                    clear[r, k] = usable[ix, iy] if inside else -1.0
                    hts[r, k] = height[ix, iy]
                if attempt == 1 or p[TERRAIN] <= 0.0:
                    break
                # The terrain correction: the prediction bent by the level changes under
                # the predicted footholds, then the footholds looked up again.
                stance = diagonals[1 - swing]
                _terrain_features(hts[r, 0] - feet_h[a], hts[r, 1] - feet_h[b],
                                  feet_h[stance[0]] - feet_h[stance[1]], base)
                if not np.any(base != 0.0):
                    break
                y[r] += base @ terrain[swing, 0] + (base * commands[r, 0]) @ terrain[swing, 1]
            dv = commands[r, 0] - v_com[0]
            dh_a, dh_b = hts[r, 0] - feet_h[a], hts[r, 1] - feet_h[b]
            ok = (_clear(clear[r, 0], clear[r, 1], dv, p)
                  and _height_change_ok(hts[r, 0], feet_h[a], p)
                  and _height_change_ok(hts[r, 1], feet_h[b], p)
                  and _level_change_ok(dh_a, dh_b, dv, p))
            if ok and p[STEP_UP_MARGIN] > 0.0:
                ok = _step_up_ok(dh_a > p[STEP_UP_H], dh_b > p[STEP_UP_H], row, c, s, p, usable)
            if p[FROM_REST] > 0.0 and v_ref[0] == 0.0 and v_ref[1] == 0.0 and v_ref[2] == 0.0:
                ok = ok and from_rest[r]
            if commands[r, 0] < 0.0 and abs(v_com[0]) > p[REVERSE_SPEED]:
                ok = False     # backward commands (the models never saw them) only near rest
            safe[r] = ok
            h_goal = math.hypot(row[C_GOAL], row[C_GOAL + 1]) if p[W_GOAL] > 0 else 0.0
            f_new[r] = ((-p[W_FOOT] * min(clear[r, 0], p[D_MAX]) - p[W_FOOT] * min(clear[r, 1], p[D_MAX]))
                        + (h_goal + (g + foot_cost_zero)))
            if turning[r]:
                f_new[r] += p[STEER]
            f_new[r] += _heading_h(row[C_GOAL], row[C_GOAL + 1], row[C_POSE + 2], p)
            keys[batch, r] = ((int(math.floor(row[C_POSE] * p[INV_COM] + XY_OFFSET)) << 43)
                              + (int(math.floor(row[C_POSE + 1] * p[INV_COM] + XY_OFFSET)) << 23)
                              + (int(math.floor(row[C_POSE + 2] * p[INV_YAW] + YAW_OFFSET)) << 9) + r)
        fs[batch] = f_new
        rows = np.nonzero(safe)[0]
        if depth + 1 >= horizon and len(rows):
            # The last level: popping any depth-N node ends the search, so only the
            # cheapest safe one matters (and no key).
            rows = rows[np.argmin(f_new[rows]):][:1]
            keys[batch, rows[0]] = -1
        rows = rows[np.argsort(f_new[rows], kind="mergesort")]
        n_safe = len(rows)
        orders[batch, :n_safe] = rows
        batch_info[batch, 0], batch_info[batch, 1], batch_info[batch, 2] = n_safe, node, depth + 1
        batch_info[batch, 3], batch_info[batch, 4] = swing, node_key
        if n_safe:
            f_best = f_new[rows[0]]
            heapq.heappush(heap, (f_best, batch, 0))
            if depth + 1 > best_depth or (depth + 1 == best_depth and f_best < best_f):
                best_depth, best_f, best_batch = depth + 1, f_best, batch
        # Pop the next node.
        node = -1
        while heap:
            _, batch, rank = heapq.heappop(heap)
            n_safe, parent, depth = batch_info[batch, 0], batch_info[batch, 1], batch_info[batch, 2]
            swing, parent_key = batch_info[batch, 3], batch_info[batch, 4]
            if rank + 1 < n_safe:
                heapq.heappush(heap, (fs[batch, orders[batch, rank + 1]], batch, rank + 1))
            r = orders[batch, rank]
            key = keys[batch, r]
            if key in closed:
                if key == parent_key:          # stepping in place: a terminal, like depth N
                    status, result_batch, result_rank = 1, batch, rank
                    break
                continue
            row = tables[batch, r]
            if _at_goal(-row[C_GOAL] / w_goal, -row[C_GOAL + 1] / w_goal, row[C_POSE + 2], p):
                status, result_batch, result_rank = 0, batch, rank
                break
            if depth >= horizon:
                status, result_batch, result_rank = 1, batch, rank
                break
            closed.add(key)
            n_nodes += 1
            if n_nodes > node_real.shape[0]:
                node_real, node_int = _grow(node_real, n_nodes), _grow(node_int, n_nodes)
                node_link = _grow(node_link, n_nodes)
            node = n_nodes - 1
            a, b = diagonals[swing, 0], diagonals[swing, 1]
            node_link[node, 0], node_link[node, 1] = batch, r
            f = fs[batch, r]
            node_real[node, 0] = (f - (math.hypot(row[C_GOAL], row[C_GOAL + 1]) if p[W_GOAL] > 0 else 0.0)
                                  - _heading_h(row[C_GOAL], row[C_GOAL + 1], row[C_POSE + 2], p))
            node_real[node, 1:13] = node_real[parent, 1:13]
            node_real[node, 1 + 2 * a:3 + 2 * a] = row[C_A:C_A + 2]
            node_real[node, 1 + 2 * b:3 + 2 * b] = row[C_B:C_B + 2]
            node_real[node, 9 + a], node_real[node, 9 + b] = heights[batch, r, 0], heights[batch, r, 1]
            node_real[node, 13:16] = row[C_V:C_V + 3]
            node_real[node, 16:19] = node_real[parent, 13:16]
            node_real[node, 19:22] = commands[r]
            node_real[node, 22:25] = row[C_POSE:C_POSE + 3]
            node_int[node, 0], node_int[node, 1] = 1 - swing, depth
            node_key = key
            break
        if result_batch >= 0 or node < 0:
            break
        if _monotonic_s() > p[DEADLINE]:
            status = 2
            break
    if result_batch < 0:
        if best_batch < 0:
            return 4, expansions, np.zeros((0, N_PLAN))
        result_batch, result_rank = best_batch, 0
    # Walk back from the result through the expanded parents.
    plan = np.zeros((batch_info[result_batch, 2], N_PLAN))
    batch, r = result_batch, orders[result_batch, result_rank]
    plan[-1, P_F] = fs[batch, r]
    for k in range(plan.shape[0] - 1, -1, -1):
        row, pair = tables[batch, r], clears[batch, r]
        plan[k, P_POSE:P_POSE + 3] = row[C_POSE:C_POSE + 3]
        plan[k, P_FEET:P_FEET + 4] = row[C_A:C_A + 4]
        plan[k, P_V:P_V + 3] = row[C_V:C_V + 3]
        plan[k, P_STEP] = ((p[STEP_COST] + (p[STEER] if turning[r] else 0.0)) + p[W_FOOT]
                           * (max(0.0, p[D_MAX] - pair[0]) + max(0.0, p[D_MAX] - pair[1])))
        plan[k, P_COMMAND:P_COMMAND + 3] = commands[r]
        plan[k, P_SWING] = batch_info[batch, 3]
        parent = batch_info[batch, 1]
        batch, r = node_link[parent, 0], node_link[parent, 1]
    return status, expansions, plan


def astar_plan(start: PlannerState, goal_xy, models, costmap, config, *,
               goal_tolerance_m: float = 0.05, d_max_m: float = 0.12,
               actions: typing.Optional[ActionSet] = None, terrain=None) -> Plan:
    """Plans up to `config.horizon` footsteps of velocity commands from `start` to `goal_xy`.

    Args:
        start: the robot's state at this full-stance touchdown.
        goal_xy: (2,) CoM goal in the world frame.
        models: a MotionModelSet (its `polynomial` form is what the search evaluates).
        costmap: a FootCostmap.
        config: a PlannerConfig (horizon, weights, foothold rules, time budget, actions).
        goal_tolerance_m: a CoM this close to the goal has reached it (the scenario's).
        d_max_m: the foot term's margin (the costmap config's d_max).
        actions: the action set; default `action_set_from_config(config)`.
        terrain: a motion_models.terrain.TerrainCorrection to apply to each predicted
            footstep from the costmap's heights (None: the flat-ground models alone).

    Returns:
        A Plan; see the module docstring for its status and what "best" means.
    """
    _compiled()
    t0 = time.perf_counter()
    actions = action_set_from_config(config) if actions is None else actions
    if len(actions) > MAX_ACTIONS:
        raise ValueError(f"at most {MAX_ACTIONS} actions, got {len(actions)}")
    p = _parameters(config, actions, goal_xy, goal_tolerance_m, d_max_m, costmap, terrain)
    p[DEADLINE] = t0 + config.time_budget_s
    form = models.polynomial
    form = models.polynomial
    status, expansions, rows = _search(
        _start_state(start), p, form.bias, form.weights, form.quad, actions.commands,
        actions.from_rest, actions.turning, costmap.usable_distance_m,
        np.ascontiguousarray(costmap.height_m, float), _terrain_maps(terrain))
    elapsed_ms = (time.perf_counter() - t0) * 1e3
    if len(rows) == 0:
        return Plan.empty(STATUSES[status], expansions, elapsed_ms)
    return Plan(commands=rows[:, P_COMMAND:P_COMMAND + 3], com_poses_W=rows[:, P_POSE:P_POSE + 3],
                footholds_W=rows[:, P_FEET:P_FEET + 4].reshape(-1, 2, 2),
                swing_diagonals=rows[:, P_SWING].astype(np.int64),
                com_velocities_B=rows[:, P_V:P_V + 3], step_costs=rows[:, P_STEP],
                first_step_cost=float(rows[0, P_STEP]), cost=float(rows[-1, P_F]),
                expansions=int(expansions), planning_time_ms=elapsed_ms, status=STATUSES[status])


def _parameters(config, actions, goal_xy, goal_tolerance_m, d_max_m, costmap, terrain):
    """The search's scalar settings as one float array, in the order of the indices above."""
    lateral = config.goal_lateral_tolerance_m
    if lateral is None or lateral < 0:
        # Automatic: a forward-only action set cannot undo a sideways offset, so only the
        # distance along the heading counts (the original implementation's x-only test).
        lateral = math.inf if actions.forward_only else 0.0
    geometry = costmap.geometry
    return np.array((
        goal_xy[0], goal_xy[1], config.horizon, goal_tolerance_m, lateral,
        1.0 / config.com_resolution_m,
        1.0 / config.yaw_resolution_rad if config.yaw_resolution_rad > 0 else 0.0,
        geometry.origin_xy[0], geometry.origin_xy[1], 1.0 / geometry.resolution,
        config.step_cost, config.goal_weight_per_m, config.foot_weight_per_m, d_max_m,
        # The heading term steers only an action set that can turn.
        config.heading_weight_per_rad if actions.yaw_rates else 0.0,
        max(config.heading_ramp_m, 1e-9), *FootholdRules.from_config(config),
        config.limit_start_from_rest, config.reverse_max_speed_mps, terrain is not None,
        config.steer_cost, math.inf), float)


def _start_state(start: PlannerState) -> np.ndarray:
    """The start in the search's layout (S_* above)."""
    return np.concatenate((start.p_com_W, (start.yaw,), start.feet_W.ravel(), start.v_com_B,
                           start.v_com_prev_B, start.v_ref, (start.next_swing_diagonal,)))


_NO_TERRAIN = np.zeros((2, 2, 5, 8))
_NO_TERRAIN.setflags(write=False)


def _terrain_maps(terrain) -> np.ndarray:
    """(2, 2, 5, 8): per swing diagonal (FL+RR: side +1, FR+RL: -1) the correction's
    (W_level, W_speed) (TerrainCorrection.side_maps); zeros without one."""
    if terrain is None:
        return _NO_TERRAIN
    return np.array([terrain.side_maps(1.0), terrain.side_maps(-1.0)])


@functools.cache
def _compiled() -> bool:
    """Loads (or compiles, the first time on a machine) the search, outside any timed plan:
    a tiny problem, planned once per process."""
    from quadstep.motion_models import MotionModelSet
    from quadstep.perception.grid import FootCostmap, GridGeometry

    zeros = (np.zeros((3, 20)), np.zeros(3))
    models = MotionModelSet.from_coefficients(zeros, (np.zeros((2, 20)), np.zeros(2)), zeros)
    shape = (8, 8)
    costmap = FootCostmap(GridGeometry((0.0, 0.0), 0.1, shape), np.zeros(shape),
                          np.ones(shape, bool), np.zeros(shape, bool), np.ones(shape))
    form, actions = models.polynomial, make_action_set([0.0, 0.1])
    start = PlannerState(p_com_W=(0.3, 0.3), yaw=0.0, v_com_B=np.zeros(3),
                         v_com_prev_B=np.zeros(3), v_ref=np.zeros(3), v_ref_prev=np.zeros(3),
                         feet_W=np.full((4, 2), 0.3))
    p = np.zeros(N_PARAMS)
    p[HORIZON], p[INV_GRID], p[INV_COM], p[DEADLINE] = 2, 10.0, 100.0, math.inf
    _search(_start_state(start), p, form.bias, form.weights, form.quad,
            actions.commands, actions.from_rest, actions.turning, costmap.usable_distance_m,
            np.ascontiguousarray(costmap.height_m, float), _NO_TERRAIN)
    return True
