"""Calibration of the controller surrogate to a robot's footstep dataset (`quadstep calibrate`).

Each parameter of the surrogate is fitted from its own statistic of the dataset, measured in
the same way on the robot's data (the target) and on data of the surrogate with a known
configuration (the baseline, by default the committed data/surrogate): the difference
between the two says how far to move the baseline's parameter. Statistics (plain numpy on a
FootstepDataset; forward commands only, as the robot's logs hold):

- step period: the median time between full-stance touchdowns; the swing takes the change
  (the full stance is kept);
- steady-state gain by speed: step-average speed (CoM displacement over the step's time)
  over the command, in steps whose command has been held for the STEADY_STEPS (4) steps
  before; a factor on the baseline's by speed (`forward_gain_speeds_mps`,
  `forward_gain_values`), refined by the simulations below (the surrogate's own speed under
  a lower reference depends on its other parameters by a few per cent);
- response lag and acceleration limit: the surrogate's command path (response.py) replayed
  on every command change, followed by a first-order lag of the trunk behind its reference,
  and its step-average speed compared with the measured one over the three steps after the
  change. The trunk's lag is fitted on the baseline, whose (tau, a_max) are known; then
  (tau, a_max) on the target, through that lag, on a grid;
- foot placement: where the four feet are at the touchdowns relative to the CoM, in the
  trunk frame: along x, their mean offset from the nominal footholds = c + T_ff v (v the
  command) and half the front feet's minus the rear feet's; across, the front and rear feet's
  |y| = w + w_v v. These set `foothold_offset_m`, `foothold_offset_per_speed_s`,
  `raibert_feedforward_s` and `stance_length_offset_m`. (All four feet, not only the pair
  that lands: on the real robot the stance pair trails by more than the odometry's step,
  3.5 cm more at 1 m/s, which a surrogate whose feet do not slip cannot reproduce; matching
  the mean shares that difference between the two pairs; `landing_weight` blends the
  landing pair's own x offset and slope into that target, 1 fitting them alone.) The
  surrogate's lateral sway couples into where its feet land (its Raibert feedback on the
  lateral velocity), so these are refined by a few short steady simulations (`iterations`): each moves the parameters by
  the remaining difference (half of it across, where the coupling doubles the effect), and
  the gain factors by the ratio of the robot's gain to the simulated one.

Reported, not fitted: the Raibert gain on the velocity error (the slope of the landing
offset on v_com - v_ref), the lateral sway (the lateral velocity and yaw rate at touchdown,
alternating with the diagonal) and the scatter of the velocity at touchdown. The swing height
does not show in a footstep dataset (it holds no foot heights).
"""

import dataclasses as dc
import math
import typing

import numpy as np

from quadstep import aliengo
from quadstep.interfaces import DIAGONAL_FEET

# A command component this close to 0 is zero; two commands this close are the same.
_ZERO = 1e-6
# Steady statistics need at least this many samples at a speed.
MIN_SAMPLES = 8
# Steady: the command held for this many footsteps before. After a change the robot's and
# the surrogate's step speed still overshoot by 5-10 % at the third step (the real logs'
# short holds would give the robot a steady gain of 0.80 at 0.1 m/s instead of 0.95).
STEADY_STEPS = 4
# Two samples are consecutive footsteps when the second starts where the first ends (s).
_CONTIGUOUS_S = 2e-3
# The response is compared over this many steps after a command change.
RESPONSE_STEPS = 3
TAU_GRID_S = tuple(np.round(np.arange(0.02, 0.401, 0.02), 3))
ACCELERATION_GRID = tuple(np.round(np.concatenate([np.arange(0.5, 3.0, 0.25),
                                                   np.arange(3.0, 8.01, 0.5)]), 3))
TRUNK_LAG_GRID_S = tuple(np.round(np.arange(0.0, 0.201, 0.01), 3))
# The refining and verification runs' speeds (m/s) and hold (s).
VERIFY_SPEEDS = (0.1, 0.3, 0.6, 1.0)
VERIFY_HOLD_S = 5.0
_FRONT = aliengo.FRONT_HIND > 0
_NOMINAL_B = aliengo.STAND_FEET_B[:, :2]


