"""How far a swing foot lands from the motion models' prediction: a heteroscedastic model.

The flat-ground models predict each footstep's foothold; in closed loop the foot lands
some centimetres away, more when the command departs from the CoM's speed and where the
foot changes level (analysis/results/foothold_error.md). The model gives that error's
size (its mean norm, m) as a non-negative linear function of what the planner knows when
it predicts the footstep:

    sigma = coef . (1, |command vx - CoM vx| (m/s), step up (m), step down (m),
                    |command vy| (m/s), |command yaw rate| (rad/s))

with step up / down the positive / negative part of the foot's level change at its
predicted foothold (a change beyond MAX_LEVEL_CHANGE_M, into a gap, counts as none). Its
`tail` names the distribution of each axis's error about the prediction, with that mean
norm: "gaussian" (per-axis spread sigma / sqrt(pi / 2)) or "laplace" (scale sigma /
LAPLACE_MEAN_NORM: heavier tails, P(error > d) = exp(-d / scale) / 2), whichever predicts
the share of held-out walks' errors beyond the planner's foothold clearances better
(analysis/foothold_error.py); the planner's risk price reads it. The
planner can require a foothold to be `min_foot_clearance_m + k * sigma` clear of unsafe
cells (PlannerConfig.foothold_rules.error_margin_sigmas = k). It is fitted by
analysis/foothold_error.py and stored as ``foothold_error.json`` beside a model set.
"""

import dataclasses as dc
import os

import numpy as np

from quadstep.errors import UsageError
from quadstep.motion_models.terrain import MAX_LEVEL_CHANGE_M

FOOTHOLD_ERROR_FILE = "foothold_error.json"
TAILS = ("gaussian", "laplace")
# E|e| of a 2-D error whose axes are independent Laplace(scale 1): 1 + asinh(1) / sqrt(2)
# (the integral of r^2 exp(-r (cos t + sin t)) over the quarter plane, times 4 / 4).
LAPLACE_MEAN_NORM = 1.0 + float(np.arcsinh(1.0)) / float(np.sqrt(2.0))
# The same for standard Gaussian axes: sqrt(pi / 2).
GAUSSIAN_MEAN_NORM = float(np.sqrt(np.pi / 2.0))
FEATURES = ("constant", "speed_change_mps", "step_up_m", "step_down_m", "lateral_mps",
            "yaw_rate_radps")


def error_features(speed_change, level_change, lateral, yaw_rate) -> np.ndarray:
    """(n, 6) features (module docstring) from per-foot arrays (n,)."""
    dh = np.asarray(level_change, float)
    dh = np.where(np.abs(dh) <= MAX_LEVEL_CHANGE_M, dh, 0.0)       # also NaN -> 0
    return np.column_stack([np.ones(len(dh)), np.abs(speed_change), np.maximum(dh, 0.0),
                            np.maximum(-dh, 0.0), np.abs(lateral), np.abs(yaw_rate)])


@dc.dataclass(frozen=True)
class FootholdErrorModel:
    coef: np.ndarray            # (6,) m per feature unit, non-negative
    meta: dict = dc.field(default_factory=dict)
    tail: str = "gaussian"      # one of TAILS (module docstring)

    def __post_init__(self):
        if self.tail not in TAILS:
            raise UsageError(f"foothold error model: tail must be one of {', '.join(TAILS)}, "
                             f"got {self.tail!r}")
        coef = np.asarray(self.coef, float).reshape(len(FEATURES))
        if not np.all(np.isfinite(coef)) or np.any(coef < 0):
            raise UsageError(f"foothold error model: coefficients must be finite and "
                             f"non-negative, got {coef.tolist()}")
        coef.setflags(write=False)
        object.__setattr__(self, "coef", coef)

    def sigma(self, speed_change, level_change, lateral, yaw_rate) -> np.ndarray:
        """(n,) the error's size (m) per foot."""
        return error_features(speed_change, level_change, lateral, yaw_rate) @ self.coef

    def beyond(self, features, distance_m, tail=None) -> np.ndarray:
        """(n,) the probability that one axis's error exceeds distance_m in magnitude, under
        `tail` (default its own), each row's scale from its features (n, 6): twice the
        one-sided miss that the planner's risk price counts (planning/footholds.unsafe_risk)."""
        from scipy.special import erfc
        sigma = np.maximum(np.asarray(features, float) @ self.coef, 1e-9)
        if (tail or self.tail) == "laplace":
            return np.exp(-distance_m / (sigma / LAPLACE_MEAN_NORM))
        return erfc(distance_m / (sigma / GAUSSIAN_MEAN_NORM * np.sqrt(2.0)))

    def axis_log_likelihood(self, features, error_xy, tail=None) -> float:
        """Mean log-likelihood per axis of errors (n, 2) under `tail` (default its own),
        each row's scale from its features (n, 6)."""
        tail = tail or self.tail
        sigma = np.maximum(np.asarray(features, float) @ self.coef, 1e-9)[:, None]
        e = np.asarray(error_xy, float)
        if tail == "laplace":
            b = sigma / LAPLACE_MEAN_NORM
            return float(np.mean(-np.abs(e) / b - np.log(2.0 * b)))
        s = sigma / GAUSSIAN_MEAN_NORM
        return float(np.mean(-0.5 * (e / s) ** 2 - np.log(s * np.sqrt(2.0 * np.pi))))

    @classmethod
    def fit(cls, features, error_norm, meta=None, tail="gaussian") -> "FootholdErrorModel":
        """Non-negative least squares of the error's norm (n,) on the features (n, 6)."""
        from scipy.optimize import nnls
        coef, _ = nnls(np.asarray(features, float), np.asarray(error_norm, float))
        return cls(coef, dict(meta or {}), tail)

    def save(self, folder) -> str:
        """Writes ``foothold_error.json`` into a model-set folder (atomically)."""
        from quadstep.files import write_json_atomic
        path = os.path.join(folder, FOOTHOLD_ERROR_FILE)
        write_json_atomic(path, {"features": list(FEATURES), "coef": self.coef.tolist(),
                                 "tail": self.tail, "meta": self.meta})
        return path

    @classmethod
    def load(cls, folder):
        """The folder's model, or None when it has none."""
        from quadstep.files import read_json_if_present
        path = os.path.join(folder, FOOTHOLD_ERROR_FILE)
        document = read_json_if_present(path)
        if document is None:
            return None
        if document.get("features") != list(FEATURES):
            raise UsageError(f"{path}: features {document.get('features')} are not {list(FEATURES)}")
        return cls(document["coef"], document.get("meta", {}), document.get("tail", "gaussian"))
