"""One-step prediction error of a model set on a dataset (what `quadstep score` and `fit` report).

Definitions (metres for CDM and FDM, m/s for CVM):
- CDM: over the x and y components of the CoM displacement (each sample gives two errors);
  the yaw component is reported apart (``components``), in rad.
- FDM: over the swinging diagonal's two feet: each foot's actual x, y displacement against
  the one predicted displacement (four errors per sample).
- CVM: over vx and vy of the next CoM velocity; yaw rate apart, in rad/s.
RMSE = sqrt(mean of squared errors); MAE = mean of absolute errors, over those errors.
The paper's models predicted x only; ``components`` gives x alone for that comparison.
"""

import numpy as np

from quadstep.motion_models.dataset import DIAGONAL_FEET


def prediction_errors(models, data):
    """Per-sample errors: dict cdm (n,3), fdm (n,2 feet,2), cvm (n,3) (prediction - actual)."""
    Y = models.predict_inputs(data.inputs, swing_diagonal=data.swing_diagonal)
    n = len(data)
    pair = np.array(DIAGONAL_FEET)[data.swing_diagonal]
    swing_actual = data.feet_displacement_B[np.arange(n)[:, None], pair]          # (n, 2 feet, 2)
    return {"cdm": Y[:, 0:3] - data.com_displacement_B,
            "fdm": Y[:, None, 3:5] - swing_actual,
            "cvm": Y[:, 5:8] - data.v_com_next_B}


def _rmse(e):
    return float(np.sqrt(np.mean(np.square(e)))) if e.size else float("nan")


def _mae(e):
    return float(np.mean(np.abs(e))) if e.size else float("nan")


def score(models, data):
    """The `score --json` document: {"n", "rmse": {cdm, fdm, cvm}, "mae": {...}, "components": {...}}."""
    e = prediction_errors(models, data)
    main = {"cdm": e["cdm"][:, :2], "fdm": e["fdm"], "cvm": e["cvm"][:, :2]}
    components = {
        "cdm": {"dx_m": _rmse(e["cdm"][:, 0]), "dy_m": _rmse(e["cdm"][:, 1]), "dyaw_rad": _rmse(e["cdm"][:, 2])},
        "fdm": {"dx_m": _rmse(e["fdm"][..., 0]), "dy_m": _rmse(e["fdm"][..., 1])},
        "cvm": {"vx_mps": _rmse(e["cvm"][:, 0]), "vy_mps": _rmse(e["cvm"][:, 1]),
                "yaw_rate_radps": _rmse(e["cvm"][:, 2])},
    }
    return {"n": int(len(data)),
            "rmse": {k: _rmse(v) for k, v in main.items()},
            "mae": {k: _mae(v) for k, v in main.items()},
            "components": {"rmse": components}}