def forward_only(data) -> np.ndarray:
    """Samples whose commands (at t and t-1) have no lateral or yaw-rate component."""
    return ((np.abs(data.v_ref[:, 1:]) < _ZERO).all(axis=1)
            & (np.abs(data.v_ref_prev[:, 1:]) < _ZERO).all(axis=1))


def held_forward(data, steps: int = STEADY_STEPS) -> np.ndarray:
    """Forward-only samples whose command has been held for at least `steps` footsteps
    before this one (consecutive footsteps of the same run): steady trotting, not the
    response to a change."""
    order, follows = _order(data)
    fwd = forward_only(data)
    held = np.zeros(len(data), dtype=int)
    count = 0
    for i, k in enumerate(order):
        previous = order[i - 1] if i else -1
        same = (i > 0 and follows[i - 1] and fwd[k] and fwd[previous]
                and abs(data.v_ref[k, 0] - data.v_ref[previous, 0]) < _ZERO)
        count = count + 1 if same else 0
        held[k] = count
    return fwd & (held >= steps)


def step_speed(data) -> np.ndarray:
    """Each step's mean forward speed: CoM displacement over the step's time (m/s)."""
    return data.com_displacement_B[:, 0] / data.dt_s


def step_period_s(data) -> float:
    """The median time between two full-stance touchdowns in forward trotting (s)."""
    mask = forward_only(data)
    return float(np.median(data.dt_s[mask])) if mask.any() else float("nan")


def _speeds(data, mask):
    """The commanded forward speeds (rounded to 1 mm/s) with at least MIN_SAMPLES samples."""
    speeds = np.round(data.v_ref[:, 0], 3)
    values, counts = np.unique(speeds[mask], return_counts=True)
    return [(float(v), speeds) for v, c in zip(values, counts) if c >= MIN_SAMPLES]


def steady_gain_by_speed(data) -> typing.Dict[float, dict]:
    """{speed: {"gain", "n"}}: step-average speed over the command, per speed > 0, in steady
    steps (`held_forward`)."""
    mask = held_forward(data)
    out = {}
    for v, speeds in _speeds(data, mask):
        if v <= 0.05:
            continue
        m = mask & (speeds == v)
        out[v] = {"gain": float(data.com_displacement_B[m, 0].sum() / data.dt_s[m].sum() / v),
                  "n": int(m.sum())}
    return out


def _order(data):
    """Sample indices sorted by run and time, and whether each is followed by the next
    footstep of the same run (its successor in that order)."""
    order = np.lexsort((data.time_s, data.run_id))
    run, t, dt = data.run_id[order], data.time_s[order], data.dt_s[order]
    follows = np.zeros(len(order), dtype=bool)
    follows[:-1] = ((run[1:] == run[:-1]) & (np.abs(t[1:] - (t[:-1] + dt[:-1])) < _CONTIGUOUS_S))
    return order, follows


@dc.dataclass
class CommandChanges:
    """Every forward command change with a steady step before it and RESPONSE_STEPS steps
    of the new command after it (m changes)."""
    speed_before: np.ndarray   # (m,) step-average speed of the step before the change
    command_before: np.ndarray  # (m,)
    command: np.ndarray         # (m,) the new command
    dt_s: np.ndarray            # (m, RESPONSE_STEPS) the steps' durations
    speed: np.ndarray           # (m, RESPONSE_STEPS) their step-average speeds

    def __len__(self):
        return len(self.command)


def command_changes(data) -> CommandChanges:
    order, follows = _order(data)
    fwd = forward_only(data)[order]
    vref = data.v_ref[order, 0]
    vprev = data.v_ref_prev[order, 0]
    speed = step_speed(data)[order]
    dt = data.dt_s[order]
    rows = []
    for k in range(1, len(order) - RESPONSE_STEPS + 1):
        if not (fwd[k] and abs(vref[k] - vprev[k]) > _ZERO and follows[k - 1]
                and fwd[k - 1] and abs(vref[k - 1] - vprev[k - 1]) < _ZERO):
            continue
        steps = range(k, k + RESPONSE_STEPS)
        if not all(follows[j] for j in steps[:-1]):
            continue
        if not all(fwd[j] and abs(vref[j] - vref[k]) < _ZERO for j in steps):
            continue
        rows.append((speed[k - 1], vprev[k], vref[k], dt[list(steps)], speed[list(steps)]))
    if not rows:
        empty = np.zeros(0)
        return CommandChanges(empty, empty, empty, np.zeros((0, RESPONSE_STEPS)),
                              np.zeros((0, RESPONSE_STEPS)))
    a, b, c, d, e = zip(*rows)
    return CommandChanges(np.array(a), np.array(b), np.array(c), np.array(d), np.array(e))


