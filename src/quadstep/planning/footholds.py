"""The foothold rules of the search: one small compiled function each.

A successor (row r of its batch's table, columns layout.C_*) is kept only if every rule accepts it. Each
rule reads its settings from the search's parameter array (set from PlannerConfig and its
`foothold_rules` block by astar._parameters); a rule that is off (an infinite limit, a zero
margin) accepts everything.
"""

import math

from quadstep.motion_models.terrain import MAX_LEVEL_CHANGE_M
from quadstep.planning.compiled import jit
from quadstep.motion_models.foothold_error import LAPLACE_MEAN_NORM
from quadstep.planning.layout import (C_A, C_B, C_HEIGHT, C_USABLE, CLEARANCE, CLEARANCE_PER_MPS,
                                      ERROR_COEF, ERROR_SIGMAS, ERROR_TAIL, FALL_TABLE, FROM_REST, INV_GRID, LEVEL_DV,
                                      LURCH_COEF, LURCH_SPREAD, SHORTFALL_COEF,
                                      MAX_DH, ORIGIN_X, ORIGIN_Y, REVERSE_SPEED, STEP_UP_BOTH,
                                      STEP_UP_H, STEP_UP_MARGIN)

# The foothold error model gives the error's mean norm; for an isotropic 2-D Gaussian error of
# spread s per axis that mean is s * sqrt(pi / 2).
MEAN_NORM_PER_AXIS_SIGMA = math.sqrt(math.pi / 2.0)


@jit
def cell(x, y, p, grid):
    """The grid cell (clipped onto the window) nearest to world (x, y), and if it lies inside."""
    ix = int(math.floor((x - p[ORIGIN_X]) * p[INV_GRID] + 0.5))
    iy = int(math.floor((y - p[ORIGIN_Y]) * p[INV_GRID] + 0.5))
    nx, ny = grid.shape
    inside = 0 <= ix < nx and 0 <= iy < ny
    return min(max(ix, 0), nx - 1), min(max(iy, 0), ny - 1), inside


@jit
def _usable(x, y, p, usable):
    """The usable distance at (x, y): > 0 only on known safe cells, -1 outside the window."""
    ix, iy, inside = cell(x, y, p, usable)
    return usable[ix, iy] if inside else -1.0


@jit
def _level(dh):
    """A level change as the foothold error model counts it: beyond MAX_LEVEL_CHANGE_M (into
    a gap) or unknown, none."""
    return dh if abs(dh) <= MAX_LEVEL_CHANGE_M else 0.0


@jit
def _error_sigma(dh, dv, vy, wz, com_vy, p):
    """The models' foothold error (m) for a foot that changes level by dh (motion_models.
    foothold_error: a change beyond MAX_LEVEL_CHANGE_M, or unknown, counts as none); vy the
    lateral feature, com_vy the CoM's sideways speed when the footstep begins."""
    dh = _level(dh)
    return (p[ERROR_COEF] + p[ERROR_COEF + 1] * abs(dv) + p[ERROR_COEF + 2] * max(dh, 0.0)
            + p[ERROR_COEF + 3] * max(-dh, 0.0) + p[ERROR_COEF + 4] * abs(vy)
            + p[ERROR_COEF + 5] * abs(wz) + p[ERROR_COEF + 6] * max(dv, 0.0)
            + p[ERROR_COEF + 7] * com_vy * com_vy)


@jit
def _clear(t, r, h_a, h_b, dv, vy, wz, com_vy, p):
    """Both footholds at least the clearance from unsafe cells, plus clearance_per_speed_change_s
    per m/s of speed change, plus error_margin_sigmas times the models' foothold error there."""
    needed = p[CLEARANCE] + p[CLEARANCE_PER_MPS] * abs(dv)
    if p[ERROR_SIGMAS] <= 0.0:
        return t[r, C_USABLE] >= needed and t[r, C_USABLE + 1] >= needed
    for k, h_old in ((0, h_a), (1, h_b)):
        margin = p[ERROR_SIGMAS] * _error_sigma(t[r, C_HEIGHT + k] - h_old, dv, vy, wz, com_vy,
                                                p)
        if not t[r, C_USABLE + k] >= needed + margin:
            return False
    return True


