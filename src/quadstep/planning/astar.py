"""The paper's A* over discrete velocity commands (Section III-B, Algorithm 1).

A node is the robot's state at a touchdown (eq. (1), `PlannerState`) and its depth, the
footsteps from the start. Expanding a node predicts its M successors, one per action,
with the motion models (eqs. (3)-(5); a per-diagonal model set's models of the diagonal
that swings at that footstep): the CoM and the swinging diagonal's feet move by
the predicted base-frame displacements rotated into the world, the stance feet stay, and
the CoM velocity at the next touchdown comes from the CVM. A successor is kept only if the
foothold rules (footholds.py) accept both predicted swing footholds; nothing unsafe is ever
returned. The CoM itself is not checked: only footholds touch the terrain.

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
parent's key steps in place and would repeat to the horizon, so it ends the search (not in
the escape search, `AStarPlanner.plan(..., escape=True)`: there it is dropped like any
duplicate, so that a robot stopped before a dead end sees the way back and round).

The search ends with status
    "goal": a popped node is within `goal_tolerance_m` of the goal (along the heading, and
        within `goal_lateral_tolerance_m` across, where that is set); a start at the goal
        gives an empty plan;
    "horizon": a node of depth N (or one stepping in place) is popped; the plan leads to it;
    "time_budget" / "exhausted": the budget ran out (the expansions of `expansion_budget`,
        or its wall-clock guard `time_budget_s`) / the open list emptied; the plan leads
        to the deepest node generated, ties broken by the lowest f;
    "no_safe_step": the start has no safe successor: an empty plan, a zero command.

The search is one compiled function (numba, cached on disk; docs/planner.md). AStarPlanner
packs the settings once, `plan(start, goal, costmap)` searches; astar_plan is both in one.
"""

import functools
import heapq
import math
import time
import typing

import numpy as np

from quadstep.motion_models.attitude import LEVEL_CHANGE_M
from quadstep.motion_models.attitude import SPEED_SCALE_MPS as ATTITUDE_SPEED_SCALE_MPS
from quadstep.motion_models.start import is_first_touchdown
from quadstep.motion_models.terrain import HEIGHT_SCALE_M, MAX_LEVEL_CHANGE_M
from quadstep.planning.actions import ActionSet, action_set_from_config
from quadstep.planning.compiled import grow, jit, monotonic_s
from quadstep.planning.footholds import cell, fall_risk, foothold_ok, unsafe_risk
from quadstep.planning.layout import (W_FALL, EXPANSION_CAP, IN_PLACE_ENDS, W_CONSISTENCY, B_DEPTH, B_KEY, B_PARENT, B_SAFE, B_SWING, C_A, C_B, C_F,
                                      C_GOAL, C_HEIGHT, C_POSE, C_RISK, C_USABLE, C_V, DEADLINE, D_MAX,
                                      FEET_OF_DIAGONAL, GOAL_TOL, GOAL_X, GOAL_Y, HEADING_RAMP,
                                      HORIZON, INV_COM, INV_GRID, INV_YAW, LATERAL_TOL,
                                      N_BATCH, N_BATCH_INFO, N_COLUMNS, N_DEPTH, N_FEET, N_G,
                                      N_HEIGHTS, N_NODE, N_PARAMS, N_PLAN, N_POSE, N_ROW,
                                      N_SWING, N_V, N_VPREV, N_VREF, ORIGIN_X, ORIGIN_Y,
                                      P_COMMAND, P_F, P_FEET, P_POSE, P_STEP, P_SWING, P_V,
                                      STEER, STEP_COST, TERRAIN, W_FOOT, W_GOAL, W_HEADING,
                                      W_RISK, XY_OFFSET, YAW_OFFSET)
from quadstep.planning.plan import STATUSES, Plan
from quadstep.planning.state import PlannerState

MAX_ACTIONS = 1 << 9


@jit
def _key(x, y, yaw, action, p):
    return ((int(math.floor(x * p[INV_COM] + XY_OFFSET)) << 43)
            + (int(math.floor(y * p[INV_COM] + XY_OFFSET)) << 23)
            + (int(math.floor(yaw * p[INV_YAW] + YAW_OFFSET)) << 9) + action)


@jit
def _terrain_features(dh_a, dh_b, tilt, out):
    """motion_models.terrain.base_features for one successor, written into out (5,)."""
    dh_a = dh_a if abs(dh_a) <= MAX_LEVEL_CHANGE_M else 0.0
    dh_b = dh_b if abs(dh_b) <= MAX_LEVEL_CHANGE_M else 0.0
    tilt = tilt if abs(tilt) <= MAX_LEVEL_CHANGE_M else 0.0
    out[0], out[1] = max(dh_a, 0.0) / HEIGHT_SCALE_M, min(dh_a, 0.0) / HEIGHT_SCALE_M
    out[2], out[3] = max(dh_b, 0.0) / HEIGHT_SCALE_M, min(dh_b, 0.0) / HEIGHT_SCALE_M
    out[4] = tilt / HEIGHT_SCALE_M