def gain_function(gains: typing.Dict[float, dict]):
    """g(v): the steady gains interpolated by speed (held beyond the ends; 1 with none)."""
    if not gains:
        return lambda v: np.ones_like(np.asarray(v, dtype=float))
    speeds = np.array(sorted(gains))
    values = np.array([gains[v]["gain"] for v in speeds])
    return lambda v: np.interp(np.abs(v), speeds, values)


def predicted_step_speeds(changes: CommandChanges, gain, tau_s: float, acceleration: float,
                          trunk_lag_s: float = 0.0, tick_s: float = 0.005) -> np.ndarray:
    """(m, RESPONSE_STEPS) step-average speeds after each change: the command path
    (response.py's lag and limit) from the steady reference gain(before) * before, followed
    by the trunk through a first-order lag of `trunk_lag_s` (0: the trunk is the reference)."""
    reference = gain(changes.command_before) * changes.command_before
    trunk = reference.copy()
    target = gain(changes.command) * changes.command
    alpha = 1.0 - math.exp(-tick_s / tau_s)
    beta = 1.0 - math.exp(-tick_s / trunk_lag_s) if trunk_lag_s > 0 else 1.0
    limit = acceleration * tick_s
    out = np.zeros(changes.dt_s.shape)
    for j in range(RESPONSE_STEPS):
        ticks = np.maximum(1, np.round(changes.dt_s[:, j] / tick_s).astype(int))
        total = np.zeros(len(changes))
        for i in range(int(ticks.max())):
            live = i < ticks
            reference = np.where(live, reference + np.clip(alpha * (target - reference),
                                                           -limit, limit), reference)
            trunk = np.where(live, trunk + beta * (reference - trunk), trunk)
            total += np.where(live, trunk, 0.0)
        out[:, j] = total / ticks
    return out


def _response_rmse(changes, gain, tau_s, acceleration, trunk_lag_s):
    e = predicted_step_speeds(changes, gain, tau_s, acceleration, trunk_lag_s) - changes.speed
    return float(np.sqrt(np.mean(e ** 2)))


def fit_response(data, gains=None, trunk_lag_s: float = 0.0) -> dict:
    """The (tau, a_max) of the grid whose replayed step speeds (with the trunk's lag
    `trunk_lag_s`) best match the dataset's, with the RMSE, the number of command changes
    and the mean fraction of the change covered at each step; None values with no change."""
    changes = command_changes(data)
    if len(changes) == 0:
        return {"time_constant_s": None, "acceleration_limit": None, "rmse_mps": None,
                "changes": 0, "trunk_lag_s": trunk_lag_s}
    gain = gain_function(steady_gain_by_speed(data) if gains is None else gains)
    best = min((_response_rmse(changes, gain, tau, a, trunk_lag_s), float(tau), float(a))
               for tau in TAU_GRID_S for a in ACCELERATION_GRID)
    # The mean fraction of the change covered at each step (as response_model_real.md).
    size = gain(changes.command) * changes.command - changes.speed_before
    big = np.abs(size) > 0.15
    fractions = ((changes.speed[big] - changes.speed_before[big, None]) / size[big, None]).mean(0)
    return {"time_constant_s": best[1], "acceleration_limit": best[2], "rmse_mps": best[0],
            "changes": int(len(changes)), "trunk_lag_s": trunk_lag_s,
            "fraction_of_change_by_step": fractions.tolist()}


def fit_trunk_lag(data, tau_s: float, acceleration: float, gains=None) -> typing.Optional[float]:
    """The trunk's lag behind the reference (s, on TRUNK_LAG_GRID_S) that best explains a
    surrogate dataset whose command path (tau, a_max) is known; None with no change."""
    changes = command_changes(data)
    if len(changes) == 0:
        return None
    gain = gain_function(steady_gain_by_speed(data) if gains is None else gains)
    return min((_response_rmse(changes, gain, tau_s, acceleration, lag), float(lag))
               for lag in TRUNK_LAG_GRID_S)[1]