@jit
def _lurch_probability(dh, dh_partner, dv, p):
    """The mixture tail's probability that a foot's footstep lurches (motion_models.
    foothold_error: logistic in the uneven step down, the step up, and the acceleration and
    deceleration, dv's positive and negative parts)."""
    dh, dh_partner = _level(dh), _level(dh_partner)
    uneven = abs(max(-dh, 0.0) - max(-dh_partner, 0.0))
    z = (p[LURCH_COEF] + p[LURCH_COEF + 1] * uneven + p[LURCH_COEF + 2] * max(dh, 0.0)
         + p[LURCH_COEF + 3] * max(dv, 0.0) + p[LURCH_COEF + 4] * max(-dv, 0.0))
    return 1.0 / (1.0 + math.exp(-z))


# The shortfall's look along the heading: at most this far (m) and this many steps.
SHORTFALL_REACH_M, SHORTFALL_STEPS = 0.3, 16


@jit
def shortfall_distance(x, y, ux, uy, p, usable):
    """How far (m, up to SHORTFALL_REACH_M) from (x, y) along the unit direction (ux, uy)
    the first cell lies that is not known safe: sphere tracing on the usable distance (each
    cell's distance to the nearest unsafe one), at least half a grid cell per step."""
    step_min = 0.5 / p[INV_GRID]
    travelled = 0.0
    for _ in range(SHORTFALL_STEPS):
        d = _usable(x + travelled * ux, y + travelled * uy, p, usable)
        if not d > 0.0:
            return travelled
        travelled += max(d, step_min)
        if travelled >= SHORTFALL_REACH_M:
            return SHORTFALL_REACH_M
    return travelled


@jit
def unsafe_risk(t, r, h_a, h_b, dv, vy, wz, c, s, p, usable, com_vy):
    """The probability that either swing foot of successor r lands on an unsafe cell: each
    foot's error across its distance d to the nearest unsafe cell follows the foothold error
    model's tail with the size it gives there: Gaussian with per-axis spread s = sigma /
    sqrt(pi / 2), a miss by more than d with probability Q(d / s) (the normal tail);
    Laplace with scale b = sigma / LAPLACE_MEAN_NORM, exp(-d / b) / 2; or the mixture,
    (1 - P(lurch)) Q(d / s) + P(lurch) Q(d / lurch spread). Plus the model's shortfall:
    a foot lands more than d' short, against the speed change dv (behind along the heading
    (c, s) when dv >= 0, ahead when below), with probability exp(-d' / b) / 2, b from dv and
    the pair's level change (motion_models.foothold_error), d' the distance from its
    foothold in that direction to the first cell not known safe. The feet count as
    independent: the sum of the (small) probabilities."""
    risk = 0.0
    dh = (t[r, C_HEIGHT] - h_a, t[r, C_HEIGHT + 1] - h_b)
    acc, dec = max(dv, 0.0), max(-dv, 0.0)
    level = max(abs(_level(dh[0])), abs(_level(dh[1])))
    b_short = (p[SHORTFALL_COEF] + p[SHORTFALL_COEF + 1] * acc + p[SHORTFALL_COEF + 2] * dec
               + level * (p[SHORTFALL_COEF + 3] + p[SHORTFALL_COEF + 4] * acc
                          + p[SHORTFALL_COEF + 5] * dec))
    if b_short > 0.0:
        back = -1.0 if dv >= 0.0 else 1.0
        for col in (C_A, C_B):
            d_short = shortfall_distance(t[r, col], t[r, col + 1], back * c, back * s, p, usable)
            risk += 0.5 * math.exp(-d_short / b_short)
    tail = p[ERROR_TAIL]
    for k in range(2):
        sigma = _error_sigma(dh[k], dv, vy, wz, com_vy, p)
        d = t[r, C_USABLE + k]
        if sigma > 0.0 and tail == 1.0:
            # The model's Laplace tail: P(error > d) = exp(-d / scale) / 2.
            risk += 0.5 * math.exp(-max(d, 0.0) / (sigma / LAPLACE_MEAN_NORM))
        elif sigma > 0.0:
            spread = sigma / MEAN_NORM_PER_AXIS_SIGMA
            miss = 0.5 * math.erfc(d / (spread * math.sqrt(2.0)))
            if tail == 2.0:
                lurch = _lurch_probability(dh[k], dh[1 - k], dv, p)
                wide = 0.5 * math.erfc(d / (p[LURCH_SPREAD] * math.sqrt(2.0)))
                miss = (1.0 - lurch) * miss + lurch * wide
            risk += miss
        elif not d > 0.0:
            risk += 1.0
    return risk


