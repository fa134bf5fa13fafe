"""Swing-foot trajectories: lift, travel, descend; and Raibert-style footholds.

The swing profile in the swing phase s in [0, 1]:
  - height: rises from the lift-off height to the apex over s in [0, LIFT_END]
    (smooth, zero vertical velocity at both ends), holds the apex until DESCEND_START, and
    descends to the target height (a few cm below the expected ground) by s = 1; after
    s = 1 (a late touchdown: no ground where it was expected) it keeps reaching down at
    ControllerConfig.late_descent_speed_mps until it finds ground or the swing's extension
    runs out, as real blind trot controllers handle late contact;
  - horizontal: moves from the lift-off point to the foothold over s in
    [TRAVEL_START, TRAVEL_END] with a minimum-jerk profile, so that the foot leaves and
    reaches the ground nearly vertically.
Lifting more gently than 35 % of the swing and the flat apex are what let the prototype
trot at 1 m/s and over 6 cm steps.
"""

import math

import numpy as np

from quadstep.controller.gait import jit

LIFT_END = 0.40
DESCEND_START = 0.60
TRAVEL_START = 0.10
TRAVEL_END = 0.85


@jit
def _min_jerk(u, two):
    """Position and d/du of the minimum-jerk blend at scalar u (clipped to [0, 1]).

    `two` is 2.0, passed at run time: Python's x ** 2 calls libm's pow, which is not
    always x * x to the last bit, and a constant exponent lets LLVM fold pow into x * x.
    """
    u = _py_min(_py_max(u, 0.0), 1.0)
    u2 = u * u
    return u2 * u * (10 - 15 * u + 6 * u2), 30 * u2 * (1 - u) ** two


@jit
def _py_max(a, b):
    """Python's max(a, b) for floats (NaN-handling as CPython's, which numba's may not be)."""
    return b if b > a else a


@jit
def _py_min(a, b):
    """Python's min(a, b) for floats."""
    return b if b < a else a


@jit
def _maximum(a, b):
    """np.maximum of two floats (NaN if either is; Python's max is not)."""
    return a if (a >= b or a != a) else b


def swing_apex_z(liftoff_z, target_z, clearance_m):
    """Apex height: clearance above the higher of the lift-off point and the expected ground."""
    return np.maximum(liftoff_z, target_z) + clearance_m


def swing_trajectory(s, duration_s, p_liftoff, p_target, clearance_m,
                     late_descent_speed):
    """Swing-foot positions and velocities (world frame) at the swing phase s.

    Args:
        s: swing phase, a float shared by the swinging feet (above 1: a late touchdown,
            the feet keep descending).
        duration_s: the swing's duration (converts d/ds to d/dt).
        p_liftoff: (n, 3) lift-off positions.
        p_target: (n, 3) touchdown targets (xy the foothold, z below the expected ground).
        clearance_m: apex height above max(lift-off z, target z).
        late_descent_speed: how fast the feet keep descending after s = 1 (m/s).

    Returns:
        (p (n, 3), v (n, 3)).
    """
    p0 = np.ascontiguousarray(p_liftoff, dtype=float).reshape(-1, 3)
    p1 = np.ascontiguousarray(p_target, dtype=float).reshape(-1, 3)
    return swing_trajectory_kernel(float(s), float(duration_s), p0, p1, float(clearance_m),
                                   float(late_descent_speed), 2.0)


