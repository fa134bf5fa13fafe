"""A learned terrain correction of the motion models: how level changes bend a footstep.

The paper's models see no terrain: they predict a footstep from commands, velocities and
the feet's positions, as on flat ground. A blind controller does not walk over a step as
it walks on the flat: when a swing pair climbs a 6 cm step the surrogate's trunk covers
4-7 cm less than the flat-ground prediction (analysis/results/terrain_correction.md), and
those centimetres decide whether a rear foot lands on the step or on its edge.

The correction adds, to the 8 predicted values (CDM dx, dy, dyaw; FDM dx, dy; CVM vx, vy,
yaw rate, base frame), a linear function of the level changes that the planner can read
from the elevation map before the footstep:

    base = (up_front, down_front, up_rear, down_rear, stance_tilt) / HEIGHT_SCALE_M
        up/down: the positive / negative part of (height at the swing foot's predicted
        foothold - height where it lifted off), for the swing pair's front and rear foot;
        stance_tilt: the stance pair's front foot height minus its rear foot's;
    features = [base, base * vx_cmd, side * base, side * base * vx_cmd]  (20)

with side = +1 when the left front foot swings (FL+RR), -1 otherwise, so the lateral
response can mirror between the diagonals. There is no intercept: on level ground every
feature is 0 and the correction is exactly zero, so the flat-ground models are untouched.
A height that is unknown (NaN), or a level change beyond +-MAX_LEVEL_CHANGE_M, counts as no
level change.

It is fitted (ridge regression) on the residuals of the flat-ground models along
closed-loop walks over random step terrains (analysis/terrain_correction.py), and stored
as ``terrain.json`` beside the model set's cdm/fdm/cvm.json.
"""

import dataclasses as dc
import os

import numpy as np

from quadstep.errors import UsageError
from quadstep.motion_models.dataset import DIAGONAL_FEET, FootstepDataset
from quadstep.motion_models.touchdowns import samples_from_touchdowns

TERRAIN_FILE = "terrain.json"
HEIGHT_SCALE_M = 0.05
# A level change bigger than this (into a gap of the ground-truth map, whose bottom is far
# below) is no footstep the robot takes, only one that the costmap rejects: it counts as
# none, so that the correction cannot move such a foothold out of the gap.
MAX_LEVEL_CHANGE_M = 0.12
BASE_FEATURES = ("up_front", "down_front", "up_rear", "down_rear", "stance_tilt")
FEATURE_NAMES = tuple(
    [n for n in BASE_FEATURES] + [f"{n}*vx_cmd" for n in BASE_FEATURES]
    + [f"side*{n}" for n in BASE_FEATURES] + [f"side*{n}*vx_cmd" for n in BASE_FEATURES])
OUTPUTS = ("cdm_dx", "cdm_dy", "cdm_dyaw", "fdm_dx", "fdm_dy", "cvm_vx", "cvm_vy", "cvm_wz")


def base_features(dh, tilt):
    """(n, 5) base features (module docstring) from the swing pair's level changes dh (n, 2)
    (front, rear) and the stance pair's tilt (n,) or a scalar; NaN or beyond
    +-MAX_LEVEL_CHANGE_M counts as 0."""
    dh = np.asarray(dh, float).reshape(-1, 2)
    dh = np.where(np.abs(dh) <= MAX_LEVEL_CHANGE_M, dh, 0.0)    # also NaN -> 0
    tilt = np.broadcast_to(np.asarray(tilt, float), (len(dh),))
    tilt = np.where(np.abs(tilt) <= MAX_LEVEL_CHANGE_M, tilt, 0.0)
    return np.stack([np.maximum(dh[:, 0], 0.0), np.minimum(dh[:, 0], 0.0),
                     np.maximum(dh[:, 1], 0.0), np.minimum(dh[:, 1], 0.0), tilt],
                    axis=1) / HEIGHT_SCALE_M


