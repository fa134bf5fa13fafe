"""Table I: RMSE of the committed motion models and their ablations on held-out data.

Re-scores the committed model set (numpy prediction from its JSON) on its test samples,
checks that this equals the `fit --report` stored with the models, and writes

  <out>.json   the `fit --report` JSON of the committed models (contract shape, plus extras)
  <out>.md     the table beside the paper's Table I, and where the errors are largest
  <figure>     RMSE by command and by transition size (full model against no_history)

Usage (from the repository root):
  python analysis/table1.py --models models/motion/surrogate --data data/surrogate \
      --out analysis/results/table1 --figure analysis/figures/table1/model_error.png
  (add --test DIR when the models were fitted with a separate test dataset; --refit to run
  `quadstep fit` first)

The test samples are the --test dataset, or else the held-out runs named in the models'
report (`test_runs`). Definitions of the errors: src/quadstep/motion_models/score.py.
"""

import argparse
import json
import os
import sys

import numpy as np

from quadstep.files import write_json_atomic, write_text_atomic
from quadstep.motion_models import MotionModelSet, read_dataset
from quadstep.motion_models.score import prediction_errors, score
from quadstep.scenario import VARIANTS

# The paper's Table I (real Aliengo; its models predicted x only).
PAPER = {"cdm": {"full": 0.0110, "no_history": 0.0193, "no_feet": 0.0115, "poly2": 0.0116},
         "fdm": {"full": 0.0199, "no_history": 0.0406, "no_feet": 0.0252, "poly2": 0.0249},
         "cvm": {"full": 0.0492, "no_history": 0.118, "no_feet": 0.0540, "poly2": 0.0610}}
UNITS = {"cdm": "m", "fdm": "m", "cvm": "m/s"}
X_COMPONENT = {"cdm": "dx_m", "fdm": "dx_m", "cvm": "vx_mps"}
VARIANT_LABEL = {"full": "linear (paper's input)", "no_history": "w/o v(t-1) terms",
                 "no_feet": "w/o feet", "poly2": "2nd order", "bayes": "Bayesian linear",
                 "hinged": "linear + speed-change hinges (ours)"}


def variants_of(report):
    """The variants a model set's report scores, in VARIANTS order (a set fitted before a
    variant existed lacks it)."""
    return [v for v in VARIANTS if v in report["rmse"]["cdm"]]


def test_samples(models_dir, data_dir, test_dir=None):
    """The samples the committed models were tested on."""
    meta = json.load(open(os.path.join(models_dir, "meta.json")))
    if test_dir:
        test = read_dataset(test_dir)
        if test.sha256 != meta.get("test_dataset_sha256"):
            print(f"note: {test_dir} is not the dataset the models were tested on", file=sys.stderr)
        return test, meta
    data = read_dataset(data_dir)
    runs = meta["report"].get("test_runs")
    if not runs:
        raise SystemExit(f"{models_dir}: the report names no held-out runs; pass --test")
    return data.subset(np.isin(data.run_id, runs)), meta


def rescore(models_dir, test, variants=VARIANTS):
    """fit --report shaped dict from scoring each variant of the committed models on `test`."""
    rmse, mae, components = ({n: {} for n in UNITS} for _ in range(3))
    for variant in variants:
        result = score(MotionModelSet.load(models_dir, variant), test)
        for n in UNITS:
            rmse[n][variant] = result["rmse"][n]
            mae[n][variant] = result["mae"][n]
            components[n][variant] = result["components"]["rmse"][n]
    return rmse, mae, components


def breakdown(models_dir, data, variants=("full", "no_history")):
    """RMSE of each model by command v_ref(t) x and by transition size v_ref(t) - v_ref_prev(t) x."""
    errors = {v: prediction_errors(MotionModelSet.load(models_dir, v), data) for v in variants}
    return breakdown_errors(errors, data)


def breakdown_errors(errors, data):
    """As `breakdown`, from per-sample errors {variant: prediction_errors(...)} aligned with `data`."""
    out = {"by_command": {}, "by_transition": {}}
    command = np.round(data.v_ref[:, 0], 3)
    step = np.round(data.v_ref[:, 0] - data.v_ref_prev[:, 0], 1)
    for variant, e in errors.items():
        per_sample = {"cdm": np.mean(e["cdm"][:, :2] ** 2, axis=1), "fdm": np.mean(e["fdm"] ** 2, axis=(1, 2)),
                      "cvm": np.mean(e["cvm"][:, :2] ** 2, axis=1)}
        for key, values in (("by_command", command), ("by_transition", step)):
            table = {}
            for v in np.unique(values):
                mask = values == v
                table[f"{v:g}"] = {"n": int(mask.sum()),
                                   **{n: float(np.sqrt(per_sample[n][mask].mean())) for n in UNITS}}
            out[key][variant] = table
    return out


