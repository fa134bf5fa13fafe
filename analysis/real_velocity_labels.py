"""Which CoM velocity (model input and CVM label) generalises across days on the real Aliengo.

Usage (from the repository root; LOGS is your copy of the three logs, data/README.md):
  python analysis/real_velocity_labels.py --logs LOGS   # writes analysis/results/real_velocity_labels.{md,json}

For every candidate (velocity definition x turn rule of `import-log --format aliengo-footsteps`)
it imports each day's logs, fits the linear models (variant full) on every day but one and
scores them on the day left out (leave-one-day-out), and reports per day the rows kept and
dropped per reason.

Errors: "x" is the paper's metric (RMSE of the x component); "x+y" is ours (x and y pooled,
`quadstep score`). The CVM's error is on its own label, so it is comparable only between
candidates that share the velocity definition. Two figures do not depend on the definition
and decide between definitions: the CDM and FDM one-step errors (their labels are the same
under every definition) and the **chained** CoM error: the CoM x position after H = 5 steps
predicted the way the planner predicts it (each step's velocity input is the previous step's
CVM prediction; the commands and the feet come from the log), against where the robot got.

The choice is made on the training days only: 5-fold cross-validation over contiguous blocks
of the training day(s) of the project's split (train 2023-02-05, test 2023-01-31), criterion
the chained 5-step CoM error; the held-out days only report.
"""

import argparse
import hashlib
import os
import sys

import numpy as np

from quadstep.files import write_json_atomic, write_text_atomic
from quadstep.motion_models.dataset import DIAGONAL_FEET, FootstepDataset, concatenate_samples
from quadstep.motion_models.fitting import fit_model_set
from quadstep.motion_models.importers import aliengo_footsteps as importer
from quadstep.motion_models.model_set import MotionModelSet

OUT = "analysis/results/real_velocity_labels"
DAYS = {"2023-01-31": ["2023-01-31-steady.csv"],
        "2023-02-05": ["2023-02-05-transitions.csv", "2023-02-05-steady.csv"]}
PROJECT_TEST_DAY = "2023-01-31"
PAPER = {"cdm": 0.0110, "fdm": 0.0199, "cvm": 0.0492}   # the paper's Table I, x only
MODELS = ("cdm", "fdm", "cvm")
HORIZON = 5
FOLDS = 5
DEFAULT = f"{importer.DEFAULT_VELOCITY}, turn rule {importer.DEFAULT_TURN_RULE}"
# the definitions this study compares (`filtered`: analysis/real_day_transfer.py)
CANDIDATES = [(v, r) for v in ("sample", "window", "odometry") for r in importer.TURN_RULES]


def import_day(logs, files, velocity, turn_rule, filter_weight=importer.DEFAULT_FILTER_WEIGHT):
    """(FootstepDataset, per-file counts) of one day's logs under one candidate."""
    parts, counts = [], {}
    for name in files:
        with open(os.path.join(logs, name), errors="replace") as f:
            lines = [line for line in f if line.strip()]
        samples, dropped, kept = importer.import_lines(lines, name, velocity=velocity, turn_rule=turn_rule,
                                                       filter_weight=filter_weight)
        parts.append(samples)
        counts[name] = {"rows": len(lines), "kept": kept, "dropped": dropped}
    return in_memory(concatenate_samples(parts), importer.velocity_definition_name(velocity, filter_weight)), counts


def in_memory(columns, velocity):
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(columns[c]).tobytes() for c in ("time_s", "com_dx_m")))
    meta = {"footsteps_sha256": digest.hexdigest(), "controller": dict(importer.CONTROLLER),
            "velocity_definition": velocity}
    return FootstepDataset(columns, meta)


def merge(datasets, velocity):
    columns = {k: np.concatenate([d.columns[k] for d in datasets]) for k in datasets[0].columns}
    return in_memory(columns, velocity)


def successor(data):
    """next[j]: the sample whose touchdown is sample j's t+1 (same run), or -1."""
    nxt = np.full(len(data), -1)
    same = (data.run_id[1:] == data.run_id[:-1]) & (np.abs(data.time_s[1:] - data.time_s[:-1] - data.dt_s[:-1]) < 1e-6)
    nxt[:-1][same] = np.flatnonzero(same) + 1
    return nxt