def terrain_features(h_swing_from, h_swing_to, h_stance, side, vx_command):
    """(n, 20) features (module docstring) from heights in metres.

    Args:
        h_swing_from: (n, 2) heights where the swing pair's front and rear foot lifted off.
        h_swing_to: (n, 2) heights at their predicted footholds.
        h_stance: (n, 2) heights of the stance pair's front and rear foot.
        side: (n,) +1 (FL+RR swings) or -1 (FR+RL).
        vx_command: (n,) the forward command of the footstep.
    """
    h_from = np.asarray(h_swing_from, float).reshape(-1, 2)
    h_stance = np.asarray(h_stance, float).reshape(-1, 2)
    base = base_features(np.asarray(h_swing_to, float).reshape(-1, 2) - h_from,
                         h_stance[:, 0] - h_stance[:, 1])
    vx = np.broadcast_to(np.asarray(vx_command, float), (len(base),))[:, None]
    side = np.broadcast_to(np.asarray(side, float), (len(base),))[:, None]
    with_speed = np.concatenate([base, base * vx], axis=1)
    return np.concatenate([with_speed, side * with_speed], axis=1)


@dc.dataclass
class TerrainCorrection:
    """The fitted map from terrain features (20) to corrections of the 8 predictions."""
    weights: np.ndarray                  # (20, 8)
    meta: dict = dc.field(default_factory=dict)

    def __post_init__(self):
        self.weights = np.array(self.weights, float).reshape(len(FEATURE_NAMES), len(OUTPUTS))
        self.weights.setflags(write=False)

    def correction(self, features) -> np.ndarray:
        """(n, 8) additions to (CDM, FDM, CVM) for features (n, 20)."""
        return np.asarray(features, float) @ self.weights

    def side_maps(self, side):
        """(W_level (5, 8), W_speed (5, 8)) for one swing diagonal's side (+1 or -1), so that
        correction = base @ W_level + (base * vx_cmd) @ W_speed, base being the 5 base
        features (the planner's fast form of `correction(terrain_features(...))`)."""
        w = self.weights.reshape(4, len(BASE_FEATURES), len(OUTPUTS))
        return w[0] + side * w[2], w[1] + side * w[3]

    def to_document(self) -> dict:
        return {"features": list(FEATURE_NAMES), "outputs": list(OUTPUTS),
                "height_scale_m": HEIGHT_SCALE_M, "weights": self.weights.tolist(),
                "meta": self.meta}

    def save(self, folder):
        """Writes ``terrain.json`` into a model-set folder (atomically)."""
        from quadstep.files import write_json_atomic
        path = os.path.join(folder, TERRAIN_FILE)
        write_json_atomic(path, self.to_document())
        return path

    @classmethod
    def load(cls, folder):
        """The folder's correction, or None when it has no ``terrain.json``."""
        from quadstep.files import read_json_if_present
        path = os.path.join(folder, TERRAIN_FILE)
        document = read_json_if_present(path)
        if document is None:
            return None
        if (document.get("features") != list(FEATURE_NAMES)
                or document.get("outputs") != list(OUTPUTS)
                or document.get("height_scale_m") != HEIGHT_SCALE_M):
            raise UsageError(f"{path}: its features, outputs or height scale are not this "
                             f"version's ({', '.join(FEATURE_NAMES[:5])}, ...)")
        weights = checked_weights(document, path, (len(FEATURE_NAMES), len(OUTPUTS)))
        return cls(weights, document.get("meta", {}))


def checked_weights(document, path, shape) -> np.ndarray:
    """A correction file's "weights" as a float array of `shape`; UsageError naming the file
    when they are missing, not numbers, of another shape or not finite."""
    try:
        weights = np.asarray(document.get("weights"), float)
    except (TypeError, ValueError):
        weights = np.zeros(0)
    if weights.shape != tuple(shape) or not np.isfinite(weights).all():
        raise UsageError(f"{path}: weights must be a finite {' x '.join(map(str, shape))} "
                         f"array, got shape {weights.shape}")
    return weights