@jit
def _attitude_regime(dh_a, dh_b, tilt):
    """motion_models.attitude.regime_of for one successor: 1 (level_change) when a level
    change is at least LEVEL_CHANGE_M and at most MAX_LEVEL_CHANGE_M (NaN: none), else 0."""
    for h in (dh_a, dh_b, tilt):
        if abs(h) >= LEVEL_CHANGE_M and abs(h) <= MAX_LEVEL_CHANGE_M:
            return 1
    return 0


@jit
def _heading_h(t, r, p):
    """h's heading term of successor r (row r of table t)."""
    if p[W_HEADING] <= 0.0:
        return 0.0
    gx, gy = t[r, C_GOAL], t[r, C_GOAL + 1]
    error = math.atan2(-gy, -gx) - t[r, C_POSE + 2]
    error = math.atan2(math.sin(error), math.cos(error))
    distance = math.hypot(gx, gy) / (p[W_GOAL] if p[W_GOAL] > 0 else 1.0)
    return p[W_HEADING] * abs(error) * min(1.0, distance / p[HEADING_RAMP])


@jit
def _goal_h(t, r, p):
    """h's goal term: the norm of the goal columns, which carry the weight."""
    return math.hypot(t[r, C_GOAL], t[r, C_GOAL + 1]) if p[W_GOAL] > 0 else 0.0


@jit
def _at_goal(dx, dy, yaw, p):
    """(dx, dy), goal minus CoM, within the goal tolerance (see the module docstring)."""
    if dx * dx + dy * dy <= p[GOAL_TOL] * p[GOAL_TOL]:
        return True
    if p[LATERAL_TOL] <= 0.0:
        return False
    c, s = math.cos(yaw), math.sin(yaw)
    return abs(c * dx + s * dy) <= p[GOAL_TOL] and abs(c * dy - s * dx) <= p[LATERAL_TOL]


@jit
def _predict(nodes, n, bias, weights, quad, action_terms, knots, hinge, start_feet, commands,
             y):
    """Fills y (M, 8) with the models' prediction for each action from node n's state: the
    inputs are v_com, v_com_prev, the action, v_ref, and the feet relative to the CoM in
    the base frame (eq. (5): for the start, node 0, start_feet (8,), as measured); knots
    (K,) and hinge (2K, 8): the hinged variant's terms in the action's forward speed
    change (none when K = 0)."""
    c, s = math.cos(nodes[n, N_POSE + 2]), math.sin(nodes[n, N_POSE + 2])
    z = np.zeros(20)
    z[0:6] = nodes[n, N_V:N_V + 6]
    z[9:12] = nodes[n, N_VREF:N_VREF + 3]
    if n == 0:
        z[12:20] = start_feet
    else:
        for i in range(4):
            dx = nodes[n, N_FEET + 2 * i] - nodes[n, N_POSE]
            dy = nodes[n, N_FEET + 2 * i + 1] - nodes[n, N_POSE + 1]
            z[12 + 2 * i], z[13 + 2 * i] = c * dx + s * dy, c * dy - s * dx
    # y = y(z with the action 0) + action @ gradient + the action's own quadratic terms.
    common = bias.copy()
    for i in range(20):
        for o in range(8):
            common[o] += z[i] * weights[i, o]
    gradient = weights[6:9].copy()
    if action_terms.shape[0]:
        for o in range(8):
            common[o] += z @ (quad[o] @ z)
            gradient[:, o] += 2.0 * (quad[o, 6:9] @ z)
    for r in range(commands.shape[0]):
        for o in range(8):
            y[r, o] = common[o] + (commands[r, 0] * gradient[0, o] + commands[r, 1]
                                   * gradient[1, o] + commands[r, 2] * gradient[2, o])
            if action_terms.shape[0]:
                y[r, o] += action_terms[r, o]
    n_knots = knots.shape[0]
    for r in range(commands.shape[0]):
        dv = commands[r, 0] - z[0]
        for k in range(n_knots):
            up, down = max(dv - knots[k], 0.0), max(-dv - knots[k], 0.0)
            if up > 0.0 or down > 0.0:
                for o in range(8):
                    y[r, o] += up * hinge[k, o] + down * hinge[n_knots + k, o]