def plot_breakdown(tables, path, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
    for row, key in enumerate(("by_command", "by_transition")):
        for col, n in enumerate(UNITS):
            ax = axes[row, col]
            for variant, style in (("full", "o-"), ("no_history", "s--")):
                if variant not in tables[key]:
                    continue
                t = tables[key][variant]
                xs = np.array([float(k) for k in t])
                order = np.argsort(xs)
                ys = np.array([t[k][n] for k in t])
                ax.plot(xs[order], ys[order], style, ms=4, label=VARIANT_LABEL[variant])
            if key == "by_transition":
                t = tables[key]["full"]
                ax2 = ax.twinx()
                xs = np.array([float(k) for k in t])
                ax2.bar(xs, [t[k]["n"] for k in t], width=0.07, alpha=0.15, color="k")
                ax2.set_ylabel("samples", fontsize=8)
                ax2.set_yscale("log")
            ax.set_xlabel("command v_ref(t) x (m/s)" if key == "by_command" else "transition v_ref(t) - v_ref(t-1), x (m/s)")
            ax.set_ylabel(f"{n.upper()} RMSE ({UNITS[n]})")
            ax.grid(alpha=0.3)
            if row == 0 and col == 0:
                ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def worst(tables, n="fdm", key="by_command", k=3, min_n=10):
    t = tables[key]["full"]
    rows = sorted(((v["fdm" if n is None else n], c, v["n"]) for c, v in t.items() if v["n"] >= min_n), reverse=True)
    return rows[:k]


def markdown_table(report, paper=True):
    lines = ["| model | variant | ours: RMSE (x, y pooled) | ours: x only | paper's Table I (x) |",
             "| --- | --- | ---: | ---: | ---: |"]
    for n in UNITS:
        for variant in variants_of(report):
            p = PAPER[n].get(variant) if paper else None
            lines.append(f"| {n.upper()} ({UNITS[n]}) | {VARIANT_LABEL[variant]} | {report['rmse'][n][variant]:.4f} | "
                         f"{report['rmse_components'][n][variant][X_COMPONENT[n]]:.4f} | "
                         f"{'-' if p is None else f'{p:.4g}'} |")
    return "\n".join(lines)


def findings(report):
    """Plain statements of the ablation ordering (the paper: no_history worst, then no_feet, poly2 >= linear)."""
    out = []
    for n in UNITS:
        r = report["rmse"][n]
        full = r["full"]
        parts = [f"{VARIANT_LABEL[v]} {100 * (r[v] / full - 1):+.0f} %" for v in ("no_history", "no_feet", "poly2")]
        worst_v = max(("no_history", "no_feet", "poly2"), key=lambda v: r[v])
        out.append(f"- {n.upper()}: against the linear model ({full:.4f} {UNITS[n]}): " + ", ".join(parts)
                   + f"; worst ablation: {VARIANT_LABEL[worst_v]}.")
    return "\n".join(out)


def build(models_dir, data_dir, test_dir, out, figure, title, refit=False, pooled=False):
    if refit:
        from quadstep.cli import main
        argv = (["fit", "--data", data_dir, "--out", models_dir, "--force"]
                + (["--test", test_dir] if test_dir else []) + (["--pooled"] if pooled else []))
        if main(argv) != 0:
            raise SystemExit("fit failed")
    test, meta = test_samples(models_dir, data_dir, test_dir)
    stored = meta["report"]
    rmse, mae, components = rescore(models_dir, test, variants_of(stored))
    for n in UNITS:
        for v in variants_of(stored):
            if not np.isclose(rmse[n][v], stored["rmse"][n][v], rtol=1e-9, atol=1e-12):
                raise SystemExit(f"committed {n}/{v} scores {rmse[n][v]} but its report says {stored['rmse'][n][v]}")
    report = dict(stored)
    report.update(rmse=rmse, mae=mae, rmse_components=components)
    tables = breakdown(models_dir, test)
    report["breakdown_test"] = tables
    plot_breakdown(tables, figure, title)
    write_json_atomic(out + ".json", report)
    return report, tables, test


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--models", required=True)
    parser.add_argument("--data", required=True, help="the training dataset")
    parser.add_argument("--test", default=None, help="separate test dataset, if the models used one")
    parser.add_argument("--out", default="analysis/results/table1", help="output path without extension")
    parser.add_argument("--figure", default="analysis/figures/table1/model_error.png")
    parser.add_argument("--refit", action="store_true", help="run `quadstep fit` first")
    args = parser.parse_args(argv)
    command = "python analysis/table1.py " + " ".join(sys.argv[1:] if argv is None else argv)
    report, tables, _ = build(args.models, args.data, args.test, args.out, args.figure,
                              f"motion-model error on the test samples ({args.models})", args.refit)
    worst_rows = worst(tables, "fdm")
    md = [f"# Table I: motion-model RMSE on held-out data ({args.models})", "",
          f"Produced by `{command}`.", "",
          f"Train {report['n_train']} samples, test {report['n_test']} ({report['split']}). "
          "CDM and CVM errors pool the x and y components, FDM pools x and y of both swinging feet; "
          "the paper's models predicted x only, so the x-only column is the closer comparison.", "",
          markdown_table(report), "", "## Ablations", "", findings(report), "",
          f"## Where the linear models are worst ([figure]({os.path.relpath(args.figure, os.path.dirname(args.out))}))", "",
          "FDM RMSE by command, worst: " + ", ".join(f"{c} m/s: {e:.4f} m (n={k})" for e, c, k in worst_rows) + "."]
    write_text_atomic(args.out + ".md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