def fit_terrain_correction(features, residuals, alpha: float = 1.0,
                           base_features=BASE_FEATURES) -> TerrainCorrection:
    """Ridge regression without intercept: residuals (n, 8) ~ features (n, 20) @ W.

    Args:
        base_features: the base features (and so their products with vx_cmd and side)
            that may act; the weights of the others are 0.

    The rows with all-zero features (level ground) carry no information about W and are
    kept only for the count in meta.
    """
    X = np.asarray(features, float)
    Y = np.asarray(residuals, float)
    if X.ndim != 2 or X.shape[1] != len(FEATURE_NAMES) or Y.shape != (len(X), len(OUTPUTS)):
        raise ValueError(f"features (n, {len(FEATURE_NAMES)}) and residuals (n, "
                         f"{len(OUTPUTS)}) expected, got {X.shape} and {Y.shape}")
    unknown = set(base_features) - set(BASE_FEATURES)
    if unknown:
        raise ValueError(f"unknown base features {sorted(unknown)}; known: {BASE_FEATURES}")
    active = np.tile([name in base_features for name in BASE_FEATURES], 4)
    Xa = X[:, active]
    W = np.zeros((X.shape[1], Y.shape[1]))
    W[active] = np.linalg.solve(Xa.T @ Xa + alpha * np.eye(Xa.shape[1]), Xa.T @ Y)
    terrain_rows = int(np.count_nonzero(np.any(Xa != 0.0, axis=1)))
    return TerrainCorrection(W, {"samples": int(len(X)), "terrain_samples": terrain_rows,
                                 "alpha": float(alpha),
                                 "base_features": [n for n in BASE_FEATURES
                                                   if n in base_features]})


def footstep_levels(records, height_at, models, run_id="run"):
    """A walk's footsteps with the models' residuals and the heights under them.

    Args:
        records: the walk's TouchdownRecords (motion_models.touchdowns).
        height_at: height_at(x (n,), y (n,)) -> (n,) terrain heights (the ground truth).
        models: the MotionModelSet whose predictions are scored.

    Returns:
        (data: the FootstepDataset of the footsteps, touchdowns: each footstep's record,
        residuals (n, 8) = measured - predicted, h_from (n, 2): heights where the swing
        pair's front and rear foot lifted off, h_to (n, 2): at their predicted footholds,
        h_stance (n, 2): under the stance pair's front and rear foot).
    """
    samples, _ = samples_from_touchdowns(records, run_id=run_id)
    data = FootstepDataset(samples, {})
    index = {float(r.time_s): k for k, r in enumerate(records)}
    touchdowns = [records[index[float(t)]] for t in data.time_s]
    n = len(data)
    h_from, h_to, h_stance = (np.zeros((n, 2)) for _ in range(3))
    if n == 0:
        return data, touchdowns, np.zeros((0, len(OUTPUTS))), h_from, h_to, h_stance
    predicted = models.predict_inputs(data.inputs, swing_diagonal=data.swing_diagonal)
    for row, record in enumerate(touchdowns):
        feet_W = record.feet_W[:, :2]
        swing = list(DIAGONAL_FEET[int(data.swing_diagonal[row])])
        stance = list(DIAGONAL_FEET[1 - int(data.swing_diagonal[row])])
        c, s = np.cos(record.yaw), np.sin(record.yaw)
        dx, dy = predicted[row, 3:5]
        target = feet_W[swing] + np.array([c * dx - s * dy, s * dx + c * dy])
        h_from[row] = height_at(feet_W[swing, 0], feet_W[swing, 1])
        h_to[row] = height_at(target[:, 0], target[:, 1])
        h_stance[row] = height_at(feet_W[stance, 0], feet_W[stance, 1])
    return data, touchdowns, data.outputs_B - predicted, h_from, h_to, h_stance


def terrain_samples(records, height_at, models, run_id="run"):
    """Features and flat-ground-model residuals of a walk's footsteps.

    Args:
        records: the walk's TouchdownRecords (motion_models.touchdowns).
        height_at: height_at(x (n,), y (n,)) -> (n,) terrain heights (the ground truth).
        models: the flat-ground MotionModelSet whose residuals are learned.

    Returns:
        (features (n, 20), residuals (n, 8) = measured - predicted, dh (n, 2): the swing
        pair's front and rear level changes at their predicted footholds).
    """
    data, _, residuals, h_from, h_to, h_stance = footstep_levels(records, height_at, models,
                                                                 run_id)
    if len(data) == 0:
        return np.zeros((0, len(FEATURE_NAMES))), residuals, np.zeros((0, 2))
    side = np.where(data.swing_diagonal == 0, 1.0, -1.0)
    features = terrain_features(h_from, h_to, h_stance, side, data.v_ref[:, 0])
    return features, residuals, h_to - h_from
