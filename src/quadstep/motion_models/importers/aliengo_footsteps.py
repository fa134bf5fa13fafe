"""Importer of the real Aliengo footstep logs (48 columns, no header; columns in data/README.md).

One row per detected touchdown. Row i is the touchdown t of a sample whose labels come
from row i+1 and whose history (t-1) comes from row i-1. The command logged at row i
is the one sent at that touchdown (the CoM already responds to it between rows i and
i+1), so it is v_ref(t); the swing flags of row i+1 name the diagonal that swung from
i to i+1 (its feet moved about 0.38 m, the other pair about 0.01 m).

Every line ends in exactly one bucket: kept (the touchdown t of a sample) or dropped
for the first of these reasons that applies:

- ``malformed_line``: not 48 comma-separated fields, a field that is not a finite
  number, swing flags that are not True/False, or both flags True. It also ends the
  session: no sample is learned across it.
- ``session_start``: the row lacks the history its velocity needs: row t-1 in the same session
  (within 0.4 s), and for ``window``/``odometry`` also row t-2 (v_com(t-1) reads it).
- ``session_break``: the last row of a session: the next row is more than 0.4 s later,
  malformed, not later at all, or missing (end of file), so there is no next touchdown.
- ``swing_flags_both_false``: row t or row t+1 has both swing flags False
  (the first step of a session; the swinging diagonal is unknown).
- ``turn_on_the_spot``: the yaw-rate command is zero (|w| < 1e-6 rad/s) but the
  heading changed by more than `turn_threshold_rad` (default 0.03 rad) over a step the
  sample reads (turn rule ``span``: from the first history row to t+1; ``step``: only
  from t to t+1). Forward trotting in these logs changes heading by at most
  0.016 rad per step; the operator's 180-degree turns in the 0.0 blocks by 0.1-0.4 rad.

Velocity (``velocity``, data/README.md): ``sample`` the logged estimate at the touchdown;
``window`` its mean at t-1 and t; ``odometry`` the odometry displacement from t-1 to t over
the time between them, in the heading frame at t.

Positions: CoM x-y from the odometry's x-y differences between consecutive rows (its z
drifts and is not used); heading from the IMU quaternion in x, y, z, w order. Feet
world positions use the full base orientation (stance feet then move 0.006-0.011 m
per step, against 0.007-0.012 m with yaw only). Displacements are rotated into the
heading (yaw-only) frame at t. The base origin stands in for the CoM.
"""

import math
import os

import numpy as np

from quadstep.errors import UsageError
from quadstep.interfaces import wrap_angle, yaw_of_rotation
from quadstep.motion_models.dataset import concatenate_samples, make_samples, sha256_file
from quadstep.motion_models.importers import ImportResult

DESCRIPTION = "real Unitree Aliengo footstep logs (48 columns, one row per touchdown)"
N_COLUMNS = 48
SESSION_GAP_S = 0.4
DEFAULT_TURN_THRESHOLD_RAD = 0.03
ZERO_YAW_COMMAND_RADPS = 1e-6
# What v_com is (at t, t-1 and, as the CVM's label, t+1); data/README.md and
# analysis/results/real_velocity_labels.md say why the default is the default.
VELOCITY_DEFINITIONS = ("sample", "window", "odometry", "filtered")
DEFAULT_VELOCITY = "sample"
# `filtered`: f(t) = w s(t) + (1 - w) f(t-1) over the session's touchdowns (s: the logged estimate).
DEFAULT_FILTER_WEIGHT = 0.5
# How many rows before a touchdown its velocity needs: v_com(t) needs rows t - k .. t
# (`filtered` reads the session's rows before t when there are any, and is s(t) at its first row).
VELOCITY_LOOKBACK = {"sample": 0, "window": 1, "odometry": 1, "filtered": 0}


def velocity_definition_name(velocity, filter_weight=DEFAULT_FILTER_WEIGHT):
    """The `velocity_definition` recorded in a dataset's meta: `filtered` carries its weight."""
    return f"filtered:{filter_weight:g}" if velocity == "filtered" else velocity
TURN_RULES = ("span", "step")
DEFAULT_TURN_RULE = "span"
REASONS = ("malformed_line", "session_start", "session_break", "swing_flags_both_false",
           "turn_on_the_spot")