@jit
def _place(nodes, n, a, b, c, s, y, r, p, usable, height, t):
    """Writes successor r's row of table t from its prediction y[r]: eqs. (3), (4), the
    predicted displacements rotated into the world (c, s: cos and sin of node n's yaw; a,
    b: its swing feet), and the footholds' cells."""
    px, py, yaw = nodes[n, N_POSE], nodes[n, N_POSE + 1], nodes[n, N_POSE + 2]
    dxw, dyw = c * y[r, 0] - s * y[r, 1], s * y[r, 0] + c * y[r, 1]
    fxw, fyw = c * y[r, 3] - s * y[r, 4], s * y[r, 3] + c * y[r, 4]
    t[r, C_POSE], t[r, C_POSE + 1], t[r, C_POSE + 2] = px + dxw, py + dyw, yaw + y[r, 2]
    t[r, C_A], t[r, C_A + 1] = nodes[n, N_FEET + 2 * a] + fxw, nodes[n, N_FEET + 2 * a + 1] + fyw
    t[r, C_B], t[r, C_B + 1] = nodes[n, N_FEET + 2 * b] + fxw, nodes[n, N_FEET + 2 * b + 1] + fyw
    t[r, C_V], t[r, C_V + 1], t[r, C_V + 2] = y[r, 5], y[r, 6], y[r, 7]
    w = p[W_GOAL] if p[W_GOAL] > 0 else 1.0
    t[r, C_GOAL], t[r, C_GOAL + 1] = w * (px - p[GOAL_X] + dxw), w * (py - p[GOAL_Y] + dyw)
    for k, col in ((0, C_A), (1, C_B)):
        ix, iy, inside = cell(t[r, col], t[r, col + 1], p, usable)
        t[r, C_USABLE + k] = usable[ix, iy] if inside else -1.0
        t[r, C_HEIGHT + k] = height[ix, iy]


@jit
def _expand(nodes, n, p, y, commands, from_rest, turning, usable, height, terrain, t, keys,
            safe, first_offsets, first_actions, first, previous):
    """Expands node n: every successor's row of table t, key and f, and whether it is safe.
    With `first` (n is the start) each prediction gets the attitude correction of its regime
    and speed change added (first_offsets (2, 3, 8), AttitudeCorrection.offsets), and its
    action's row of first_actions (m, 8; (0, 8): none; the start correction). previous
    (k, 3): the previous plan's commands from this search's first footstep on; a successor
    at a depth it covers whose command differs costs p[W_CONSISTENCY] more."""
    swing = int(nodes[n, N_SWING])
    a, b = FEET_OF_DIAGONAL[swing]
    c_, d_ = FEET_OF_DIAGONAL[1 - swing]
    h_a, h_b = nodes[n, N_HEIGHTS + a], nodes[n, N_HEIGHTS + b]
    c, s = math.cos(nodes[n, N_POSE + 2]), math.sin(nodes[n, N_POSE + 2])
    v_com_x, g = nodes[n, N_V], nodes[n, N_G]
    at_rest = (nodes[n, N_VREF] == 0.0 and nodes[n, N_VREF + 1] == 0.0
               and nodes[n, N_VREF + 2] == 0.0)
    foot_cost_zero = p[STEP_COST] + 2.0 * p[W_FOOT] * p[D_MAX]
    base = np.zeros(5)
    depth = int(nodes[n, N_DEPTH])        # the successors' footstep index in the plan
    kept = p[W_CONSISTENCY] > 0.0 and depth < previous.shape[0]
    for r in range(commands.shape[0]):
        _place(nodes, n, a, b, c, s, y, r, p, usable, height, t)
        if p[TERRAIN] > 0.0:
            # The terrain correction: the prediction bent by the level changes under the
            # predicted footholds, then the footholds placed again.
            _terrain_features(t[r, C_HEIGHT] - h_a, t[r, C_HEIGHT + 1] - h_b,
                              nodes[n, N_HEIGHTS + c_] - nodes[n, N_HEIGHTS + d_], base)
            if np.any(base != 0.0):
                y[r] += base @ terrain[swing, 0] + (base * commands[r, 0]) @ terrain[swing, 1]
                _place(nodes, n, a, b, c, s, y, r, p, usable, height, t)
        if first:
            # The attitude correction of the first footstep, in the regime of the level
            # changes under its footholds (motion_models/attitude.py); then placed again.
            # Its speed change: the tilt's part, and per SPEED_SCALE_MPS speeding up or slowing down.
            regime = _attitude_regime(t[r, C_HEIGHT] - h_a, t[r, C_HEIGHT + 1] - h_b,
                                      nodes[n, N_HEIGHTS + c_] - nodes[n, N_HEIGHTS + d_])
            dv = (commands[r, 0] - v_com_x) / ATTITUDE_SPEED_SCALE_MPS
            y[r] += (first_offsets[regime, 0] + max(dv, 0.0) * first_offsets[regime, 1]
                     + max(-dv, 0.0) * first_offsets[regime, 2])
            if first_actions.shape[0]:
                y[r] += first_actions[r]
            _place(nodes, n, a, b, c, s, y, r, p, usable, height, t)
        # The error model's lateral feature: this command's or the node's own (the one
        # before it), whichever is larger (motion_models.foothold_error.lateral_feature).
        lateral = max(abs(commands[r, 1]), abs(nodes[n, N_VREF + 1]))
        safe[r] = foothold_ok(t, r, h_a, h_b, c, s, v_com_x, at_rest, commands, from_rest, p,
                              usable, lateral, nodes[n, N_V + 1])
        # f = g + step cost + h (module docstring).
        f = ((-p[W_FOOT] * min(t[r, C_USABLE], p[D_MAX])
              - p[W_FOOT] * min(t[r, C_USABLE + 1], p[D_MAX]))
             + (_goal_h(t, r, p) + (g + foot_cost_zero)))
        if turning[r]:
            f += p[STEER]
        if kept and (commands[r, 0] != previous[depth, 0] or commands[r, 1] != previous[depth, 1]
                     or commands[r, 2] != previous[depth, 2]):
            f += p[W_CONSISTENCY]
        t[r, C_RISK] = 0.0
        if p[W_RISK] > 0.0 and safe[r]:
            t[r, C_RISK] = unsafe_risk(t, r, h_a, h_b, commands[r, 0] - v_com_x, lateral,
                                       commands[r, 2], c, s, p, usable, nodes[n, N_V + 1])
            f += p[W_RISK] * t[r, C_RISK]
        if p[W_FALL] > 0.0 and safe[r]:
            f += p[W_FALL] * fall_risk(t, r, h_a, h_b, v_com_x, p)
        t[r, C_F] = f + _heading_h(t, r, p)
        keys[r] = _key(t[r, C_POSE], t[r, C_POSE + 1], t[r, C_POSE + 2], r, p)


