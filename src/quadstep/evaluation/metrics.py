"""The metrics of a closed-loop run, as the contract defines them (plain numpy).

- fell: the trunk lower than 0.15 m above the terrain under it, or roll or pitch
  beyond 45 degrees;
- unsafe footholds: touchdowns inside a gap or on a ground-truth unsafe cell
  (`Terrain3D.is_unsafe_foothold`);
- model MAE: each model's one-step prediction against what happened;
- planning-time statistics and the Table II summary of several runs.
"""

import numpy as np

from quadstep.motion_models import dataset as ds
from quadstep.terrain import PIT_TOP_Z, Terrain3D

FALL_TRUNK_CLEARANCE_M = 0.15
FALL_TILT_RAD = np.radians(45.0)


def roll_pitch_of(R_WB: np.ndarray):
    """Roll and pitch (rad) of a rotation matrix, in the roll-pitch-yaw convention."""
    R = np.asarray(R_WB, dtype=float)
    pitch = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
    roll = np.arctan2(R[2, 1], R[2, 2])
    return float(roll), float(pitch)


def fall_reason(p_trunk_W, R_WB, terrain: Terrain3D):
    """Why the robot counts as fallen, or None when it has not fallen."""
    roll, pitch = roll_pitch_of(R_WB)
    if abs(roll) > FALL_TILT_RAD or abs(pitch) > FALL_TILT_RAD:
        return f"trunk tilted (roll {np.degrees(roll):.0f} deg, pitch {np.degrees(pitch):.0f} deg)"
    if float(p_trunk_W[2]) - terrain.top_z >= FALL_TRUNK_CLEARANCE_M:
        return None  # higher above every box than a fall allows: no height look-up needed
    ground = float(terrain.height_at(p_trunk_W[0], p_trunk_W[1]))
    if not np.isfinite(ground):
        # Beyond the walkway there is no ground: the robot walked off it once its trunk
        # drops below where the pit floor would be.
        ground = PIT_TOP_Z
    clearance = float(p_trunk_W[2]) - ground
    if clearance < FALL_TRUNK_CLEARANCE_M:
        return f"trunk {clearance:.3f} m above the terrain (under {FALL_TRUNK_CLEARANCE_M} m)"
    return None


def count_unsafe_footholds(footholds_W, terrain: Terrain3D) -> int:
    """How many touchdown points (n, 2+) are ground-truth unsafe."""
    footholds_W = np.asarray(footholds_W, dtype=float)
    if footholds_W.size == 0:
        return 0
    footholds_W = footholds_W.reshape(-1, footholds_W.shape[-1])
    return int(np.sum(terrain.is_unsafe_foothold(footholds_W[:, 0], footholds_W[:, 1])))


def progress_over_last(times_s, p_com_W, goal_W, window_s: float):
    """(final distance to the goal, how much nearer the CoM came over the last `window_s`)
    in m, from a run's sampled planar CoM positions (k, 2+) at times (k,); the window is
    the whole run when the run is shorter."""
    times_s = np.asarray(times_s, dtype=float)
    p = np.asarray(p_com_W, dtype=float).reshape(len(times_s), -1)[:, :2]
    if len(times_s) == 0:
        return float("nan"), float("nan")
    distance = np.linalg.norm(p - np.asarray(goal_W, dtype=float)[:2], axis=1)
    first = int(np.searchsorted(times_s, times_s[-1] - window_s - 1e-9))
    return float(distance[-1]), float(distance[min(first, len(distance) - 1)] - distance[-1])


def planning_time_stats(times_ms) -> dict:
    """{"median", "p95", "max"} of planning times in ms (zeros when there were none)."""
    times_ms = np.asarray(times_ms, dtype=float)
    if times_ms.size == 0:
        return {"median": 0.0, "p95": 0.0, "max": 0.0}
    return {"median": float(np.median(times_ms)), "p95": float(np.percentile(times_ms, 95)),
            "max": float(np.max(times_ms))}


def expansion_stats(expansions) -> dict:
    """{"median", "p99", "max"} of the nodes each search expanded (zeros when there were
    none)."""
    expansions = np.asarray(expansions, dtype=float)
    if expansions.size == 0:
        return {"median": 0.0, "p99": 0.0, "max": 0}
    return {"median": float(np.median(expansions)), "p99": float(np.percentile(expansions, 99)),
            "max": int(np.max(expansions))}


def model_mae(models, samples) -> dict:
    """Mean absolute one-step error of a model set on samples (a dataset column dict).

    Returns {"cdm_m", "fdm_m", "cvm_mps"}: CDM over the planar CoM displacement (x, y),
    FDM over the swinging feet's displacement (x, y), CVM over the planar velocity (vx, vy);
    NaN when there are no samples.
    """
    n = len(samples["time_s"])
    if models is None or n == 0:
        return {"cdm_m": float("nan"), "fdm_m": float("nan"), "cvm_mps": float("nan")}

    def columns(names):
        return np.stack([np.asarray(samples[c], dtype=float) for c in names], axis=1)

    prediction = models.predict(columns(ds.V_COM), columns(ds.V_COM_PREV), columns(ds.V_REF),
                                columns(ds.V_REF_PREV), columns(ds.FEET_REL),
                                swing_diagonal=np.asarray(samples["swing_diagonal"]))
    cdm = np.abs(prediction.com_displacement_B[:, :2] - columns(ds.COM_DISPLACEMENT)[:, :2])
    fdm = np.abs(prediction.foot_displacement_B[:, :2] - columns(ds.SWING_FOOT_DISPLACEMENT))
    cvm = np.abs(prediction.com_velocity_B[:, :2] - columns(ds.V_COM_NEXT)[:, :2])
    return {"cdm_m": float(np.mean(cdm)), "fdm_m": float(np.mean(fdm)),
            "cvm_mps": float(np.mean(cvm))}


def _mean_or_none(values):
    """The mean of the values that are not None (None when all are: the blind baseline)."""
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def summarise_runs(runs) -> list:
    """The contract's `evaluate` summary: one row per (scenario, horizon, planner)."""
    groups = {}
    for run in runs:
        groups.setdefault((run["scenario"], run["horizon"], run["planner"]), []).append(run)
    summary = []
    for (scenario, horizon, planner), group in groups.items():
        def mean_of(key):
            values = [g["model_mae"][key] for g in group if np.isfinite(g["model_mae"][key])]
            return float(np.mean(values)) if values else float("nan")
        summary.append({
            "scenario": scenario, "horizon": horizon, "planner": planner,
            "attempts": len(group),
            "success_rate": float(np.mean([g["success"] for g in group])),
            "planning_time_ms_median": float(np.median(
                [g["planning_time_ms"]["median"] for g in group])),
            "cumulative_cost_mean": _mean_or_none([g["cumulative_cost"] for g in group]),
            "model_mae": {key: mean_of(key) for key in ("cdm_m", "fdm_m", "cvm_mps")},
        })
    return summary
