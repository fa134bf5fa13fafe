"""A learned attitude correction of the first predicted footstep: how the trunk's tilt bends it.

The paper's models read velocities, commands and feet, never the trunk's orientation. On
level ground that costs nothing: the trot's roll and pitch at a touchdown hardly vary. Over
steps and gaps they do, and they say where the trunk is going. Traced over closed-loop
walks on random terrains (analysis/attitude_correction.py), the CoM's error across the
heading in the footstep after a touchdown follows the trunk's roll at that touchdown: a
trunk rolled 0.5-1 degree to one side moves 2-6 cm further to that side than the
velocity-only models say (a blind controller that was disturbed is still righting the
trunk, and its stance forces push the CoM sideways as it does), while the controller's
hidden position lead explains none of it.

The robot's high-level state reports its orientation (R_WB), so the planner knows the
attitude at the touchdown it plans from, and only there: it cannot know the tilt at later
touchdowns. The correction is therefore applied to the first footstep of every search
(the one the robot executes), and adds to the 8 predicted values (CDM dx, dy, dyaw; FDM
dx, dy; CVM vx, vy, yaw rate; base frame) a linear function of

    features = (1, roll / ANGLE_SCALE_RAD, pitch / ANGLE_SCALE_RAD,
                max(dv, 0) / SPEED_SCALE_MPS, max(-dv, 0) / SPEED_SCALE_MPS)

with roll and pitch the base's tilt in its heading frame at the touchdown and dv the
footstep's forward speed change (its command's vx minus the CoM's forward speed at the
touchdown, which the planner knows for every action of the first footstep); one function per
swing diagonal and per regime:

- ``level``: the swing pair lands on the level it left and the stance pair stands on one
  level (every level change below LEVEL_CHANGE_M): the tilt says little there, as on the
  real Aliengo's flat-ground logs, where it says nothing;
- ``level_change``: a swing foot steps up or down, or the stance pair straddles a level
  change: the footsteps where the trunk is disturbed and its tilt says where it goes.

The level changes are those the planner reads from its map at the first footstep's
predicted footholds (a height that is unknown, or a change beyond the terrain correction's
MAX_LEVEL_CHANGE_M, into a gap, counts as none). The constant is the closed-loop residual
that the models leave in each regime at zero tilt and no speed change, fitted with the slopes.

The speed change terms: under a level change the velocity-only models' residual along the
heading depends on the sign of the speed change (on the held-out walks the swing feet land
0.7-1.0 cm further than predicted when the command slows down by more than 0.1 m/s and
1.2-2.2 cm shorter when it speeds up as much: analysis/results/attitude_correction_speed.md),
which a correction by tilt alone can only average. Fitted
(`analysis/attitude_correction.py --speed-change`) they predict the held-out feet better in
every speed bin, but the closed loop did worse with them (analysis/README.md, "the attitude
correction's speed change"): the committed model set's correction leaves them zero, and a
file without them (the version before) loads with them zero.

It is fitted (ridge regression) on the residuals of the model set along closed-loop walks
over the random-terrain benchmark's distribution (at seeds of their own), and stored as
``attitude.json`` beside the model set's cdm/fdm/cvm.json. PlannerConfig.attitude_correction
turns its use off.
"""

import dataclasses as dc
import os

import numpy as np

from quadstep.errors import UsageError
from quadstep.interfaces import tilt_of_rotation
from quadstep.motion_models.features import V_COM_VX, V_REF_VX
from quadstep.motion_models.terrain import MAX_LEVEL_CHANGE_M, checked_weights, footstep_levels

ATTITUDE_FILE = "attitude.json"
ANGLE_SCALE_RAD = 0.01
SPEED_SCALE_MPS = 0.1
FEATURE_NAMES = ("1", "roll", "pitch", "speed_up", "slow_down")
# A file of the version before the speed change: these features, the rest zero.
TILT_FEATURES = FEATURE_NAMES[:3]
REGIMES = ("level", "level_change")
# A level change at least this big (m) puts a footstep in the level_change regime.
LEVEL_CHANGE_M = 0.02
OUTPUTS = ("cdm_dx", "cdm_dy", "cdm_dyaw", "fdm_dx", "fdm_dy", "cvm_vx", "cvm_vy", "cvm_wz")