@jit
def _child(nodes, parent, n, t, batch, r, commands, p):
    """Writes node n, the popped successor r of `batch` (table t) of node `parent`."""
    nodes[n] = nodes[parent]
    a, b = FEET_OF_DIAGONAL[int(nodes[parent, N_SWING])]
    for k in range(3):
        nodes[n, N_POSE + k] = t[r, C_POSE + k]
        nodes[n, N_V + k], nodes[n, N_VPREV + k] = t[r, C_V + k], nodes[parent, N_V + k]
        nodes[n, N_VREF + k] = commands[r, k]
    for k in range(2):
        nodes[n, N_FEET + 2 * a + k], nodes[n, N_FEET + 2 * b + k] = t[r, C_A + k], t[r, C_B + k]
    nodes[n, N_HEIGHTS + a], nodes[n, N_HEIGHTS + b] = t[r, C_HEIGHT], t[r, C_HEIGHT + 1]
    nodes[n, N_SWING], nodes[n, N_DEPTH] = 1 - nodes[parent, N_SWING], nodes[parent, N_DEPTH] + 1
    nodes[n, N_G] = t[r, C_F] - _goal_h(t, r, p) - _heading_h(t, r, p)   # g = f - h
    nodes[n, N_BATCH], nodes[n, N_ROW] = batch, r


@jit
def _order_safe(table, safe, last_level, order):
    """Writes the safe rows into order by increasing f (ties: by row), and returns how
    many; on the last level only the cheapest, since popping any depth-N node ends the
    search."""
    n = 0
    for r in range(table.shape[0]):
        if not safe[r]:
            continue
        if last_level:
            if n == 0 or table[r, C_F] < table[order[0], C_F]:
                order[0], n = r, 1
            continue
        k = n
        while k > 0 and table[order[k - 1], C_F] > table[r, C_F]:
            order[k] = order[k - 1]
            k -= 1
        order[k], n = r, n + 1
    return n