def _landed(data):
    """Per sample: the feet (2,) of the diagonal that touched down at t, their positions
    (2, 2) relative to the CoM (trunk frame) and whether each is a front foot."""
    n = len(data)
    pair = np.array(DIAGONAL_FEET)[1 - data.swing_diagonal]   # diagonals alternate
    feet = data.feet_rel_B.reshape(n, 4, 2)[np.arange(n)[:, None], pair]
    return pair, feet


def _line(x, y):
    """Least-squares intercept and slope of y on x (NaN with fewer than 2 distinct x)."""
    if len(x) < 2 or np.ptp(x) < 1e-6:
        return float(np.mean(y)) if len(y) else float("nan"), float("nan")
    slope, intercept = np.polyfit(x, y, 1)
    return float(intercept), float(slope)


def foot_placement(data, speeds=None) -> dict:
    """Where the feet are at the touchdowns, relative to the CoM in the trunk frame, in
    steady forward trotting (`held_forward`).

    Per commanded speed v (those of `speeds` only, when given; each with equal weight), then
    a line through those means:
    - x: the mean of the four feet's offsets from their nominal footholds = c + T_ff v (the
      landing pair leads, the stance pair trails; their mean is where the surrogate's
      footholds put the support under the CoM); half the front feet's mean offset minus the
      rear feet's: the stance length's offset;
    - front and rear feet's |y| = w + w_v v;
    - the landing pair's x offset alone (reported);
    and the Raibert gain: the landing pair's offset's slope on v_com - command, over all
    forward steps.
    """
    n = len(data)
    v = data.v_ref_prev[:, 0]   # the command of the swing that ended at t
    held = held_forward(data)
    feet = data.feet_rel_B.reshape(n, 4, 2)
    x_offset = feet[..., 0] - _NOMINAL_B[None, :, 0]
    pair, landed = _landed(data)
    landing_offset = landed[..., 0] - _NOMINAL_B[pair][..., 0]
    rounded = np.round(v, 3)
    bins = [b for b in np.unique(rounded[held]) if (held & (rounded == b)).sum() >= MIN_SAMPLES]
    if speeds is not None:
        bins = [b for b in bins if any(abs(b - s) < 1e-3 for s in speeds)]
    per_speed = {"x": [], "length": [], "front": [], "rear": [], "landing": []}
    for b in bins:
        m = held & (rounded == b)
        per_speed["x"].append(x_offset[m].mean())
        per_speed["length"].append(0.5 * (x_offset[m][:, _FRONT].mean()
                                          - x_offset[m][:, ~_FRONT].mean()))
        per_speed["front"].append(np.abs(feet[m][:, _FRONT, 1]).mean())
        per_speed["rear"].append(np.abs(feet[m][:, ~_FRONT, 1]).mean())
        per_speed["landing"].append(landing_offset[m].mean())
    bins = np.array(bins, dtype=float)
    out = {"speeds_mps": bins.tolist()}
    out["x_offset_m"], out["feedforward_s"] = _line(bins, np.array(per_speed["x"]))
    out["stance_length_m"] = float(np.mean(per_speed["length"])) if len(bins) else float("nan")
    for name in ("front", "rear"):
        out[f"{name}_width_m"], out[f"{name}_width_per_speed_s"] = _line(
            bins, np.array(per_speed[name]))
    out["landing_x_offset_m"], out["landing_x_per_speed_s"] = _line(
        bins, np.array(per_speed["landing"]))
    fwd = forward_only(data)
    if fwd.sum() > 10:
        error = data.v_com_B[fwd, 0] - v[fwd]
        X = np.stack([np.ones(fwd.sum()), v[fwd], error], axis=1)
        coef = np.linalg.lstsq(X, landing_offset[fwd].mean(axis=1), rcond=None)[0]
        out["raibert_gain_s"] = float(coef[2])
    else:
        out["raibert_gain_s"] = float("nan")
    out["n"] = int(held.sum())
    return out


