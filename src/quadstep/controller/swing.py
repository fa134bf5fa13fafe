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

LIFT_END = 0.40
DESCEND_START = 0.60
TRAVEL_START = 0.10
TRAVEL_END = 0.85


def _min_jerk(u):
    """Position and d/du of the minimum-jerk blend at scalar u (clipped to [0, 1])."""
    u = min(max(u, 0.0), 1.0)
    u2 = u * u
    return u2 * u * (10 - 15 * u + 6 * u2), 30 * u2 * (1 - u) ** 2


def _maximum(a: float, b: float) -> float:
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
    s = float(s)
    p0 = np.asarray(p_liftoff, dtype=float).reshape(-1, 3).tolist()
    p1 = np.asarray(p_target, dtype=float).reshape(-1, 3).tolist()
    # Scalar math per foot (two feet swing): the same operations as the numpy form.
    width = TRAVEL_END - TRAVEL_START
    blend, dblend = _min_jerk((s - TRAVEL_START) / width)
    travel_rate = dblend / width / duration_s
    if s > 1.0:
        late = late_descent_speed * (s - 1.0) * duration_s
    elif s < DESCEND_START:
        up, dup = _min_jerk(s / LIFT_END)
        up_rate = dup / LIFT_END / duration_s
    else:
        down_width = 1.0 - DESCEND_START
        down, ddown = _min_jerk((s - DESCEND_START) / down_width)
        down_rate = ddown / down_width / duration_s
    p, v = [], []
    for (x0, y0, z0), (x1, y1, z1) in zip(p0, p1):
        dx, dy = x1 - x0, y1 - y0
        # Height: lift, hold, descend (then continue down below the target).
        apex = _maximum(z0, z1) + clearance_m
        if s > 1.0:
            z, vz = z1 - late, -late_descent_speed
        elif s < DESCEND_START:
            z, vz = z0 + up * (apex - z0), up_rate * (apex - z0)
        else:
            z, vz = apex + down * (z1 - apex), down_rate * (z1 - apex)
        p.append((x0 + blend * dx, y0 + blend * dy, z))
        v.append((travel_rate * dx, travel_rate * dy, vz))
    return np.array(p).reshape(-1, 3), np.array(v).reshape(-1, 3)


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
    half_stance = 0.5 * stance_duration_s
    nominal = np.asarray(nominal_B_xy, dtype=float).reshape(-1, 2).tolist()
    t_all = np.broadcast_to(np.asarray(time_to_touchdown_s, dtype=float),
                            (len(nominal),)).tolist()
    px, py = (float(v) for v in p_WB_xy)
    vx, vy = (float(v) for v in v_W_xy)
    rx, ry = (float(v) for v in v_ref_W_xy)
    out = []
    for (nx, ny), t_td in zip(nominal, t_all):   # scalar math: two to four feet
        yaw_at = yaw + yaw_rate_ref * (t_td + half_stance)
        c, s = math.cos(yaw_at), math.sin(yaw_at)
        out.append((px + c * nx - s * ny + vx * t_td + rx * half_stance + gain_s * (vx - rx),
                    py + s * nx + c * ny + vy * t_td + ry * half_stance + gain_s * (vy - ry)))
    return np.array(out).reshape(-1, 2)
