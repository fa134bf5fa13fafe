"""Table I on the real Aliengo: the committed models/motion/aliengo_real/ beside the paper.

Usage (from the repository root; the datasets come from `quadstep import-log`, see data/README.md):
  python analysis/table1_real.py            # writes analysis/results/table1_real.{md,json}
                                            # and analysis/figures/table1_real/model_error.png
  python analysis/table1_real.py --refit    # first re-runs `quadstep fit` on the committed datasets

Main result: models fitted on the 2023-02-05 files, tested on the 2023-01-31 file (another
day). Extra checks, each fitted here and not committed:
  - the paper's protocol: a random 90/10 split of shuffled footsteps of 2023-02-05 (5 seeds);
  - transition-rich held-out data: 5-fold cross-validation over contiguous time blocks of
    2023-02-05 (the test day is almost all steady trotting: 50 command changes in 1,474 steps);
  - the test day restricted to the training day's command range (0-1.0 m/s);
  - the spread of the measured velocity at touchdowns in steady trotting (a floor for the CVM).
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import table1  # noqa: E402

from quadstep.files import write_json_atomic, write_text_atomic  # noqa: E402
from quadstep.motion_models import MotionModelSet, read_dataset  # noqa: E402
from quadstep.motion_models.fitting import fit_model_set  # noqa: E402
from quadstep.motion_models.score import prediction_errors, score  # noqa: E402
from quadstep.scenario import VARIANTS  # noqa: E402

MODELS = "models/motion/aliengo_real"
TRAIN = "data/aliengo_real/train"
TEST = "data/aliengo_real/test"
OUT = "analysis/results/table1_real"
FIGURE = "analysis/figures/table1_real/model_error.png"
FIGURE_BLOCKS = "analysis/figures/table1_real/model_error_transitions_day.png"
UNITS = table1.UNITS


def pooled(reports):
    """Pools RMSE over folds: sqrt(sum n_k rmse_k^2 / sum n_k) (same error count per sample)."""
    n = np.array([r["n_test"] for r in reports], float)
    out = {}
    for key in ("rmse",):
        out[key] = {m: {v: float(np.sqrt(np.sum(n * np.array([r[key][m][v] for r in reports]) ** 2) / n.sum()))
                        for v in VARIANTS} for m in UNITS}
    out["rmse_x"] = {m: {v: float(np.sqrt(np.sum(n * np.array(
        [r["rmse_components"][m][v][table1.X_COMPONENT[m]] for r in reports]) ** 2) / n.sum()))
        for v in VARIANTS} for m in UNITS}
    out["n_test"] = int(n.sum())
    return out


def random_split(data, seed, fraction=0.1):
    rng = np.random.default_rng(seed)
    test = np.zeros(len(data), bool)
    test[rng.permutation(len(data))[: int(round(fraction * len(data)))]] = True
    return fit_model_set(data.subset(~test), data.subset(test))[1]


def blocked_cv(data, folds=5):
    # contiguous time blocks within each file's session: whole blocks held out in turn
    block = np.zeros(len(data), int)
    for run in np.unique(data.run_id):
        idx = np.flatnonzero(data.run_id == run)
        block[idx] = (np.arange(len(idx)) * folds) // len(idx)
    reports = []
    n = len(data)
    errors = {v: {"cdm": np.zeros((n, 3)), "fdm": np.zeros((n, 2, 2)), "cvm": np.zeros((n, 3))}
              for v in ("full", "no_history")}
    for k in range(folds):
        held = block == k
        documents, fold_report = fit_model_set(data.subset(~held), data.subset(held))
        reports.append(fold_report)
        for v in errors:
            models = MotionModelSet({m: documents[m]["variants"][v] for m in UNITS}, v)
            for m, e in prediction_errors(models, data.subset(held)).items():
                errors[v][m][held] = e
    return pooled(reports), errors


def velocity_spread(data):
    """Steady trotting (v_ref(t) = v_ref(t-1) > 0): std of the next touchdown's measured vx per command."""
    steady = (data.v_ref[:, 0] == data.v_ref_prev[:, 0]) & (data.v_ref[:, 0] > 0.05)
    out = {}
    for c in np.unique(data.v_ref[steady, 0]):
        m = steady & (data.v_ref[:, 0] == c)
        if m.sum() >= 10:
            v = data.v_com_next_B[m, 0]
            d = data.com_displacement_B[m, 0] / data.dt_s[m]
            out[f"{c:g}"] = {"n": int(m.sum()), "vx_std_mps": float(v.std()), "vx_mean_mps": float(v.mean()),
                             "mean_speed_over_step_mps": float(d.mean())}
    all_std = float(np.sqrt(np.mean([v["vx_std_mps"] ** 2 for v in out.values()])))
    return out, all_std