CONTROLLER = {
    "id": "unitree-aliengo-builtin-trot",
    "robot": "Unitree Aliengo (real)",
    "description": "the robot's blind built-in controller, sport mode 3.0, trot, forward commands only",
}


def add_options(parser):
    parser.add_argument("--turn-threshold-rad", type=float, default=DEFAULT_TURN_THRESHOLD_RAD,
                        help="heading change per step (rad) above which a step with no yaw-rate "
                             f"command counts as a turn on the spot (default {DEFAULT_TURN_THRESHOLD_RAD})")
    parser.add_argument("--velocity", choices=VELOCITY_DEFINITIONS, default=DEFAULT_VELOCITY,
                        help="what the CoM velocity v_com (input at t and t-1, CVM label at t+1) is: "
                             "sample = the robot's velocity estimate at the touchdown; "
                             "window = the mean of that estimate at this and the previous touchdown; "
                             "odometry = the odometry displacement over the step that ends at the "
                             "touchdown, divided by its duration; filtered = f(t) = w s(t) + (1 - w) f(t-1), "
                             "s the estimate at each touchdown of the session, w = --filter-weight "
                             f"(default {DEFAULT_VELOCITY}; data/README.md)")
    parser.add_argument("--filter-weight", type=float, default=DEFAULT_FILTER_WEIGHT,
                        help="the weight w of the newest touchdown's estimate in --velocity filtered, in (0, 1] "
                             f"(default {DEFAULT_FILTER_WEIGHT}; 1 = sample)")
    parser.add_argument("--turn-rule", choices=TURN_RULES, default=DEFAULT_TURN_RULE,
                        help="which steps a turn on the spot drops a sample for: span = any step between "
                             "the rows the sample reads; step = only the step from t to t+1 whose outcome "
                             f"it labels (default {DEFAULT_TURN_RULE})")


def parse_line(line):
    """One log line -> (46 floats, (flag FL+RR, flag FR+RL)) or None when malformed."""
    fields = line.strip().split(",")
    if len(fields) != N_COLUMNS:
        return None
    try:
        values = [float(v) for v in fields[:46]]
    except ValueError:
        return None
    if not all(math.isfinite(v) for v in values):
        return None
    flags = []
    for v in fields[46:]:
        v = v.strip()
        if v not in ("True", "False"):
            return None
        flags.append(v == "True")
    if flags[0] and flags[1]:
        return None
    return values, tuple(flags)


def _yaw_and_rotation(q_xyzw):
    x, y, z, w = q_xyzw.T
    norm = np.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    R = np.empty((len(x), 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - z * w)
    R[:, 0, 2] = 2 * (x * z + y * w)
    R[:, 1, 0] = 2 * (x * y + z * w)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - x * w)
    R[:, 2, 0] = 2 * (x * z - y * w)
    R[:, 2, 1] = 2 * (y * z + x * w)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    yaw = yaw_of_rotation(R)
    return yaw, R


def row_velocity(A, yaw, link, definition, filter_weight=DEFAULT_FILTER_WEIGHT):
    """Each row's CoM velocity (vx, vy, yaw rate) under `definition`, and where it is defined.

    Args:
        A: (n, 46) parsed rows. yaw: (n,) heading (rad). link: (n-1,) rows i, i+1 consecutive.
        definition: one of VELOCITY_DEFINITIONS. filter_weight: w of `filtered`.
    Returns:
        ((n, 3) velocity; sample and window in the base frame, odometry in the heading frame
        at the row), (n,) bool: defined (window and odometry need the previous row; filtered is
        the estimate itself at a session's first row).
    """
    n = len(A)
    estimate = A[:, [19, 20, 22]]
    if definition == "sample":
        return estimate, np.isfinite(estimate).all(axis=1)
    if definition == "filtered":
        # f(t) = w s(t) + (1 - w) f(t-1) within a session, f = s at its first row. Since
        # s(t) = (f(t) - (1 - w) f(t-1)) / w, the inputs f(t), f(t-1) still hold the newest
        # estimate that the one-step models need.
        f = estimate.copy()
        for i in range(1, n):
            if link[i - 1]:
                f[i] = filter_weight * estimate[i] + (1.0 - filter_weight) * f[i - 1]
        return f, np.isfinite(f).all(axis=1)
    velocity = np.full((n, 3), np.nan)
    defined = np.concatenate([[False], link])
    if n < 2:
        return velocity, defined
    if definition == "window":
        velocity[1:] = 0.5 * (estimate[1:] + estimate[:-1])
    elif definition == "odometry":
        dt = A[1:, 0] - A[:-1, 0]
        dp_W = A[1:, 16:18] - A[:-1, 16:18]
        c, s = np.cos(yaw[1:]), np.sin(yaw[1:])
        with np.errstate(invalid="ignore", divide="ignore"):
            velocity[1:, 0] = (c * dp_W[:, 0] + s * dp_W[:, 1]) / dt
            velocity[1:, 1] = (-s * dp_W[:, 0] + c * dp_W[:, 1]) / dt
            velocity[1:, 2] = wrap_angle(yaw[1:] - yaw[:-1]) / dt
    else:
        raise UsageError(f"unknown velocity definition {definition!r}; known: {', '.join(VELOCITY_DEFINITIONS)}")
    velocity[~defined] = np.nan
    return velocity, defined