@jit
def _bin(x, p, first):
    """The bin (0-2) of x among the 4 increasing edges at p[first:first + 4]; -1 outside."""
    for i in range(3):
        if p[first + i] < x <= p[first + i + 1]:
            return i
    return -1


@jit
def fall_risk(t, r, h_a, h_b, v_com_x, p):
    """The falls per footstep that the fall risk table (motion_models/fall_risk.py) gives for
    successor r: by the deeper swing foot's step down at its predicted foothold (a change
    beyond MAX_LEVEL_CHANGE_M, into a gap, or unknown, counts as none) and the CoM's forward
    speed; 0 outside the table."""
    deeper = 0.0
    for k, h_old in ((0, h_a), (1, h_b)):
        dh = t[r, C_HEIGHT + k] - h_old
        if abs(dh) <= MAX_LEVEL_CHANGE_M and -dh > deeper:
            deeper = -dh
    i, j = _bin(deeper, p, FALL_TABLE), _bin(v_com_x, p, FALL_TABLE + 4)
    if i < 0 or j < 0:
        return 0.0
    return p[FALL_TABLE + 8 + 3 * i + j]


@jit
def _height_change_ok(t, r, h_a, h_b, p):
    """No foot lands more than max_foot_height_change_m above or below where it was (a foot
    whose old height is unknown may land anywhere known)."""
    if p[MAX_DH] == math.inf:
        return True
    for h_new, h_old in ((t[r, C_HEIGHT], h_a), (t[r, C_HEIGHT + 1], h_b)):
        if not abs(h_new - (h_old if h_old == h_old else 0.0)) <= (p[MAX_DH] if h_old == h_old
                                                                   else math.inf):
            return False
    return True


@jit
def _step_up_ok(t, r, h_a, h_b, c, s, p, usable):
    """A foot that steps up is also usable step_up_margin_m behind its foothold, along the
    heading (stepping up, the robot lands short); with "both", only where both step up."""
    if p[STEP_UP_MARGIN] <= 0.0:
        return True
    up_a, up_b = t[r, C_HEIGHT] - h_a > p[STEP_UP_H], t[r, C_HEIGHT + 1] - h_b > p[STEP_UP_H]
    if p[STEP_UP_BOTH] > 0.0 and not (up_a and up_b):
        return True
    back = p[STEP_UP_MARGIN]
    for up, x, y in ((up_a, t[r, C_A], t[r, C_A + 1]), (up_b, t[r, C_B], t[r, C_B + 1])):
        if up and _usable(x - back * c, y - back * s, p, usable) < p[CLEARANCE]:
            return False
    return True


@jit
def _level_change_ok(t, r, h_a, h_b, dv, p):
    """Where a swing foot changes level, the command is close to the CoM's speed."""
    changes = (abs(t[r, C_HEIGHT] - h_a) > p[STEP_UP_H]
               or abs(t[r, C_HEIGHT + 1] - h_b) > p[STEP_UP_H])
    return not changes or abs(dv) <= p[LEVEL_DV]


@jit
def _command_ok(r, at_rest, v_com_x, command_x, from_rest, p):
    """From rest (a zero command) only the small commands (limit_start_from_rest); backward
    commands (the models never saw any) only near rest."""
    if p[FROM_REST] > 0.0 and at_rest and not from_rest[r]:
        return False
    return not (command_x < 0.0 and abs(v_com_x) > p[REVERSE_SPEED])


@jit
def foothold_ok(t, r, h_a, h_b, c, s, v_com_x, at_rest, commands, from_rest, p, usable,
                lateral, com_vy):
    """Every rule, for successor r (row r of its batch's table t, command r of commands;
    h_a, h_b: where its swing feet were; c, s: the node's heading; at_rest: the node's
    command is zero; lateral: the error model's lateral feature; com_vy: the node's CoM
    sideways speed)."""
    command_x = commands[r, 0]
    dv = command_x - v_com_x
    return (_clear(t, r, h_a, h_b, dv, lateral, commands[r, 2], com_vy, p)
            and _height_change_ok(t, r, h_a, h_b, p)
            and _level_change_ok(t, r, h_a, h_b, dv, p)
            and _step_up_ok(t, r, h_a, h_b, c, s, p, usable)
            and _command_ok(r, at_rest, v_com_x, command_x, from_rest, p))