def sway(data) -> typing.Dict[float, dict]:
    """{speed: ...} in steady forward trotting: the lateral velocity and yaw rate at the
    touchdowns, as half the difference of their means between the two diagonals (the
    alternation) and their scatter; the scatter of the forward velocity at touchdown
    (steady steps, `held_forward`)."""
    mask = held_forward(data)
    out = {}
    for v, speeds in _speeds(data, mask):
        m = mask & (speeds == v)
        d0, d1 = m & (data.swing_diagonal == 0), m & (data.swing_diagonal == 1)
        if d0.sum() < 2 or d1.sum() < 2:
            continue
        half = lambda a: 0.5 * float(a[d0].mean() - a[d1].mean())  # noqa: E731
        out[v] = {"vy_alternation_mps": half(data.v_com_B[:, 1]),
                  "yaw_rate_alternation_radps": half(data.v_com_B[:, 2]),
                  "dy_alternation_m": half(data.com_displacement_B[:, 1]),
                  "vy_std_mps": float(data.v_com_B[m, 1].std()),
                  "vx_touchdown_std_mps": float(data.v_com_B[m, 0].std()),
                  "n": int(m.sum())}
    return out


def statistics(data, response=True) -> dict:
    """Every statistic of a dataset that the calibration reads or reports (JSON-able)."""
    gains = steady_gain_by_speed(data)
    out = {"n": int(len(data)), "n_forward": int(forward_only(data).sum()),
           "step_period_s": step_period_s(data),
           "gain_by_speed": {f"{v:g}": g for v, g in gains.items()},
           "foot_placement": foot_placement(data),
           "sway": {f"{v:g}": s for v, s in sway(data).items()}}
    if response:
        out["response"] = fit_response(data, gains)
    return out


def _gain_table(config, target_gains, baseline_gains):
    """(speeds, values): the baseline's factor times target / baseline gain at every target
    speed (the baseline's gain interpolated where it has no such speed)."""
    base = gain_function(baseline_gains)
    if config.forward_gain_speeds_mps:
        base_factor = lambda v: np.interp(v, config.forward_gain_speeds_mps,  # noqa: E731
                                          config.forward_gain_values)
    else:
        base_factor = lambda v: 1.0  # noqa: E731
    speeds = sorted(target_gains)
    values = [float(base_factor(v) * target_gains[v]["gain"] / float(base(v))) for v in speeds]
    return [float(v) for v in speeds], [round(v, 4) for v in values]


def SimulateSteady(config, speeds=VERIFY_SPEEDS, hold_s=VERIFY_HOLD_S, seed=0):
    """A dataset (FootstepDataset) of steady forward trotting with `config` on open ground:
    one run per speed, from standing (the statistics leave out the first STEADY_STEPS)."""
    from quadstep.evaluation.collect import Episode, RunEpisode
    from quadstep.motion_models.dataset import FootstepDataset, concatenate_samples
    from quadstep.scenario import Scenario
    scenario = Scenario(controller=config)
    parts = []
    for i, v in enumerate(speeds):
        episode = Episode(f"calibration_{v:g}", "steady", np.array([[v, 0.0, 0.0]]),
                          np.array([hold_s]), seed=seed + i)
        parts.append(RunEpisode(episode, scenario)[0])
    return FootstepDataset(concatenate_samples(parts), {})


# The foot-placement parameters refined by simulation: (statistic, its parameter, the share
# of the remaining difference each iteration moves it by).
_PLACEMENT = (("x_offset_m", ("foothold_offset_m", 0), 1.0),
              ("stance_length_m", ("stance_length_offset_m", None), 1.0),
              ("feedforward_s", ("raibert_feedforward_s", None), 1.0),
              ("front_width_m", ("foothold_offset_m", 1), 0.5),
              ("front_width_per_speed_s", ("foothold_offset_per_speed_s", 1), 0.5),
              ("rear_width_m", ("foothold_offset_m", 2), 0.5),
              ("rear_width_per_speed_s", ("foothold_offset_per_speed_s", 2), 0.5))