def attitude_features(roll, pitch, speed_change=0.0):
    """(n, 5) features (module docstring) from roll and pitch (rad) and the forward speed
    change dv (m/s), each (n,) or a scalar."""
    roll, pitch, dv = np.broadcast_arrays(np.atleast_1d(np.asarray(roll, float)),
                                          np.atleast_1d(np.asarray(pitch, float)),
                                          np.atleast_1d(np.asarray(speed_change, float)))
    return np.stack([np.ones(roll.shape), roll / ANGLE_SCALE_RAD, pitch / ANGLE_SCALE_RAD,
                     np.maximum(dv, 0.0) / SPEED_SCALE_MPS, np.maximum(-dv, 0.0) / SPEED_SCALE_MPS],
                    axis=1)


def regime_of(dh_swing, stance_tilt):
    """(n,) regime index (REGIMES) from the swing pair's level changes dh_swing (n, 2) and
    the stance pair's height difference stance_tilt (n,) (m): 1 where any of them is at
    least LEVEL_CHANGE_M and at most MAX_LEVEL_CHANGE_M in size (NaN: none), else 0."""
    h = np.concatenate([np.asarray(dh_swing, float).reshape(-1, 2),
                        np.asarray(stance_tilt, float).reshape(-1, 1)], axis=1)
    with np.errstate(invalid="ignore"):
        big = (np.abs(h) >= LEVEL_CHANGE_M) & (np.abs(h) <= MAX_LEVEL_CHANGE_M)
    return np.any(big, axis=1).astype(int)


@dc.dataclass
class AttitudeCorrection:
    """The fitted map, per swing diagonal and regime, from the 5 features to corrections of
    the 8 predictions: weights (2 diagonals, 2 regimes, 5, 8)."""
    weights: np.ndarray
    meta: dict = dc.field(default_factory=dict)

    def __post_init__(self):
        self.weights = np.array(self.weights, float).reshape(
            2, len(REGIMES), len(FEATURE_NAMES), len(OUTPUTS))
        self.weights.setflags(write=False)

    def correction(self, roll, pitch, swing_diagonal, regime, speed_change=0.0) -> np.ndarray:
        """(n, 8) additions to (CDM, FDM, CVM) for footsteps of swing diagonal
        swing_diagonal and regime `regime` ((n,) or one value each), from a touchdown tilted
        by roll, pitch, whose command changes the forward speed by speed_change (m/s)."""
        return self.of_features(attitude_features(roll, pitch, speed_change), swing_diagonal,
                                regime)

    def of_features(self, features, swing_diagonal, regime) -> np.ndarray:
        """(n, 8) corrections from features (n, 5) (attitude_features, attitude_samples)."""
        X = np.asarray(features, float).reshape(-1, len(FEATURE_NAMES))
        d = np.broadcast_to(np.asarray(swing_diagonal, int), (len(X),))
        g = np.broadcast_to(np.asarray(regime, int), (len(X),))
        return np.einsum("nk,nko->no", X, self.weights[d, g])

    def offsets(self, roll: float, pitch: float, swing_diagonal: int) -> np.ndarray:
        """(2 regimes, 3, 8): the correction of one footstep in each regime (the planner's
        first, whose regime and speed change depend on its command) as [the tilt's part
        (constant, roll, pitch), per SPEED_SCALE_MPS of speeding up, per SPEED_SCALE_MPS of
        slowing down]: the correction of an action that changes the forward speed by dv is
        offsets[g, 0] + max(dv, 0) / S * offsets[g, 1] + max(-dv, 0) / S * offsets[g, 2]."""
        tilt = attitude_features(roll, pitch)[0, :3]
        w = self.weights[int(swing_diagonal)]                       # (regimes, 5, 8)
        return np.stack([np.einsum("k,gko->go", tilt, w[:, :3]), w[:, 3], w[:, 4]], axis=1)

    def save(self, folder) -> str:
        """Writes ``attitude.json`` into a model-set folder (atomically)."""
        from quadstep.files import write_json_atomic
        path = os.path.join(folder, ATTITUDE_FILE)
        write_json_atomic(path, {"features": list(FEATURE_NAMES), "outputs": list(OUTPUTS),
                                 "regimes": list(REGIMES), "angle_scale_rad": ANGLE_SCALE_RAD,
                                 "level_change_m": LEVEL_CHANGE_M,
                                 "weights": self.weights.tolist(), "meta": self.meta})
        return path

    @classmethod
    def load(cls, folder):
        """The folder's correction, or None when it has no ``attitude.json``."""
        from quadstep.files import read_json_if_present
        path = os.path.join(folder, ATTITUDE_FILE)
        document = read_json_if_present(path)
        if document is None:
            return None
        features = document.get("features")
        if (features not in (list(FEATURE_NAMES), list(TILT_FEATURES))
                or document.get("outputs") != list(OUTPUTS)
                or document.get("regimes") != list(REGIMES)
                or document.get("angle_scale_rad") != ANGLE_SCALE_RAD
                or document.get("level_change_m") != LEVEL_CHANGE_M):
            raise UsageError(f"{path}: its features, outputs, regimes, angle scale or level "
                             f"change are not this version's ({', '.join(FEATURE_NAMES)}; "
                             f"{', '.join(REGIMES)}; {ANGLE_SCALE_RAD} rad; {LEVEL_CHANGE_M} m)")
        weights = checked_weights(document, path,
                                  (2, len(REGIMES), len(features), len(OUTPUTS)))
        if len(features) < len(FEATURE_NAMES):     # a tilt-only file: no speed change terms
            weights = np.concatenate([weights, np.zeros(
                (2, len(REGIMES), len(FEATURE_NAMES) - len(features), len(OUTPUTS)))], axis=2)
        return cls(weights, document.get("meta", {}))