def worst_ablation(r):
    return {m: max(("no_history", "no_feet", "poly2"), key=lambda v: r[m][v]) for m in UNITS}


def versus_linear(r, variant="poly2"):
    return ", ".join(f"{m.upper()} {100 * (r[m][variant] / r[m]['full'] - 1):+.0f} %" for m in UNITS)


def poly2_vs_linear(r):
    return versus_linear(r, "poly2")


def names(worst):
    return ", ".join(f"{m.upper()} {table1.VARIANT_LABEL[v]}" for m, v in worst.items())


def fmt_row(name, r, key="rmse"):
    return "| " + name + " | " + " | ".join(
        f"{r[key][m][v]:.4f}" for m in UNITS for v in ("full", "no_history", "no_feet", "poly2")) + " |"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--refit", action="store_true", help="re-run `quadstep fit` on the committed datasets first")
    args = parser.parse_args(argv)
    command = "python analysis/table1_real.py" + (" --refit" if args.refit else "")
    report, tables, test = table1.build(MODELS, TRAIN, TEST, OUT, FIGURE,
                                        "real Aliengo: error on the 2023-01-31 test day (models fitted on 2023-02-05)",
                                        refit=args.refit, pooled=True)
    train = read_dataset(TRAIN)
    extra = {}
    extra["paper_protocol_random_90_10"] = [random_split(train, seed) for seed in range(5)]
    paper_protocol = pooled(extra["paper_protocol_random_90_10"])
    blocked, blocked_errors = blocked_cv(train)
    blocked_tables = table1.breakdown_errors(blocked_errors, train)
    table1.plot_breakdown(blocked_tables, FIGURE_BLOCKS,
                          "real Aliengo, 2023-02-05: out-of-fold error, 5 contiguous blocks held out in turn")
    in_range = (test.v_ref[:, 0] <= 1.0 + 1e-9) & (test.v_ref_prev[:, 0] <= 1.0 + 1e-9)
    in_range_scores = {v: score(MotionModelSet.load(MODELS, v), test.subset(in_range)) for v in VARIANTS}
    in_range_report = {"n_test": int(in_range.sum()),
                       "rmse": {m: {v: in_range_scores[v]["rmse"][m] for v in VARIANTS} for m in UNITS},
                       "rmse_x": {m: {v: in_range_scores[v]["components"]["rmse"][m][table1.X_COMPONENT[m]]
                                      for v in VARIANTS} for m in UNITS}}
    mirror_report = fit_model_set(train, test, mirror=True)[1]
    mirror_x = {"rmse": {m: {v: mirror_report["rmse_components"][m][v][table1.X_COMPONENT[m]] for v in VARIANTS}
                         for m in UNITS}}
    spread, spread_all = velocity_spread(test)
    changes_test = int(np.sum(test.v_ref[:, 0] != test.v_ref_prev[:, 0]))
    changes_train = int(np.sum(train.v_ref[:, 0] != train.v_ref_prev[:, 0]))
    transition_test = test.v_ref[:, 0] != test.v_ref_prev[:, 0]
    tr_scores = {v: score(MotionModelSet.load(MODELS, v), test.subset(transition_test)) for v in ("full", "no_history")}

    report["checks"] = {"paper_protocol_random_90_10": paper_protocol, "blocked_cv_2023_02_05": blocked,
                        "test_day_commands_up_to_1_0": in_range_report,
                        "test_day_transition_samples": {"n": int(transition_test.sum()),
                                                        **{v: tr_scores[v]["rmse"] for v in tr_scores}},
                        "mirror_augmentation_test_day": {"rmse": mirror_report["rmse"],
                                                         "rmse_components": mirror_report["rmse_components"]},
                        "steady_velocity_spread": {"per_command": spread, "rms_std_mps": spread_all},
                        "command_changes": {"train": changes_train, "test": changes_test}}
    report["checks"]["blocked_cv_2023_02_05"]["breakdown"] = blocked_tables
    report["paper_table1"] = table1.PAPER
    write_json_atomic(OUT + ".json", report)
    table1.plot_breakdown(tables, FIGURE,
                          "real Aliengo: error on the 2023-01-31 test day (models fitted on 2023-02-05)")

    x = {m: report["rmse_components"][m]["full"][table1.X_COMPONENT[m]] for m in UNITS}
    head = "| protocol | " + " | ".join(f"{m.upper()} {v}" for m in UNITS for v in ("full", "w/o t-1", "w/o feet", "2nd")) + " |"
    sep = "| --- |" + " ---: |" * 12
    paper_row = "| paper's Table I (x only) | " + " | ".join(
        f"{table1.PAPER[m][v]:.4g}" for m in UNITS for v in ("full", "no_history", "no_feet", "poly2")) + " |"
    test_x = {"rmse": {m: {v: report["rmse_components"][m][v][table1.X_COMPONENT[m]] for v in VARIANTS} for m in UNITS}}
    worst_cmd = table1.worst(tables, "fdm", "by_command", 3)
    worst_tr = table1.worst(tables, "cvm", "by_transition", 3, min_n=3)
    md = f"""# Table I on the real Aliengo (models/motion/aliengo_real/)

Produced by `{command}` (figures: `{FIGURE}`, `{FIGURE_BLOCKS}`). Datasets: `data/aliengo_real/train` (2023-02-05
transitions + steady, {report['n_train']} footsteps kept) and `data/aliengo_real/test` (2023-01-31
steady, {report['n_test']} kept), imported with `quadstep import-log` (counts in data/README.md).
Models: `quadstep fit --data data/aliengo_real/train --test data/aliengo_real/test --out models/motion/aliengo_real`.

Errors: CDM and CVM pool the x and y components; FDM pools x and y of both swinging feet
(src/quadstep/motion_models/score.py). The paper's models predicted x only (the y
components are the trot's sway, 2-4 times smaller), so its figures compare with the "x" rows.
All in metres (CDM, FDM) and m/s (CVM).

## Main result: another day (train 2023-02-05, test 2023-01-31)

{table1.markdown_table(report)}

## The same models under other protocols (RMSE, x only where marked)

{head}
{sep}
{paper_row}
{fmt_row("test day 2023-01-31, x only", test_x)}
{fmt_row("test day 2023-01-31, x+y", report)}
{fmt_row("test day, trained with mirror augmentation, x only", mirror_x)}
{fmt_row("test day, trained with mirror augmentation, x+y", mirror_report)}
{fmt_row(f"test day, commands <= 1.0 m/s only (n={in_range_report['n_test']}), x only", in_range_report, "rmse_x")}
{fmt_row(f"paper's protocol: random 90/10 of 2023-02-05, 5 seeds (n={paper_protocol['n_test']}), x only", paper_protocol, "rmse_x")}
{fmt_row(f"5-fold contiguous blocks of 2023-02-05 (n={blocked['n_test']}), x only", blocked, "rmse_x")}

## Findings

- **Against the paper's figures (x only, another day):** CDM {x['cdm']:.4f} m (paper 0.0110),
  FDM {x['fdm']:.4f} m (0.0199), CVM {x['cvm']:.4f} m/s (0.0492). Pooled x+y: CDM
  {report['rmse']['cdm']['full']:.4f} m, FDM {report['rmse']['fdm']['full']:.4f} m, CVM {report['rmse']['cvm']['full']:.4f} m/s.
- **What limits the test day:** it commands 1.1-1.3 m/s ({int(np.sum(~in_range))} of {len(test)} samples), which the
  training day never does (0-1.0 m/s): the linear models extrapolate there and their errors are the largest
  (FDM by command, worst: {", ".join(f"{c} m/s {e:.4f} m (n={k})" for e, c, k in worst_cmd)}). Within the training range
  the test-day x errors are CDM {in_range_report['rmse_x']['cdm']['full']:.4f} m, FDM {in_range_report['rmse_x']['fdm']['full']:.4f} m,
  CVM {in_range_report['rmse_x']['cvm']['full']:.4f} m/s.
- **CVM:** the velocity the robot reports at a touchdown is one sample of a velocity that oscillates
  within each step: in steady trotting (same command at t-1 and t) the next touchdown's vx spreads by
  {spread_all:.4f} m/s (RMS of the per-command standard deviations) on the test day, about the CVM's
  x error within the training range ({in_range_report['rmse_x']['cvm']['full']:.4f} m/s). We reach the paper's 0.0492 m/s
  under none of our protocols; on the transitions-rich 2023-02-05 data the CVM x error is about 0.08 m/s
  (same-day protocols below). We cannot tell from the logs why the paper's is lower; its experiments
  took odometry from a motion-capture system, whose velocity may be smoother than the one logged here.
- **t-1 terms:** dropping them costs far less than in the paper (paper: CDM +75 %, FDM +104 %, CVM +140 %):
  test day {versus_linear(report['rmse'], 'no_history')}; test day within the training command range (x only)
  {versus_linear(in_range_report['rmse_x'], 'no_history')}; held-out blocks of the training day (x only)
  {versus_linear(blocked['rmse_x'], 'no_history')}.
  The test day is almost all steady trotting ({changes_test} command changes in {len(test)} steps, against
  {changes_train} in the training data), where v(t-1) ~ v(t) carries little. On its {int(transition_test.sum())} transition samples the
  FDM error is {tr_scores['full']['rmse']['fdm']:.4f} m with history and {tr_scores['no_history']['rmse']['fdm']:.4f} m without,
  CVM {tr_scores['full']['rmse']['cvm']:.4f} against {tr_scores['no_history']['rmse']['cvm']:.4f} m/s; on held-out blocks of
  the transitions day (x only) FDM {blocked['rmse_x']['fdm']['full']:.4f} against {blocked['rmse_x']['fdm']['no_history']:.4f} m,
  CVM {blocked['rmse_x']['cvm']['full']:.4f} against {blocked['rmse_x']['cvm']['no_history']:.4f} m/s.
  The history matters after command changes (the robot takes more than one step to reach a new command),
  which is where the planner changes commands. Worst linear ablation per model: test day
  {names(worst_ablation(report['rmse']))}; held-out blocks {names(worst_ablation(blocked['rmse_x']))}.
- **Feet:** dropping them costs, on the test day, {versus_linear(report['rmse'], 'no_feet')}; on held-out
  blocks of the training day (x only) {versus_linear(blocked['rmse_x'], 'no_feet')}. As in the paper the feet
  matter, least for the CDM on another day; the posture at touchdown shapes the next step.
- **Second order:** on another day it is worse than linear ({poly2_vs_linear(report['rmse'])}), and about
  equal within the training command range ({poly2_vs_linear(in_range_report['rmse_x'])}), but on held-out data of the
  training day it is better (random 90/10: {poly2_vs_linear(paper_protocol['rmse_x'])}; contiguous blocks:
  {poly2_vs_linear(blocked['rmse_x'])}). Its training error is lower (CDM {report['rmse_train']['cdm']['poly2']:.4f} against
  {report['rmse_train']['cdm']['full']:.4f} m): the quadratic terms capture real same-day curvature (mostly at the
  large transitions) but do not carry over to another day and extrapolate badly beyond 1.0 m/s. The paper's
  conclusion (linear beats second order) holds across days, not within one; we keep the linear model.
- **Mirror augmentation** (the original's; `quadstep fit --mirror`): x errors on the test day CDM
  {mirror_x['rmse']['cdm']['full']:.4f}, FDM {mirror_x['rmse']['fdm']['full']:.4f}, CVM {mirror_x['rmse']['cvm']['full']:.4f} (without: {x['cdm']:.4f}, {x['fdm']:.4f}, {x['cvm']:.4f}),
  y errors CDM {mirror_report['rmse_components']['cdm']['full']['dy_m']:.4f} m against {report['rmse_components']['cdm']['full']['dy_m']:.4f} m without: in the heading frame the real
  robot moves sideways (a real drift or an offset between odometry and IMU heading; mean CoM dy {float(np.mean(train.com_displacement_B[train.v_ref[:, 0] >= 0.5, 1])):.4f} m per step at 0.5 m/s and above), an asymmetry that
  mirroring averages away. The committed models are fitted without it.
- **Bayesian linear** matches the least-squares model (CDM {report['rmse']['cdm']['bayes']:.4f}, FDM
  {report['rmse']['fdm']['bayes']:.4f}, CVM {report['rmse']['cvm']['bayes']:.4f}) and adds a predictive standard deviation.
- **Where the errors are largest** (figures): the errors grow with the command (faster steps are longer and
  less repeatable) and are largest after large command changes. Out of fold on the transitions day, CVM by
  transition size, worst: {", ".join(f"{c} m/s {e:.4f} m/s (n={k})" for e, c, k in table1.worst(blocked_tables, "cvm", "by_transition", 3, min_n=20))};
  FDM: {", ".join(f"{c} m/s {e:.4f} m (n={k})" for e, c, k in table1.worst(blocked_tables, "fdm", "by_transition", 3, min_n=20))}.
  In the second figure, after large accelerations (+0.5 m/s and more) the history terms cut the CDM and FDM
  errors by up to a third, while after large decelerations (-0.7 m/s and beyond) the model without them is
  as good or better: one linear history term cannot fit both the robot's slow speed-up and its fast stop.
- **Constant inputs:** the logs hold only forward commands, so the vy and yaw-rate commands are constant
  (0) and left out of the fit: these models predict every lateral or yaw command as if it were 0
  (`MotionModelSet.untrained_inputs` lists them). They are forward-only models.

## Figures
Test day (2023-01-31), by command and by transition size (few transitions on that day):
![error on the test day](../figures/table1_real/model_error.png)

Training day (2023-02-05), out of fold over 5 contiguous blocks (1,094 command changes):
![error on held-out blocks of the transitions day](../figures/table1_real/model_error_transitions_day.png)
"""
    write_text_atomic(OUT + ".md", md)
    print(md)


if __name__ == "__main__":
    main()
