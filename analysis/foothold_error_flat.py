"""How far the swing feet land from the FDM's prediction on the training data, against the
speed change: analysis/results/foothold_error_flat.md.

    .venv/bin/python analysis/foothold_error_flat.py [--models models/motion/surrogate] [--data data/surrogate]

For every footstep of the dataset, the norm over x and y of the FDM's error (measured minus
predicted swing-foot displacement) beside the forward speed change the command asks for
(|command vx - CoM vx|). It reports the error's mean and 90/95 % quantiles per band of
speed change and a least-squares line through the mean, error = a + b |dv|: b (m per m/s)
is how fast the models' foothold error grows with the speed change, which is what
`planner.foothold_rules.clearance_per_speed_change_s` adds to the clearance. Open ground
only: the level-change terms need walks over terrain (analysis/foothold_error.py).
"""

import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")
BANDS_MPS = ((0.0, 0.1), (0.1, 0.3), (0.3, 0.5), (0.5, 0.8), (0.8, 2.0))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default=os.path.join(ROOT, "models", "motion", "surrogate"))
    parser.add_argument("--data", default=os.path.join(ROOT, "data", "surrogate"))
    args = parser.parse_args(argv)
    from quadstep.motion_models import MotionModelSet
    from quadstep.motion_models.dataset import read_dataset

    data = read_dataset(args.data)
    models = MotionModelSet.load(args.models)
    predicted = models.predict(
        np.c_[data.columns["v_com_vx_mps"], data.columns["v_com_vy_mps"],
              data.columns["v_com_yaw_rate_radps"]],
        np.c_[data.columns["v_com_prev_vx_mps"], data.columns["v_com_prev_vy_mps"],
              data.columns["v_com_prev_yaw_rate_radps"]],
        np.c_[data.columns["v_ref_vx_mps"], data.columns["v_ref_vy_mps"],
              data.columns["v_ref_yaw_rate_radps"]],
        np.c_[data.columns["v_ref_prev_vx_mps"], data.columns["v_ref_prev_vy_mps"],
              data.columns["v_ref_prev_yaw_rate_radps"]],
        data.inputs[:, 12:20], swing_diagonal=data.swing_diagonal).foot_displacement_B
    error = np.hypot(predicted[:, 0] - data.columns["swing_foot_dx_m"],
                     predicted[:, 1] - data.columns["swing_foot_dy_m"])
    dv = np.abs(data.columns["v_ref_vx_mps"] - data.columns["v_com_vx_mps"])
    (a, b), *_ = np.linalg.lstsq(np.c_[np.ones_like(dv), dv], error, rcond=None)
    rows = []
    for lo, hi in BANDS_MPS:
        k = (dv >= lo) & (dv < hi)
        rows.append({"band_mps": [lo, hi], "footsteps": int(k.sum()),
                     "mean_m": float(error[k].mean()), "p90_m": float(np.quantile(error[k], 0.9)),
                     "p95_m": float(np.quantile(error[k], 0.95))})
    document = {"models": os.path.relpath(args.models, ROOT), "data": os.path.relpath(args.data, ROOT),
                "footsteps": int(len(dv)), "intercept_m": float(a), "slope_s": float(b),
                "bands": rows}
    lines = ["# The FDM's foothold error against the speed change, on its training data", "",
             f"Made by `.venv/bin/python analysis/foothold_error_flat.py` ({document['models']} "
             f"on {document['data']}, {len(dv)} footsteps, open ground).", "",
             f"Mean error = **{a:.4f} m + {b:.4f} m per m/s of |dv|** (least squares).", "",
             "| speed change (m/s) | footsteps | mean (m) | 90 % (m) | 95 % (m) |",
             "| --- | --- | --- | --- | --- |"]
    lines += [f"| {r['band_mps'][0]}-{r['band_mps'][1]} | {r['footsteps']} | {r['mean_m']:.3f} | "
              f"{r['p90_m']:.3f} | {r['p95_m']:.3f} |" for r in rows]
    os.makedirs(RESULTS, exist_ok=True)
    with open(os.path.join(RESULTS, "foothold_error_flat.json"), "w") as f:
        json.dump(document, f, indent=1)
    with open(os.path.join(RESULTS, "foothold_error_flat.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
