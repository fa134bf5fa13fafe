"""The calibrated twin's own models on the real robot's days, fitted by ridge (issue 17, part 2).

Usage (from the repository root):
  .venv/bin/python analysis/twin_ridge.py    # writes analysis/results/twin_ridge.{md,json}

The twin's models (`quadstep fit --data data/aliengo_twin`, per swing diagonal, as models/motion/aliengo_twin)
scored on the real Aliengo's days transfer badly through the feet inputs, which the twin places far
more regularly than the robot. Here the same fit runs with ridge penalties on standardised inputs
(`quadstep fit --ridge-alpha A`), the penalty is chosen on the real training day (2023-02-05, the
day the twin was calibrated on), and every penalty is reported on the real test day (2023-01-31)
beside the issue's goal (1.5 x the real models' own error there). Then, for the chosen fit, the
swing feet's error along the heading by the commanded speed, beside the real models': where the
twin's footsteps differ from the robot's.
"""

import json
import os
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "analysis", "results", "twin_ridge")
TWIN_DATA = os.path.join(ROOT, "data", "aliengo_twin")
REAL_TRAIN = os.path.join(ROOT, "data", "aliengo_real", "train")
REAL_TEST = os.path.join(ROOT, "data", "aliengo_real", "test")
REAL_MODELS = os.path.join(ROOT, "models", "motion", "aliengo_real")
ALPHAS = (0.0, 1.0, 10.0, 100.0, 1000.0, 10000.0)
SPEED_BINS = ((-0.1, 0.15), (0.15, 0.35), (0.35, 0.55), (0.55, 0.75), (0.75, 0.95), (0.95, 1.4))
MODELS = ("cdm", "fdm", "cvm")


def fit(alpha, folder):
    """The twin's models (per diagonal) fitted with this ridge penalty (0: least squares) into folder."""
    from quadstep.cli import main
    argv = ["fit", "--data", TWIN_DATA, "--out", folder, "--force"]
    if alpha > 0:
        argv += ["--ridge-alpha", str(alpha)]
    with open(os.devnull, "w") as quiet:
        stdout, sys.stdout = sys.stdout, quiet
        try:
            code = main(argv)
        finally:
            sys.stdout = stdout
    if code != 0:
        raise SystemExit(f"quadstep fit failed ({code}) at alpha {alpha}")


def rmse(models, data):
    from quadstep.motion_models.score import score
    return score(models, data)["rmse"]


def along_by_speed(models, data):
    """The swing feet's error along the heading (prediction - actual, m) by commanded speed."""
    from quadstep.motion_models.features import INPUT_NAMES
    from quadstep.motion_models.score import prediction_errors
    e = prediction_errors(models, data)["fdm"][..., 0]          # (n, 2 feet)
    v_ref = data.inputs[:, INPUT_NAMES.index("v_ref_vx_mps")]
    rows = []
    for lo, hi in SPEED_BINS:
        m = (v_ref >= lo) & (v_ref < hi)
        if m.any():
            rows.append(dict(low=lo, high=hi, n=int(m.sum()), bias_m=float(e[m].mean()),
                             rmse_m=float(np.sqrt(np.mean(np.square(e[m]))))))
    return rows


def main() -> int:
    from quadstep.files import write_json_atomic, write_text_atomic
    from quadstep.motion_models.dataset import read_dataset
    from quadstep.motion_models.model_set import MotionModelSet
    train, test = read_dataset(REAL_TRAIN), read_dataset(REAL_TEST)
    real = MotionModelSet.load(REAL_MODELS, "full")
    goal = {k: 1.5 * v for k, v in rmse(real, test).items()}
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for alpha in ALPHAS:
            folder = os.path.join(tmp, f"alpha_{alpha:g}")
            fit(alpha, folder)
            models = MotionModelSet.load(folder, "full")
            results[alpha] = dict(train=rmse(models, train), test=rmse(models, test))
        # The penalty whose errors on the training day, each over its goal, sum least.
        chosen = min(ALPHAS, key=lambda a: sum(results[a]["train"][k] / goal[k] for k in MODELS))
        fit(chosen, os.path.join(tmp, "chosen"))
        chosen_models = MotionModelSet.load(os.path.join(tmp, "chosen"), "full")
        twin_along, real_along = along_by_speed(chosen_models, test), along_by_speed(real, test)
    command = ".venv/bin/python analysis/twin_ridge.py"
    lines = ["# The twin's own models on the real robot's days, fitted by ridge", "",
             f"Produced by `{command}`: `quadstep fit --data data/aliengo_twin "
             "[--ridge-alpha A]` for each penalty A (0: least squares, as the committed "
             "models/motion/aliengo_twin), scored (`quadstep score`) on the real training day "
             "(2023-02-05, the day the twin was calibrated on) and the real test day "
             "(2023-01-31). The penalty is chosen on the training day: the least sum of the three "
             "errors, each over its goal. Goal: 1.5 x the real models' own error on the test day. "
             "RMSE, x and y pooled (CDM, FDM m; CVM m/s).", "",
             "| ridge alpha | training day CDM | FDM | CVM | test day CDM | FDM | CVM |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for alpha in ALPHAS:
        r = results[alpha]
        mark = " (chosen)" if alpha == chosen else ""
        lines.append(f"| {alpha:g}{mark} | " + " | ".join(f"{r['train'][k]:.4f}" for k in MODELS)
                     + " | " + " | ".join(f"{r['test'][k]:.4f}" for k in MODELS) + " |")
    lines.append("| goal (test day) | | | | " + " | ".join(f"{goal[k]:.4f}" for k in MODELS) + " |")
    met = [k.upper() for k in MODELS if results[chosen]["test"][k] <= goal[k]]
    lines += ["", f"With the chosen penalty ({chosen:g}) the test day meets the goal for: "
              f"{', '.join(met) if met else 'none'}.", "",
              "The swing feet's error along the heading on the test day (prediction - actual) by "
              "the commanded forward speed, the chosen fit against the real models:", "",
              "| command vx (m/s) | steps | twin's models: bias (m) | RMSE | real models: bias | RMSE |",
              "| --- | --- | --- | --- | --- | --- |"]
    for t, r in zip(twin_along, real_along):
        lines.append(f"| {t['low']:.2f}-{t['high']:.2f} | {t['n']} | {t['bias_m']:+.4f} | "
                     f"{t['rmse_m']:.4f} | {r['bias_m']:+.4f} | {r['rmse_m']:.4f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    write_text_atomic(OUT + ".md", text)
    write_json_atomic(OUT + ".json", dict(
        command=command, alphas=list(ALPHAS), chosen_alpha=chosen, goal=goal,
        results={f"{a:g}": r for a, r in results.items()},
        fdm_along_by_speed=dict(twin=twin_along, real=real_along)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