@jit
def _search(start, start_feet, p, bias, weights, quad, knots, hinge, commands, from_rest,
            turning, usable, height, terrain, first_offsets, first_actions, previous):
    """The search of the module docstring from the start node; first_offsets (2, 3, 8) give
    the attitude correction of the start's own footsteps, by their regime and speed change
    (AttitudeCorrection.offsets, _expand), first_actions (m, 8) each action's start correction
    (none: (0, 8)); previous (k, 3) the previous plan's commands for this plan's footsteps
    (k = 0: none; _expand). Returns (status index, expansions, the plan's footsteps (k,
    N_PLAN))."""
    m, horizon = commands.shape[0], int(p[HORIZON])
    if _at_goal(p[GOAL_X] - start[N_POSE], p[GOAL_Y] - start[N_POSE + 1], start[N_POSE + 2], p):
        return 0, 0, np.zeros((0, N_PLAN))
    # The action-only quadratic terms per swing diagonal (none for a linear model).
    action_terms = np.zeros((2, m if quad.shape[1] else 0, 8))
    for d in range(2):
        for r in range(action_terms.shape[1]):
            for o in range(8):
                for i in range(3):
                    for j in range(3):
                        action_terms[d, r, o] += (commands[r, i] * quad[d, o, 6 + i, 6 + j]
                                                  * commands[r, j])
    # Every record below is written before it is read: no need to zero them.
    nodes = np.empty((64, N_NODE))
    nodes[0] = start
    for i in range(4):
        ix, iy, inside = cell(start[N_FEET + 2 * i], start[N_FEET + 2 * i + 1], p, height)
        nodes[0, N_HEIGHTS + i] = height[ix, iy] if inside else math.nan
    tables = np.empty((16, m, N_COLUMNS))
    keys = np.empty((16, m), np.int64)
    orders = np.empty((16, m), np.int64)             # each batch's safe rows in f order
    batch_info = np.empty((16, N_BATCH_INFO), np.int64)
    y = np.empty((m, 8))
    safe = np.empty(m, np.bool_)
    # The start's key, with its command's index if it is an action (else any: the key only
    # has to differ in position or yaw).
    start_action = 0
    for r in range(m):
        if np.all(commands[r] == start[N_VREF:N_VREF + 3]):
            start_action = r
            break
    node_key = _key(start[N_POSE], start[N_POSE + 1], start[N_POSE + 2], start_action, p)
    closed = {node_key}
    heap = [(0.0, 0, 0)]            # (f, batch, rank): a batch through its cheapest unpopped row
    heap.pop()
    n_nodes, n_batches, node, expansions = 1, 0, 0, 0
    status, result_batch, result_rank = 3, -1, -1           # "exhausted"
    best_depth, best_f, best_batch = 0, math.inf, -1        # the deepest node generated
    w_goal = p[W_GOAL] if p[W_GOAL] > 0 else 1.0
    while True:
        expansions += 1
        depth = int(nodes[node, N_DEPTH])
        n_batches += 1
        tables, keys, orders = grow(tables, n_batches), grow(keys, n_batches), grow(orders, n_batches)
        batch_info = grow(batch_info, n_batches)
        batch = n_batches - 1
        swing = int(nodes[node, N_SWING])     # the models of the diagonal that swings next
        _predict(nodes, node, bias[swing], weights[swing], quad[swing], action_terms[swing],
                 knots, hinge[swing], start_feet, commands, y)
        _expand(nodes, node, p, y, commands, from_rest, turning, usable, height, terrain,
                tables[batch], keys[batch], safe, first_offsets, first_actions, node == 0,
                previous)
        n_safe = _order_safe(tables[batch], safe, depth + 1 >= horizon, orders[batch])
        if depth + 1 >= horizon and n_safe:
            keys[batch, orders[batch, 0]] = -1   # the last level: a terminal, no key
        batch_info[batch, B_SAFE], batch_info[batch, B_PARENT] = n_safe, node
        batch_info[batch, B_DEPTH], batch_info[batch, B_SWING] = depth + 1, nodes[node, N_SWING]
        batch_info[batch, B_KEY] = node_key
        if n_safe:
            f_best = tables[batch, orders[batch, 0], C_F]
            heapq.heappush(heap, (f_best, batch, 0))
            if depth + 1 > best_depth or (depth + 1 == best_depth and f_best < best_f):
                best_depth, best_f, best_batch = depth + 1, f_best, batch
        # Pop the next node.
        node = -1
        while heap:
            _, batch, rank = heapq.heappop(heap)
            if rank + 1 < batch_info[batch, B_SAFE]:
                heapq.heappush(heap, (tables[batch, orders[batch, rank + 1], C_F], batch, rank + 1))
            r = orders[batch, rank]
            key = keys[batch, r]
            if key in closed:
                if key == batch_info[batch, B_KEY] and p[IN_PLACE_ENDS] > 0:
                    # Stepping in place: a terminal, like depth N.
                    status, result_batch, result_rank = 1, batch, rank
                    break
                continue
            if _at_goal(-tables[batch, r, C_GOAL] / w_goal, -tables[batch, r, C_GOAL + 1] / w_goal,
                        tables[batch, r, C_POSE + 2], p):
                status, result_batch, result_rank = 0, batch, rank
                break
            if batch_info[batch, B_DEPTH] >= horizon:
                status, result_batch, result_rank = 1, batch, rank
                break
            closed.add(key)
            n_nodes += 1
            nodes = grow(nodes, n_nodes)
            node, node_key = n_nodes - 1, key
            _child(nodes, batch_info[batch, B_PARENT], node, tables[batch], batch, r, commands, p)
            break
        if result_batch >= 0 or node < 0:
            break
        if monotonic_s() > p[DEADLINE] or expansions >= p[EXPANSION_CAP]:
            status = 2
            break
    if result_batch < 0:
        if best_batch < 0:
            return 4, expansions, np.zeros((0, N_PLAN))
        result_batch, result_rank = best_batch, 0
    return status, expansions, _walk_back(result_batch, orders[result_batch, result_rank],
                                          tables, batch_info, nodes, commands, turning, p)