def fit_attitude_correction(features, swing_diagonal, regime, residuals,
                            alpha: float = 1.0) -> AttitudeCorrection:
    """Ridge regression per swing diagonal and regime: residuals (n, 8) ~ features (n, 3) @
    W[d, g].

    The constant is not shrunk (alpha acts on the slopes only). A diagonal and regime with
    fewer samples than features gets no correction (zeros)."""
    X = np.asarray(features, float)
    Y = np.asarray(residuals, float)
    D = np.asarray(swing_diagonal, int).reshape(-1)
    G = np.asarray(regime, int).reshape(-1)
    if (X.ndim != 2 or X.shape[1] != len(FEATURE_NAMES) or Y.shape != (len(X), len(OUTPUTS))
            or D.shape != (len(X),) or G.shape != (len(X),)):
        raise ValueError(f"features (n, {len(FEATURE_NAMES)}), swing_diagonal (n,), regime "
                         f"(n,) and residuals (n, {len(OUTPUTS)}) expected, got {X.shape}, "
                         f"{D.shape}, {G.shape} and {Y.shape}")
    W = np.zeros((2, len(REGIMES), X.shape[1], Y.shape[1]))
    penalty = alpha * np.diag([0.0] + [1.0] * (X.shape[1] - 1))
    counts = [[0] * len(REGIMES) for _ in range(2)]
    for d in (0, 1):
        for g in range(len(REGIMES)):
            rows = (D == d) & (G == g)
            counts[d][g] = int(np.count_nonzero(rows))
            if counts[d][g] < X.shape[1]:
                continue
            Xd = X[rows]
            W[d, g] = np.linalg.solve(Xd.T @ Xd + penalty, Xd.T @ Y[rows])
    return AttitudeCorrection(W, {"samples": counts, "alpha": float(alpha)})


def attitude_samples(records, height_at, models, run_id="run"):
    """Features, regimes and model residuals of a walk's footsteps.

    Args:
        records: the walk's TouchdownRecords (motion_models.touchdowns).
        height_at: height_at(x (n,), y (n,)) -> (n,) terrain heights (the ground truth).
        models: the MotionModelSet whose residuals are learned.

    Returns:
        (features (n, 5), swing_diagonal (n,), regime (n,), residuals (n, 8) = measured -
        predicted); the regime from the level changes at the models' predicted footholds,
        the speed change from the footstep's command and the CoM's speed at its touchdown.
    """
    data, touchdowns, residuals, h_from, h_to, h_stance = footstep_levels(
        records, height_at, models, run_id)
    if len(data) == 0:
        return (np.zeros((0, len(FEATURE_NAMES))), np.zeros(0, int), np.zeros(0, int),
                residuals)
    tilt = tilt_of_rotation(np.array([r.R_WB for r in touchdowns]))
    speed_change = data.inputs[:, V_REF_VX] - data.inputs[:, V_COM_VX]
    return (attitude_features(tilt[:, 0], tilt[:, 1], speed_change), data.swing_diagonal.copy(),
            regime_of(h_to - h_from, h_stance[:, 0] - h_stance[:, 1]), residuals)