def _move_gain(config, target_gains, measured_gains):
    """A copy of `config` whose forward gain factors are multiplied by target / measured
    gain, interpolated between the measured speeds (held beyond them)."""
    speeds = sorted(v for v in measured_gains if v > 0.05)
    if not speeds or not config.forward_gain_speeds_mps:
        return config
    target = gain_function(target_gains)
    correction = [float(target(v)) / measured_gains[v]["gain"] for v in speeds]
    values = [round(float(value * np.interp(v, speeds, correction)), 4) for v, value in
              zip(config.forward_gain_speeds_mps, config.forward_gain_values)]
    return dc.replace(config, forward_gain_values=values)


def _stance_duration_s(config) -> float:
    return config.swing_duration_s + 2 * config.full_stance_duration_s


# The x statistics of the four feet and the landing pair's own, which `landing_weight` blends.
_LANDING_STATISTIC = {"x_offset_m": "landing_x_offset_m",
                      "feedforward_s": "landing_x_per_speed_s"}


def _difference(stat, target, measured, landing_weight):
    """target - measured of a statistic; along x, the four feet's and the landing pair's
    differences blended by `landing_weight` (0: the four feet's alone)."""
    delta = target[stat] - measured[stat]
    landing = _LANDING_STATISTIC.get(stat)
    if landing is None or landing_weight == 0.0:
        return delta
    return ((1.0 - landing_weight) * delta
            + landing_weight * (target[landing] - measured[landing]))


def _move_placement(config, target, measured, share_scale=1.0, landing_weight=0.0):
    """A copy of `config` with each foot-placement parameter moved by its share of
    (target - measured) (along x: blended with the landing pair's by `landing_weight`)."""
    offset = list(config.foothold_offset_m)
    per_speed = list(config.foothold_offset_per_speed_s)
    feedforward = (config.raibert_feedforward_s if config.raibert_feedforward_s is not None
                   else 0.5 * _stance_duration_s(config))
    length = config.stance_length_offset_m
    for stat, (field, index), share in _PLACEMENT:
        delta = _difference(stat, target, measured, landing_weight)
        if not math.isfinite(delta):
            continue
        delta *= share * share_scale
        if field == "raibert_feedforward_s":
            feedforward = min(max(feedforward + delta, 0.0), 2.0)
        elif field == "stance_length_offset_m":
            length = float(np.clip(length + delta, -0.1, 0.1))
        elif field == "foothold_offset_m":
            offset[index] = float(np.clip(offset[index] + delta, -0.2, 0.2))
        else:
            per_speed[index] = float(np.clip(per_speed[index] + delta, -0.5, 0.5))
    return dc.replace(config, foothold_offset_m=[round(v, 4) for v in offset],
                      foothold_offset_per_speed_s=[round(v, 4) for v in per_speed],
                      raibert_feedforward_s=round(float(feedforward), 4),
                      stance_length_offset_m=round(length, 4))