@jit
def _walk_back(batch, r, tables, batch_info, nodes, commands, turning, p):
    """The plan's footsteps, from the start to the successor (batch, r)."""
    plan = np.empty((batch_info[batch, B_DEPTH], N_PLAN))
    for k in range(plan.shape[0] - 1, -1, -1):
        row = tables[batch, r]
        plan[k, P_POSE:P_POSE + 3] = row[C_POSE:C_POSE + 3]
        plan[k, P_FEET:P_FEET + 4] = row[C_A:C_A + 4]
        plan[k, P_V:P_V + 3] = row[C_V:C_V + 3]
        plan[k, P_COMMAND:P_COMMAND + 3] = commands[r]
        plan[k, P_STEP] = ((p[STEP_COST] + (p[STEER] if turning[r] else 0.0)) + p[W_FOOT]
                           * (max(0.0, p[D_MAX] - row[C_USABLE])
                              + max(0.0, p[D_MAX] - row[C_USABLE + 1]))
                           + p[W_RISK] * row[C_RISK])
        plan[k, P_SWING], plan[k, P_F] = batch_info[batch, B_SWING], row[C_F]
        parent = nodes[batch_info[batch, B_PARENT]]
        batch, r = int(parent[N_BATCH]), int(parent[N_ROW])
    return plan


class AStarPlanner:
    """The search set up for one model set and PlannerConfig: what PlannerSystem holds. The
    settings that do not change between replans are packed once (a later change to the
    config is not seen: make a new planner).

    Args:
        models: a MotionModelSet (its `polynomial` form is what the search evaluates).
        config: a PlannerConfig (horizon, weights, foothold rules, time budget, actions).
        goal_tolerance_m: a CoM this close to the goal has reached it (the scenario's).
        d_max_m: the foot term's margin (the costmap config's d_max).
        actions: the action set; default `action_set_from_config(config)`.
        terrain: a motion_models.terrain.TerrainCorrection to apply to each predicted
            footstep from the costmap's heights (None: the flat-ground models alone).
        attitude: a motion_models.attitude.AttitudeCorrection to apply to the first
            footstep from the start's roll and pitch and each action's forward speed
            change, in the regime of the level changes under its predicted footholds
            (None: none).
        start_correction: a motion_models.start.StartCorrection to add to the first
            footstep when the start is a run's first touchdown (`is_first_touchdown`), by
            each action's forward speed change (None: none).
    """

    def __init__(self, models, config, *, goal_tolerance_m: float = 0.05,
                 d_max_m: float = 0.12, actions: typing.Optional[ActionSet] = None,
                 terrain=None, attitude=None, start_correction=None):
        _compiled()
        self.actions = action_set_from_config(config) if actions is None else actions
        if len(self.actions) > MAX_ACTIONS:
            raise ValueError(f"at most {MAX_ACTIONS} actions, got {len(self.actions)}")
        self._form = models.polynomial
        self._settings = _parameters(config, self.actions, goal_tolerance_m, d_max_m, terrain,
                                     models.foothold_error, models.fall_risk)
        self._budget_s = float(config.time_budget_s)
        self._escape = (max(int(config.escape_horizon), 1), float(config.escape_time_budget_s),
                        _cap(config.escape_expansion_budget),
                        float(config.escape_consistency_cost))
        self.terrain = terrain
        self._terrain = _terrain_maps(terrain)
        self.attitude = attitude
        self.start_correction = start_correction

    def plan(self, start: PlannerState, goal_xy, costmap, escape: bool = False,
             previous=None) -> Plan:
        """Up to `config.horizon` footsteps from `start` towards `goal_xy` (2,) on a
        FootCostmap; see the module docstring for the Plan's status and what "best" means.
        With `escape`, the escape search: `config.escape_horizon` footsteps deep within
        `config.escape_expansion_budget` (and `escape_time_budget_s`), and a node that
        steps in place is a duplicate like any other instead of ending the search
        (PlannerSystem runs it when the robot has made no progress for
        `config.escape_after_s`). `previous` (k, 3): the previous plan's commands for this
        plan's footsteps (its own first one executed), which `config.plan_consistency_cost`
        keeps to; None: none."""
        t0 = time.perf_counter()
        p = self._settings.copy()
        budget_s = self._budget_s
        if escape:
            p[HORIZON], p[IN_PLACE_ENDS] = self._escape[0], 0.0
            budget_s, p[EXPANSION_CAP] = self._escape[1], self._escape[2]
            p[W_CONSISTENCY] = self._escape[3]
        p[GOAL_X], p[GOAL_Y] = goal_xy[0], goal_xy[1]
        p[ORIGIN_X], p[ORIGIN_Y] = costmap.geometry.origin_xy
        p[INV_GRID] = 1.0 / costmap.geometry.resolution
        p[DEADLINE] = t0 + budget_s
        form, actions = self._form, self.actions
        first_offsets = _first_offsets(self.attitude, start)
        first_actions = _first_actions(self.start_correction, start, actions.commands)
        status, expansions, rows = _search(
            _start_node(start), start.feet_rel_B, p, form.bias, form.weights, form.quad,
            form.knots, form.hinge, actions.commands, actions.from_rest, actions.turning,
            costmap.usable_distance_m,
            np.ascontiguousarray(costmap.height_m, float), self._terrain, first_offsets,
            first_actions,
            _previous_commands(previous))
        elapsed_ms = (time.perf_counter() - t0) * 1e3
        if len(rows) == 0:
            return Plan.empty(STATUSES[status], expansions, elapsed_ms)
        rows.setflags(write=False)     # and so every view of it in the Plan
        swings = rows[:, P_SWING].astype(np.int64)
        swings.setflags(write=False)
        return Plan(commands=rows[:, P_COMMAND:P_COMMAND + 3],
                    com_poses_W=rows[:, P_POSE:P_POSE + 3],
                    footholds_W=rows[:, P_FEET:P_FEET + 4].reshape(-1, 2, 2),
                    swing_diagonals=swings, com_velocities_B=rows[:, P_V:P_V + 3],
                    step_costs=rows[:, P_STEP], first_step_cost=float(rows[0, P_STEP]),
                    cost=float(rows[-1, P_F]), expansions=int(expansions),
                    planning_time_ms=elapsed_ms, status=STATUSES[status])