def chained_errors(models, data, horizon=HORIZON):
    """CoM x error (m, heading frame at the start) after `horizon` steps, and the last step's
    swing-feet x error (m), when each step's velocity input is the previous CVM prediction."""
    nxt = successor(data)
    chains = [np.arange(len(data))]
    for _ in range(horizon - 1):
        chains.append(np.where(chains[-1] >= 0, nxt[np.maximum(chains[-1], 0)], -1))
    start = np.all(np.stack(chains) >= 0, axis=0)
    idx = [c[start] for c in chains]
    if not start.any():
        return np.zeros(0), np.zeros(0)
    v, v_prev = data.v_com_B[idx[0]].copy(), data.v_com_prev_B[idx[0]].copy()
    m = len(idx[0])
    p_pred, p_true = np.zeros((m, 2)), np.zeros((m, 2))
    yaw_pred, yaw_true = np.zeros(m), np.zeros(m)
    for k in range(horizon):
        X = data.inputs[idx[k]].copy()
        X[:, 0:3], X[:, 3:6] = v, v_prev
        Y = models.predict_inputs(X, swing_diagonal=data.swing_diagonal[idx[k]])
        for p, yaw, d in ((p_pred, yaw_pred, Y[:, 0:3]), (p_true, yaw_true, data.com_displacement_B[idx[k]])):
            c, s = np.cos(yaw), np.sin(yaw)
            p += np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], 1)
            yaw += d[:, 2]
        v_prev, v = v, Y[:, 5:8]
    pair = np.array(DIAGONAL_FEET)[data.swing_diagonal[idx[-1]]]
    feet = data.feet_displacement_B[idx[-1][:, None], pair][..., 0]
    return p_pred[:, 0] - p_true[:, 0], Y[:, 3:4] - feet


def rmse(e):
    return float(np.sqrt(np.mean(np.square(e)))) if np.size(e) else float("nan")


def evaluate(train, test, **fit_options):
    """Fits the linear models (variant full; `fit_options` go to fit_model_set) on `train`, scores `test`.
    One model for both swing diagonals unless fit_options say otherwise, as the committed
    real-robot models are (models/motion/aliengo_real/README.md)."""
    fit_options = dict({"per_diagonal": False}, **fit_options)
    documents, report = fit_model_set(train, test, variants=("full",), **fit_options)
    models = MotionModelSet({m: documents[m]["variants"]["full"] for m in MODELS}, "full")
    com_x, feet_x = chained_errors(models, test)
    comp = report["rmse_components"]
    return {"n_train": report["n_train"], "n_test": report["n_test"],
            "x": {"cdm": comp["cdm"]["full"]["dx_m"], "fdm": comp["fdm"]["full"]["dx_m"],
                  "cvm": comp["cvm"]["full"]["vx_mps"]},
            "xy": {m: report["rmse"][m]["full"] for m in MODELS},
            "chained": {"n": int(com_x.size), "com_x_m": rmse(com_x), "fdm_x_m": rmse(feet_x)}}


def cv_blocks(data, folds=FOLDS):
    """Fold index of each sample: contiguous blocks of each run (session)."""
    block = np.zeros(len(data), int)
    for run in np.unique(data.run_id):
        idx = np.flatnonzero(data.run_id == run)
        block[idx] = (np.arange(len(idx)) * folds) // len(idx)
    return block


def blocked_cv(data, **fit_options):
    """Out-of-fold figures over contiguous blocks of each run, pooled over the folds."""
    block = cv_blocks(data)
    folds = [evaluate(data.subset(block != k), data.subset(block == k), **fit_options) for k in range(FOLDS)]
    out = {"n_test": sum(f["n_test"] for f in folds)}
    for key in ("x", "xy"):
        out[key] = {m: float(np.sqrt(sum(f["n_test"] * f[key][m] ** 2 for f in folds) / out["n_test"])) for m in MODELS}
    n = sum(f["chained"]["n"] for f in folds)
    out["chained"] = {"n": n, **{k: float(np.sqrt(sum(f["chained"]["n"] * f["chained"][k] ** 2 for f in folds) / n))
                                 for k in ("com_x_m", "fdm_x_m")}}
    return out


def name(candidate):
    return f"{candidate[0]}, turn rule {candidate[1]}"


def missing_log(logs):
    """The first of DAYS' log files that the folder `logs` lacks (its path), or None."""
    for files in DAYS.values():
        for f in files:
            if not os.path.isfile(os.path.join(logs, f)):
                return os.path.join(logs, f)
    return None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--logs", required=True, metavar="LOGS", help="folder holding the three real logs")
    args = parser.parse_args(argv)
    missing = missing_log(args.logs)
    if missing:
        print(f"error: {missing}: no such file", file=sys.stderr)
        return 2
    results = {}
    for candidate in CANDIDATES:
        days, counts = {}, {}
        for day, files in DAYS.items():
            days[day], counts[day] = import_day(args.logs, files, *candidate)
        lodo = {}
        for held in DAYS:
            train = merge([days[d] for d in DAYS if d != held], candidate[0])
            lodo[held] = evaluate(train, days[held])
        training = merge([days[d] for d in DAYS if d != PROJECT_TEST_DAY], candidate[0])
        results[name(candidate)] = {"velocity": candidate[0], "turn_rule": candidate[1], "counts": counts,
                                    "leave_one_day_out": lodo, "selection_cv": blocked_cv(training)}
        print(name(candidate), "done", flush=True)
    chosen = min(results, key=lambda k: results[k]["selection_cv"]["chained"]["com_x_m"])
    document = {"candidates": results, "chosen": chosen, "paper_x": PAPER, "horizon": HORIZON,
                "selection": f"{FOLDS}-fold contiguous blocks of the days other than {PROJECT_TEST_DAY}, "
                             f"chained {HORIZON}-step CoM x error"}
    write_json_atomic(OUT + ".json", document)
    md = markdown(document, f"python analysis/real_velocity_labels.py --logs LOGS")
    write_text_atomic(OUT + ".md", md)
    print(md)
    return 0