def import_lines(lines, name, turn_threshold_rad=DEFAULT_TURN_THRESHOLD_RAD, velocity=DEFAULT_VELOCITY,
                 turn_rule=DEFAULT_TURN_RULE, filter_weight=DEFAULT_FILTER_WEIGHT):
    """Imports the lines of one log file.

    Args:
        velocity: what v_com is (VELOCITY_DEFINITIONS). turn_rule: TURN_RULES.
        filter_weight: w of the `filtered` velocity, in (0, 1].
    Returns:
        (samples column dict, dropped: reason -> count, kept count).
    """
    if velocity not in VELOCITY_DEFINITIONS:
        raise UsageError(f"unknown velocity definition {velocity!r}; known: {', '.join(VELOCITY_DEFINITIONS)}")
    if turn_rule not in TURN_RULES:
        raise UsageError(f"unknown turn rule {turn_rule!r}; known: {', '.join(TURN_RULES)}")
    if not 0.0 < filter_weight <= 1.0:
        raise UsageError(f"the filter weight must be in (0, 1], got {filter_weight}")
    parsed = [parse_line(line) for line in lines]
    n = len(parsed)
    ok = np.array([p is not None for p in parsed], dtype=bool)
    A = np.full((n, 46), np.nan)
    flags = np.zeros((n, 2), dtype=bool)
    for i, p in enumerate(parsed):
        if p is not None:
            A[i] = p[0]
            flags[i] = p[1]
    t = A[:, 0]
    # link[i]: rows i and i+1 are consecutive touchdowns of one session.
    link = np.zeros(max(n - 1, 0), dtype=bool)
    if n > 1:
        dt = t[1:] - t[:-1]
        link = ok[:-1] & ok[1:] & (dt > 0) & (dt <= SESSION_GAP_S)
    # chain[i]: how many consecutive rows of one session precede row i
    chain = np.zeros(n, dtype=int)
    for k in range(1, n):
        chain[k] = chain[k - 1] + 1 if link[k - 1] else 0
    lookback = VELOCITY_LOOKBACK[velocity] + 1           # v_com(t-1) reads rows t-1-k .. t-1
    has_prev = ok & (chain >= lookback)
    has_next = np.concatenate([link, [False]])
    yaw = np.full(n, np.nan)
    R_WB = np.full((n, 3, 3), np.nan)
    if ok.any():
        yaw[ok], R_WB[ok] = _yaw_and_rotation(A[ok, 39:43])
    no_flag = ok & ~flags.any(axis=1)
    # turn_step[i]: the step from row i to i+1 changes heading with no yaw command at row i
    turn_step = np.zeros(max(n - 1, 0), dtype=bool)
    if n > 1:
        dyaw = np.abs(wrap_angle(yaw[1:] - yaw[:-1]))
        turn_step = link & (np.abs(A[:-1, 3]) < ZERO_YAW_COMMAND_RADPS) & (dyaw > turn_threshold_rad)
    turn_labelled = np.concatenate([turn_step, [False]])  # the labelled step t -> t+1
    turn = turn_labelled.copy()
    if turn_rule == "span":
        # and every step between the rows the sample reads, t-lookback .. t
        for k in range(1, min(lookback, n) + 1):
            turn[k:] |= turn_labelled[:-k]
    no_flag_next = np.concatenate([no_flag[1:], [False]])

    reason = np.full(n, "", dtype=object)
    checks = (("malformed_line", ~ok), ("session_start", ~has_prev), ("session_break", ~has_next),
              ("swing_flags_both_false", no_flag | no_flag_next),
              ("turn_on_the_spot", turn))
    for label, bad in checks:
        reason[(reason == "") & bad] = label
    keep = np.flatnonzero(reason == "")
    dropped = {label: int(np.sum(reason == label)) for label in REASONS}

    # sessions: a new one starts at every row without a link to the previous one
    session = np.cumsum(ok & ~np.concatenate([[False], link])) - 1
    stem = os.path.splitext(os.path.basename(name))[0]
    i, prev, nxt = keep, keep - 1, keep + 1
    p_W = A[:, 16:18]
    c, s = np.cos(yaw[i]), np.sin(yaw[i])
    R_yaw_T = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)      # heading frame at t, (k,2,2)
    dp_W = p_W[nxt] - p_W[i]
    com_d = np.concatenate([np.einsum("kij,kj->ki", R_yaw_T, dp_W),
                            wrap_angle(yaw[nxt] - yaw[i])[:, None]], axis=1)
    feet_B = A[:, 4:16].reshape(n, 4, 3)
    feet_W = p_W[:, None, :] + np.einsum("nij,nfj->nfi", R_WB, feet_B)[:, :, :2]
    feet_d = np.einsum("kij,kfj->kfi", R_yaw_T, feet_W[nxt] - feet_W[i])
    v_com, _ = row_velocity(A, yaw, link, velocity, filter_weight)
    samples = make_samples(
        run_id=np.array([f"{stem}/s{k:03d}" for k in session[i]], dtype=str),
        time_s=t[i], dt_s=t[nxt] - t[i],
        swing_diagonal=np.where(flags[nxt, 0], 0, 1),
        v_com_B=v_com[i], v_com_prev_B=v_com[prev],
        v_ref=A[i, 1:4], v_ref_prev=A[prev, 1:4],
        feet_rel_B=feet_B[i, :, :2], com_displacement_B=com_d,
        feet_displacement_B=feet_d, v_com_next_B=v_com[nxt])
    return samples, dropped, int(len(keep))