def astar_plan(start: PlannerState, goal_xy, models, costmap, config, *,
               goal_tolerance_m: float = 0.05, d_max_m: float = 0.12,
               actions: typing.Optional[ActionSet] = None, terrain=None,
               attitude=None, start_correction=None) -> Plan:
    """One search: `AStarPlanner(models, config, ...).plan(start, goal_xy, costmap)` (see
    AStarPlanner for the arguments)."""
    return AStarPlanner(models, config, goal_tolerance_m=goal_tolerance_m, d_max_m=d_max_m,
                        actions=actions, terrain=terrain,
                        attitude=attitude,
                        start_correction=start_correction).plan(start, goal_xy, costmap)


def _parameters(config, actions, goal_tolerance_m, d_max_m, terrain, foothold_error,
                fall_risk_table=None):
    """The search's scalar settings as one float array, in layout.py's order (the goal, the
    costmap's geometry and the deadline are set per search)."""
    lateral = config.goal_lateral_tolerance_m
    if lateral is None or lateral < 0:
        # Automatic: a forward-only action set cannot undo a sideways offset, so only the
        # distance along the heading counts (the original implementation's x-only test).
        lateral = math.inf if actions.forward_only else 0.0
    rules = config.foothold_rules
    return np.array((
        math.nan, math.nan, config.horizon, goal_tolerance_m, lateral,
        1.0 / config.com_resolution_m,
        1.0 / config.yaw_resolution_rad if config.yaw_resolution_rad > 0 else 0.0,
        math.nan, math.nan, math.nan,
        config.step_cost, config.goal_weight_per_m, config.foot_weight_per_m, d_max_m,
        # The heading term steers only an action set that can turn.
        config.heading_weight_per_rad if actions.yaw_rates else 0.0,
        max(config.heading_ramp_m, 1e-9), max(config.min_foot_clearance_m, 1e-12),
        rules.clearance_per_speed_change_s, rules.max_foot_height_change_m,
        rules.step_up_height_m, rules.step_up_margin_m, rules.step_up_margin_feet == "both",
        rules.level_change_max_speed_change_mps,
        config.limit_start_from_rest, config.reverse_max_speed_mps, terrain is not None,
        config.steer_cost, math.inf, rules.error_margin_sigmas,
        # The risk's price: only with a foothold error model to give the risk.
        config.unsafe_risk_weight if foothold_error is not None else 0.0,
        *_error_coefficients(rules.error_margin_sigmas, config.unsafe_risk_weight,
                             foothold_error),
        {"laplace": 1.0, "mixture": 2.0}.get(getattr(foothold_error, "tail", None), 0.0),
        # The falls' price: only with a fall risk table to give them.
        config.fall_risk_weight if fall_risk_table is not None else 0.0,
        *(fall_risk_table.parameters if fall_risk_table is not None
          else (0.0, 1.0, 2.0, 3.0) * 2 + (0.0,) * 9),
        *(foothold_error.lurch_coef if foothold_error is not None else (0.0,) * 5),
        foothold_error.lurch_spread_m if foothold_error is not None else 0.0,
        1.0,
        *(foothold_error.shortfall_coef if foothold_error is not None else (0.0,) * 6),
        _cap(config.expansion_budget), config.plan_consistency_cost),
        float)


