"""`quadstep fit [--data DIR] [--test DIR] [--out DIR] [--report OUT.json]`: fit the motion models."""

import argparse
import json
import os
import shutil
import tempfile

from quadstep.files import replace_folder_atomically
from quadstep.scenario import VARIANTS

DEFAULT_DATA = os.path.join("data", "surrogate")
DEFAULT_OUT = os.path.join("models", "motion", "surrogate")


def add_arguments(parser):
    parser.add_argument("--data", default=None, metavar="DIR",
                        help=f"training dataset folder (default: <project>/{DEFAULT_DATA})")
    parser.add_argument("--test", default=None, metavar="DIR",
                        help="a separate test dataset (e.g. another day); default: hold out whole runs of --data")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help=f"model-set folder to write (default: <project>/{DEFAULT_OUT})")
    parser.add_argument("--report", default=None, metavar="OUT.json", help="write the Table I style report here")
    parser.add_argument("--test-fraction", type=float, default=0.2,
                        help="fraction of samples in held-out runs when --test is not given (default 0.2)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the held-out run draw (default 0)")
    parser.add_argument("--mirror", action="store_true",
                        help="also train on the left-right mirror image of every training sample")


def format_report(report):
    lines = [f"train {report['n_train']} samples, test {report['n_test']} ({report['split']})",
             "RMSE      " + "".join(f"{v:>12}" for v in VARIANTS)]
    for name, unit in report["units"].items():
        lines.append(f"{name} ({unit})".ljust(10) + "".join(f"{report['rmse'][name][v]:12.4f}" for v in VARIANTS))
    return "\n".join(lines)


def write_model_set(out, documents):
    """Writes cdm/fdm/cvm/meta .json atomically (a temporary folder renamed into place)."""
    out = os.path.abspath(out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    tmp = tempfile.mkdtemp(dir=os.path.dirname(out), prefix=".tmp-" + os.path.basename(out))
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
    from quadstep.files import check_writable, write_json_atomic
    from quadstep.errors import UsageError
    from quadstep.motion_models.dataset import read_dataset
    from quadstep.motion_models.fitting import fit_model_set
    data_dir = args.data or resource_path(DEFAULT_DATA)
    out = args.out or resource_path(DEFAULT_OUT)
    if not 0 < args.test_fraction < 1:
        raise UsageError(f"--test-fraction must be in (0, 1), got {args.test_fraction}")
    if args.report:
        check_writable(args.report)
    train = read_dataset(data_dir)
    test = read_dataset(args.test) if args.test else None
    documents, report = fit_model_set(train, test, test_fraction=args.test_fraction, seed=args.seed, mirror=args.mirror)
    write_model_set(out, documents)
    if args.report:
        write_json_atomic(args.report, report)
    print(format_report(report))
    print(f"wrote {out}" + (f" and {args.report}" if args.report else ""))
    return 0