def import_files(paths, options):
    turn_threshold_rad = getattr(options, "turn_threshold_rad", DEFAULT_TURN_THRESHOLD_RAD)
    velocity = getattr(options, "velocity", None) or DEFAULT_VELOCITY
    turn_rule = getattr(options, "turn_rule", None) or DEFAULT_TURN_RULE
    filter_weight = getattr(options, "filter_weight", None) or DEFAULT_FILTER_WEIGHT
    if not turn_threshold_rad > 0:
        raise UsageError(f"--turn-threshold-rad must be positive, got {turn_threshold_rad}")
    parts, files = [], []
    total = {label: 0 for label in REASONS}
    stems = set()
    for path in paths:
        if not os.path.isfile(path):
            raise UsageError(f"{path}: no such file")
        stem = os.path.splitext(os.path.basename(path))[0]
        if stem in stems:
            raise UsageError(f"{path}: two input files share the name {stem!r} (run ids would clash)")
        stems.add(stem)
        try:
            with open(path, errors="replace") as f:
                lines = [line for line in f if line.strip()]
        except OSError as e:
            raise UsageError(f"{path}: cannot read ({e.strerror})") from None
        samples, dropped, kept = import_lines(lines, path, turn_threshold_rad, velocity, turn_rule, filter_weight)
        parts.append(samples)
        for label, count in dropped.items():
            total[label] += count
        files.append({"name": os.path.basename(path), "sha256": sha256_file(path), "rows": len(lines),
                      "kept": kept, "dropped": dropped})
    samples = concatenate_samples(parts)
    kept = int(len(samples["time_s"]))
    meta = {
        "source": {"kind": "robot-log", "format": "aliengo-footsteps", "files": files},
        "controller": dict(CONTROLLER),
        "velocity_definition": velocity_definition_name(velocity, filter_weight),
        "import": {"turn_threshold_rad": turn_threshold_rad, "turn_rule": turn_rule,
                   "velocity": velocity, "session_gap_s": SESSION_GAP_S,
                   **({"filter_weight": filter_weight} if velocity == "filtered" else {}),
                   "kept": kept, "dropped": total},
        "notes": "base origin used as the CoM; only forward commands occur (vy and yaw-rate commands are 0)",
    }
    return ImportResult(samples=samples, kept=kept, dropped=total, meta=meta)
