"""The command path: clamping, the NaN/inf guard and the response model.

Like Aliengo's sport mode, the surrogate does not follow a new command at once. The
reference v_f it tracks follows the (clamped) command v_c through a first-order lag with
an acceleration limit:

    dv_f/dt = clip((v_c - v_f) / tau, -a_max, a_max)      (per axis: vx, vy, yaw_rate)

integrated with the controller's period. The defaults, tau = 0.1 s and a_max = 3 m/s^2 on
vx, are the fit of this form to the real Aliengo's forward-speed steps
(analysis/results/response_model_real.md): a step from 0 to 1 m/s reaches the reference in
about 0.4 s, and the measured speed settles after about three footsteps. Switched off
(ControllerConfig.response_model = False) the reference is the clamped command.
ControllerConfig.command_gain scales the command first (default 1).
"""

import math

import numpy as np


def sanitise_command(command, lower, upper):
    """(command to use (3,), clamped (bool), non_finite (bool)).

    A command with any NaN or infinite entry becomes a stop (zeros) and is flagged; it is
    never passed on. Finite commands are clamped to [lower, upper] per axis.
    """
    vx, vy, wz = (float(v) for v in command)
    if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(wz)):
        return np.zeros(3), False, True
    used = np.array([min(max(vx, lower[0]), upper[0]), min(max(vy, lower[1]), upper[1]),
                     min(max(wz, lower[2]), upper[2])])
    return used, bool(used[0] != vx or used[1] != vy or used[2] != wz), False


def response_step(v_filtered, v_command, dt, time_constant_s, acceleration_limit, enabled=True):
    """The reference one period `dt` later (3,)."""
    if not enabled:
        return np.array(v_command, dtype=float)
    # Exact discretisation of the lag, then the acceleration limit (scalar math: 3 axes).
    alpha = 1.0 - math.exp(-dt / time_constant_s)
    out = []
    for v, c, a in zip(np.asarray(v_filtered, dtype=float).tolist(),
                       np.asarray(v_command, dtype=float).tolist(),
                       np.asarray(acceleration_limit, dtype=float).tolist()):
        delta = alpha * (c - v)
        limit = a * dt
        out.append(v + min(max(delta, -limit), limit))
    return np.array(out)
