"""`quadstep fit [--data DIR] [--test DIR] [--out DIR] [--report OUT.json]`: fit the motion models."""

import argparse
import json
import os
import shutil

from quadstep.files import make_folder_beside, replace_folder_atomically
from quadstep.scenario import VARIANTS

DEFAULT_DATA = os.path.join("data", "surrogate")
# Beside the working directory's other outputs, never onto the committed model sets.
DEFAULT_OUT = os.path.join("out", "models")
# The files that make a folder a model set.
MODEL_SET_FILES = ("meta.json", "cdm.json", "fdm.json", "cvm.json")


def add_arguments(parser):
    parser.add_argument("--data", default=None, metavar="DIR",
                        help=f"training dataset folder (default: <project>/{DEFAULT_DATA})")
    parser.add_argument("--test", default=None, metavar="DIR",
                        help="a separate test dataset (e.g. another day); default: hold out whole runs of --data")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help=f"model-set folder to write (default: {DEFAULT_OUT}, in the "
                             f"working directory)")
    parser.add_argument("--force", action="store_true",
                        help="replace the model set already in --out (e.g. a committed one)")
    parser.add_argument("--report", default=None, metavar="OUT.json", help="write the Table I style report here (default: none)")
    parser.add_argument("--test-fraction", type=float, default=0.2,
                        help="fraction of samples in held-out runs when --test is not given (default 0.2)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the held-out run draw (default 0)")
    parser.add_argument("--mirror", action="store_true",
                        help="also train on the left-right mirror image of every training sample")
    parser.add_argument("--ridge-alpha", type=float, default=None, metavar="ALPHA",
                        help="fit the linear variants by ridge regression on standardised inputs with this "
                             "penalty (default: least squares); recorded in meta.json's fit_options")
    parser.add_argument("--drop-inputs", default="", metavar="NAME,...",
                        help="comma-separated input columns no model uses (default none); recorded in "
                             "meta.json's fit_options")
    parser.add_argument("--pooled", action="store_true",
                        help="one model for both swing diagonals, as the paper's (default: one "
                             "per diagonal, which predicts a trot's sideways sway)")


def format_report(report):
    lines = [f"train {report['n_train']} samples, test {report['n_test']} ({report['split']})",
             "RMSE      " + "".join(f"{v:>12}" for v in VARIANTS)]
    for name, unit in report["units"].items():
        lines.append(f"{name} ({unit})".ljust(10) + "".join(f"{report['rmse'][name][v]:12.4f}" for v in VARIANTS))
    return "\n".join(lines)


def check_model_set_output(path, flag="--out", force=False, make_parent=False):
    """Before the work: UsageError (exit 2) unless a model set can be written at `path`
    without replacing an existing model set (that takes `force`) or anything else."""
    from quadstep.files import check_replaceable_folder
    check_replaceable_folder(path, flag, what="model set", markers=MODEL_SET_FILES,
                             force=force, make_parent=make_parent)


def write_model_set(out, documents):
    """Writes cdm/fdm/cvm/meta .json atomically (a temporary folder renamed into place)."""
    out = os.path.abspath(out)
    tmp = make_folder_beside(out)
    try:
        for name, document in documents.items():
            with open(os.path.join(tmp, f"{name}.json"), "w") as f:
                json.dump(document, f, indent=1)
                f.write("\n")
        replace_folder_atomically(tmp, out, keep_other_files=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def run(args: argparse.Namespace) -> int:
    from quadstep import resource_path
    from quadstep.errors import UsageError
    from quadstep.files import JsonOutput, Output, check_output_file, write_outputs
    from quadstep.motion_models.dataset import read_dataset
    from quadstep.motion_models.fitting import fit_model_set
    data_dir = args.data or resource_path(DEFAULT_DATA)
    out = args.out or DEFAULT_OUT
    if not 0 < args.test_fraction < 1:
        raise UsageError(f"--test-fraction must be in (0, 1), got {args.test_fraction}")
    check_model_set_output(out, "--out", force=args.force, make_parent=args.out is None)
    if args.report:
        check_output_file(args.report, "--report")
    train = read_dataset(data_dir)
    test = read_dataset(args.test) if args.test else None
    drop_inputs = tuple(n.strip() for n in (getattr(args, "drop_inputs", "") or "").split(",") if n.strip())
    documents, report = fit_model_set(train, test, test_fraction=args.test_fraction, seed=args.seed, mirror=args.mirror,
                                      ridge_alpha=getattr(args, "ridge_alpha", None), drop_inputs=drop_inputs,
                                      per_diagonal=not args.pooled)
    outputs = [Output("--out", out, lambda path: write_model_set(path, documents))]
    if args.report:
        outputs.append(JsonOutput("--report", args.report, report))
    write_outputs(outputs)
    print(format_report(report))
    print(f"wrote {out}" + (f" and {args.report}" if args.report else ""))
    return 0