@jit
def swing_trajectory_kernel(s, duration_s, p0, p1, clearance_m, late_descent_speed, two):
    """swing_trajectory on (n, 3) float arrays (compiled; the controller's tick calls it);
    `two` = 2.0 at run time (see _min_jerk)."""
    width = TRAVEL_END - TRAVEL_START
    blend, dblend = _min_jerk((s - TRAVEL_START) / width, two)
    travel_rate = dblend / width / duration_s
    late = up = up_rate = down = down_rate = 0.0
    if s > 1.0:
        late = late_descent_speed * (s - 1.0) * duration_s
    elif s < DESCEND_START:
        up, dup = _min_jerk(s / LIFT_END, two)
        up_rate = dup / LIFT_END / duration_s
    else:
        down_width = 1.0 - DESCEND_START
        down, ddown = _min_jerk((s - DESCEND_START) / down_width, two)
        down_rate = ddown / down_width / duration_s
    n = p0.shape[0]
    p = np.empty((n, 3))
    v = np.empty((n, 3))
    for i in range(n):
        x0, y0, z0 = p0[i, 0], p0[i, 1], p0[i, 2]
        x1, y1, z1 = p1[i, 0], p1[i, 1], p1[i, 2]
        dx, dy = x1 - x0, y1 - y0
        # Height: lift, hold, descend (then continue down below the target).
        apex = _maximum(z0, z1) + clearance_m
        if s > 1.0:
            z, vz = z1 - late, -late_descent_speed
        elif s < DESCEND_START:
            z, vz = z0 + up * (apex - z0), up_rate * (apex - z0)
        else:
            z, vz = apex + down * (z1 - apex), down_rate * (z1 - apex)
        p[i, 0], p[i, 1], p[i, 2] = x0 + blend * dx, y0 + blend * dy, z
        v[i, 0], v[i, 1], v[i, 2] = travel_rate * dx, travel_rate * dy, vz
    return p, v


def raibert_footholds(p_WB_xy, yaw, v_W_xy, v_ref_W_xy, yaw_rate_ref, nominal_B_xy,
                      time_to_touchdown_s, stance_duration_s, gain_s):
    """Raibert-style footholds (world xy) for feet that touch down in `time_to_touchdown_s`.

    The hip's projection where it will be halfway through the coming stance (moving at the
    measured velocity until touchdown, then at the reference), plus a feedback term on the
    velocity error:  p = hip(t_td + T_st / 2) + k (v - v_ref).

    Args:
        p_WB_xy: (2,) trunk position; yaw: trunk heading.
        v_W_xy, v_ref_W_xy: (2,) measured and reference horizontal velocity, world frame.
        yaw_rate_ref: reference yaw rate.
        nominal_B_xy: (n, 2) nominal foot positions in the trunk frame (under the hips).
        time_to_touchdown_s: float or (n,).
        stance_duration_s, gain_s: floats.

    Returns:
        (n, 2) world-frame footholds.
    """
    nominal = np.ascontiguousarray(nominal_B_xy, dtype=float).reshape(-1, 2)
    t_all = np.ascontiguousarray(np.broadcast_to(np.asarray(time_to_touchdown_s, dtype=float),
                                                 (len(nominal),)))
    px, py = (float(v) for v in p_WB_xy)
    vx, vy = (float(v) for v in v_W_xy)
    rx, ry = (float(v) for v in v_ref_W_xy)
    return raibert_footholds_kernel(px, py, float(yaw), vx, vy, rx, ry, float(yaw_rate_ref),
                                    nominal, t_all, float(stance_duration_s), float(gain_s))


@jit
def raibert_footholds_kernel(px, py, yaw, vx, vy, rx, ry, yaw_rate_ref, nominal_B_xy,
                             time_to_touchdown_s, stance_duration_s, gain_s):
    """raibert_footholds on floats and (n, 2), (n,) arrays (compiled)."""
    half_stance = 0.5 * stance_duration_s
    n = nominal_B_xy.shape[0]
    out = np.empty((n, 2))
    for i in range(n):
        nx, ny, t_td = nominal_B_xy[i, 0], nominal_B_xy[i, 1], time_to_touchdown_s[i]
        yaw_at = yaw + yaw_rate_ref * (t_td + half_stance)
        c, s = math.cos(yaw_at), math.sin(yaw_at)
        out[i, 0] = px + c * nx - s * ny + vx * t_td + rx * half_stance + gain_s * (vx - rx)
        out[i, 1] = py + s * nx + c * ny + vy * t_td + ry * half_stance + gain_s * (vy - ry)
    return out