def _first_offsets(attitude, start: PlannerState) -> np.ndarray:
    """(2 regimes, 3, 8) offsets of the first footstep (_expand): the attitude correction's
    for the start's tilt; read-only, as the compiled signature's (no second compilation)."""
    if attitude is None:
        return _NO_OFFSETS
    offsets = attitude.offsets(start.roll, start.pitch, start.next_swing_diagonal)
    offsets.setflags(write=False)
    return offsets


def _first_actions(start_correction, start: PlannerState, commands) -> np.ndarray:
    """(m, 8) additions to each action's first footstep (_expand): the start correction at
    the action's forward speed change, from a first touchdown (StartCorrection.correction,
    which holds the speed change within what it was fitted on); (0, 8): none."""
    if start_correction is None or not is_first_touchdown(start.v_com_prev_B, start.v_ref):
        return _NO_ACTIONS
    rows = np.ascontiguousarray(start_correction.correction(
        np.asarray(commands)[:, 0] - start.v_com_B[0], start.next_swing_diagonal), float)
    rows.setflags(write=False)
    return rows


_NO_ACTIONS = np.zeros((0, 8))
_NO_ACTIONS.setflags(write=False)
_NO_PREVIOUS = np.zeros((0, 3))
_NO_PREVIOUS.setflags(write=False)


def _previous_commands(previous) -> np.ndarray:
    """A previous plan's commands as the search reads them: (k, 3), read-only."""
    if previous is None or len(previous) == 0:
        return _NO_PREVIOUS
    commands = np.array(previous, dtype=float).reshape(-1, 3)
    commands.setflags(write=False)
    return commands


def _cap(expansions):
    """An expansion budget as the search reads it: 0 (none) is infinite."""
    return float(expansions) if expansions > 0 else math.inf


def _error_coefficients(sigmas, risk_weight, foothold_error):
    """The foothold error model's coefficients (zeros where neither the margin nor the risk
    cost uses them). The margin needs the model; the risk cost is off without one."""
    if sigmas > 0 and foothold_error is None:
        raise ValueError("planner.foothold_rules.error_margin_sigmas > 0 needs a model set "
                         "with a foothold error model (foothold_error.json)")
    if (sigmas <= 0 and risk_weight <= 0) or foothold_error is None:
        return (0.0,) * 8
    return foothold_error.coef


def _start_node(start: PlannerState) -> np.ndarray:
    """The start as the search's node 0 (N_* above; the search looks up its feet's heights)."""
    return np.concatenate((start.p_com_W, (start.yaw,), start.feet_W.ravel(), _NO_HEIGHTS,
                           start.v_com_B, start.v_com_prev_B, start.v_ref,
                           (start.next_swing_diagonal, 0.0, 0.0, 0.0, 0.0)))


_NO_HEIGHTS, _NO_TERRAIN = np.full(4, math.nan), np.zeros((2, 2, 5, 8))
_NO_TERRAIN.setflags(write=False)
_NO_OFFSETS = np.zeros((2, 3, 8))
_NO_OFFSETS.setflags(write=False)


def _terrain_maps(terrain) -> np.ndarray:
    """(2, 2, 5, 8): per swing diagonal (FL+RR: side +1, FR+RL: -1) the correction's
    (W_level, W_speed) (TerrainCorrection.side_maps); zeros without one."""
    if terrain is None:
        return _NO_TERRAIN
    maps = np.array([terrain.side_maps(1.0), terrain.side_maps(-1.0)])
    maps.setflags(write=False)
    return maps


@functools.cache
def _compiled() -> bool:
    """Loads the search (compiling it, the first time on a machine) outside any timed plan,
    with the argument types of a real one (read-only model, action and terrain arrays)."""
    def read_only(*shape, dtype=float):
        array = np.zeros(shape, dtype)
        array.setflags(write=False)
        return array

    grid, p = np.zeros((4, 4)), np.zeros(N_PARAMS)
    p[HORIZON], p[DEADLINE], p[EXPANSION_CAP] = 1, math.inf, math.inf
    _search(np.zeros(N_NODE), np.zeros(8), p, read_only(2, 8), read_only(2, 20, 8),
            read_only(2, 0, 20, 20), read_only(0), read_only(2, 0, 8), read_only(1, 3),
            read_only(1, dtype=bool), read_only(1, dtype=bool), grid, grid, _NO_TERRAIN,
            _NO_OFFSETS, _NO_ACTIONS, _NO_PREVIOUS)
    return True