def markdown(doc, command):
    res, chosen = doc["candidates"], doc["chosen"]
    lines = [f"# CoM velocity definitions on the real Aliengo, leave one day out",
             "",
             f"Produced by `{command}` (src: analysis/real_velocity_labels.py; the importer's `--velocity` and "
             "`--turn-rule`, data/README.md). Linear models (variant full), one fit per split.",
             "",
             "Errors are RMSE: **x** is the paper's metric (x component only), **x+y** ours (pooled). "
             "A CVM error is measured on its own definition's label: compare it only within one definition. "
             f"**chained**: the CoM x position after {doc['horizon']} steps and the last step's swing-feet x, "
             "predicted as the planner does (each velocity input is the previous CVM prediction): the same "
             "quantity under every definition.",
             "",
             "## Leave-one-day-out (fit on the other day, score the held-out day)",
             "",
             "| candidate | held-out day | n train | n test | CDM x (m) | FDM x (m) | CVM x (m/s) | CDM x+y | FDM x+y | CVM x+y "
             f"| chained CoM x, {doc['horizon']} steps (m) | chained FDM x (m) |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for day in DAYS if PROJECT_TEST_DAY not in DAYS else [PROJECT_TEST_DAY] + [d for d in DAYS if d != PROJECT_TEST_DAY]:
        lines.append(f"| paper's Table I (x only; random split of one day) | - | | | {PAPER['cdm']:.4f} | {PAPER['fdm']:.4f} | "
                     f"{PAPER['cvm']:.4f} | | | | | |") if day == PROJECT_TEST_DAY else None
        for k, r in res.items():
            e = r["leave_one_day_out"][day]
            mark = " **(best chained)**" if k == chosen else ""
            lines.append(f"| {k}{mark} | {day} | {e['n_train']} | {e['n_test']} | " + " | ".join(
                f"{e['x'][m]:.4f}" for m in MODELS) + " | " + " | ".join(f"{e['xy'][m]:.4f}" for m in MODELS)
                + f" | {e['chained']['com_x_m']:.4f} | {e['chained']['fdm_x_m']:.4f} |")
    lines += ["", f"## Selection: {doc['selection']} (training days only)", "",
              "| candidate | n | CDM x | FDM x | CVM x | chained CoM x (m) | chained FDM x (m) |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for k, r in res.items():
        e = r["selection_cv"]
        lines.append(f"| {k}{' **(best chained)**' if k == chosen else ''} | {e['n_test']} | " + " | ".join(
            f"{e['x'][m]:.4f}" for m in MODELS) + f" | {e['chained']['com_x_m']:.4f} | {e['chained']['fdm_x_m']:.4f} |")
    lines += ["", "## Rows kept and dropped per reason, per day and file", "",
              "| candidate | day | file | rows | kept | " + " | ".join(importer.REASONS) + " |",
              "| --- | --- | --- | ---: | ---: |" + " ---: |" * len(importer.REASONS)]
    for k, r in res.items():
        for day, files in r["counts"].items():
            for f, c in files.items():
                lines.append(f"| {k} | {day} | {f} | {c['rows']} | {c['kept']} | "
                             + " | ".join(str(c["dropped"][x]) for x in importer.REASONS) + " |")
    d, b = res[DEFAULT], res[chosen]
    lines += ["", "## Decision", "",
              f"The training-day criterion picks **{chosen}**. Against the default ({DEFAULT}) on the held-out days:"]
    for day in d["leave_one_day_out"]:
        e0, e1 = d["leave_one_day_out"][day], b["leave_one_day_out"][day]
        lines.append(f"- {day}: one-step CDM x {e0['x']['cdm']:.4f} -> {e1['x']['cdm']:.4f} m, FDM x {e0['x']['fdm']:.4f} -> "
                     f"{e1['x']['fdm']:.4f} m; chained {doc['horizon']}-step CoM x {e0['chained']['com_x_m']:.4f} -> "
                     f"{e1['chained']['com_x_m']:.4f} m, FDM x {e0['chained']['fdm_x_m']:.4f} -> {e1['chained']['fdm_x_m']:.4f} m.")
    lines += ["", "It does not win on held-out days: it loses the one-step CDM and FDM (the step the robot executes "
              "before the planner replans from a measured state) on both, while it wins the chained figures. "
              "The importer's default stays `--velocity sample --turn-rule span`, and the committed datasets and "
              "models are unchanged (data/README.md)."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