def Calibrate(target, baseline, baseline_config, iterations: int = 3,
              simulate=SimulateSteady, speeds=VERIFY_SPEEDS, progress=None,
              landing_weight: float = 0.0):
    """The calibrated ControllerConfig and the report (a JSON-able dict).

    Args:
        target: the robot's FootstepDataset.
        baseline: a FootstepDataset of the surrogate running `baseline_config`.
        baseline_config: the ControllerConfig that produced `baseline` (the starting point;
            every parameter the calibration does not fit stays as it is there).
        iterations: short steady simulations refining the foot placement, then one more
            that verifies the result (0: none, the direct fit alone).
        simulate: simulate(config, speeds) -> FootstepDataset of steady trotting.
        speeds: the forward speeds (m/s) of those simulations.
        progress: progress(text) for each step, or None.
        landing_weight: the share of the landing pair in the x statistics that set
            `foothold_offset_m[0]` and `raibert_feedforward_s` (0: the four feet's mean
            alone; 1: the landing pair's alone).
    """
    if not 0.0 <= landing_weight <= 1.0:
        raise ValueError(f"landing_weight must be in [0, 1], got {landing_weight}")
    say = progress or (lambda text: None)
    target_stats = statistics(target)
    base_stats = statistics(baseline)
    config = dc.replace(baseline_config)
    notes = []
    # Step period: the swing takes the difference.
    delta_t = target_stats["step_period_s"] - base_stats["step_period_s"]
    if math.isfinite(delta_t):
        config.swing_duration_s = round(max(4 * config.control_period_s,
                                            config.swing_duration_s + delta_t), 4)
    # Steady-state gain by speed.
    target_gains = steady_gain_by_speed(target)
    if target_gains:
        config.forward_gain_speeds_mps, config.forward_gain_values = _gain_table(
            baseline_config, target_gains, steady_gain_by_speed(baseline))
    else:
        notes.append("no steady forward command with enough samples: gain not fitted")
    # Response: the surrogate's trunk lag from the baseline (whose command path is known),
    # then the robot's command path through that lag.
    trunk_lag = fit_trunk_lag(baseline, baseline_config.response_time_constant_s,
                              baseline_config.response_acceleration_limit[0])
    response = None
    if trunk_lag is not None and target_stats["response"]["changes"]:
        response = fit_response(target, trunk_lag_s=trunk_lag)
        config.response_time_constant_s = response["time_constant_s"]
        accel = list(config.response_acceleration_limit)
        accel[0] = response["acceleration_limit"]
        config.response_acceleration_limit = accel
    else:
        notes.append("no command change with three steps after it: response not fitted")
    # Foot placement: first the difference to the baseline data, then the simulations.
    base_config_for_placement = dc.replace(
        baseline_config, raibert_feedforward_s=(
            baseline_config.raibert_feedforward_s if baseline_config.raibert_feedforward_s
            is not None else 0.5 * _stance_duration_s(baseline_config)))
    # (At the simulations' speeds only, so that both sides weigh the same speeds.)
    target_placement = foot_placement(target, speeds if iterations else None)
    placed = _move_placement(base_config_for_placement, target_placement,
                             foot_placement(baseline, speeds if iterations else None),
                             landing_weight=landing_weight)
    config.foothold_offset_m = placed.foothold_offset_m
    config.foothold_offset_per_speed_s = placed.foothold_offset_per_speed_s
    config.raibert_feedforward_s = placed.raibert_feedforward_s
    config.stance_length_offset_m = placed.stance_length_offset_m
    history = []
    verification = None
    for i in range(iterations + (1 if iterations else 0)):
        last = i == iterations
        say(("verification" if last else f"iteration {i + 1} of {iterations}")
            + f": steady runs at {', '.join(f'{v:g}' for v in speeds)} m/s")
        simulated = simulate(config, speeds)
        measured = foot_placement(simulated)
        measured_gains = steady_gain_by_speed(simulated)
        history.append({"config": _placement_fields(config), "measured": measured,
                        "gain_by_speed": {f"{v:g}": g["gain"] for v, g in measured_gains.items()}})
        if last:
            verification = statistics(simulated, response=False)
        else:
            config = _move_placement(config, target_placement, measured,
                                     landing_weight=landing_weight)
            config = _move_gain(config, target_gains, measured_gains)
    report = {
        "target": {"n": len(target)}, "baseline": {"n": len(baseline)},
        "parameters": {"before": _fitted_fields(baseline_config), "after": _fitted_fields(config)},
        "target_foot_placement_at_the_runs_speeds": target_placement,
        "statistics": {"target": target_stats, "baseline": base_stats},
        "response": {"baseline_trunk_lag_s": trunk_lag, "target_fit": response},
        "iterations": history, "verification": verification, "notes": notes,
        "not_fitted": {
            "raibert_gain_s": "reported (foot_placement.raibert_gain_s), kept at the baseline's",
            "lateral_sway": "reported (sway); it follows from the foot placement",
            "swing_clearance_m": "a footstep dataset holds no foot heights"},
    }
    return config, report


FITTED_FIELDS = ("swing_duration_s", "full_stance_duration_s", "response_time_constant_s",
                 "response_acceleration_limit", "command_gain", "forward_gain_speeds_mps",
                 "forward_gain_values", "raibert_gain_s", "raibert_feedforward_s",
                 "foothold_offset_m", "foothold_offset_per_speed_s", "stance_length_offset_m",
                 "swing_clearance_m")


def _fitted_fields(config) -> dict:
    return {name: getattr(config, name) for name in FITTED_FIELDS}


def _placement_fields(config) -> dict:
    return {name: getattr(config, name) for name in
            ("raibert_feedforward_s", "foothold_offset_m", "foothold_offset_per_speed_s",
             "stance_length_offset_m", "forward_gain_values")}
