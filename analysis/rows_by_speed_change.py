"""The executed swing feet's error along the heading by the first footstep's speed change,
from the rows that analysis/unsafe_footholds.py writes (`--rows R`), one table per rows file.

    .venv/bin/python analysis/rows_by_speed_change.py --rows R1 [R2 ...] [--labels A B ...] \
        [--out analysis/results/NAME.md]

Per speed change bin (the first command's vx minus the CoM's forward speed when it was
planned, m/s): feet, the mean error along the heading (executed - predicted, m), its RMSE,
the share beyond 4 cm and the unsafe touchdowns.
"""

import argparse
import json
import os
import shlex
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))

BINS_MPS = ((-2.0, -0.3), (-0.3, -0.1), (-0.1, 0.1), (0.1, 0.3), (0.3, 2.0))


def table(rows):
    """Markdown lines of one rows file's table (all feet, then by speed change)."""
    dv = np.array([r["command_vx"] - r["com_vx"] for r in rows], float)
    along = np.array([r["error_along"] for r in rows], float)
    unsafe = np.array([r["unsafe"] for r in rows], bool)
    lines = ["| speed change (m/s) | feet | mean error along (m) | RMSE (m) | beyond 4 cm | "
             "unsafe touchdowns |", "| --- | --- | --- | --- | --- | --- |"]
    for label, k in [("all", np.ones(len(rows), bool))] + [
            (f"{lo:g} to {hi:g}", (dv >= lo) & (dv < hi)) for lo, hi in BINS_MPS]:
        e = along[k]
        if len(e) == 0:
            lines.append(f"| {label} | 0 | | | | |")
            continue
        lines.append(f"| {label} | {len(e)} | {np.mean(e):+.4f} | {np.sqrt(np.mean(e ** 2)):.4f} "
                     f"| {100 * np.mean(np.abs(e) > 0.04):.1f} % | {int(unsafe[k].sum())} |")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", nargs="+", required=True, metavar="R",
                        help="rows files of analysis/unsafe_footholds.py --rows")
    parser.add_argument("--labels", nargs="+", default=None, help="a name per rows file")
    parser.add_argument("--out", default=None, metavar="OUT.md", help="also write the tables here")
    args = parser.parse_args(argv)
    from quadstep.errors import UsageError
    from quadstep.files import check_output_file, write_text_atomic
    labels = args.labels or args.rows
    try:
        if len(labels) != len(args.rows):
            raise UsageError("--labels: give one per rows file")
        for path in args.rows:
            if not os.path.isfile(path):
                raise UsageError(f"--rows {path}: no such file")
        if args.out:
            check_output_file(args.out, "--out")
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    text = ["# Executed swing feet by the first footstep's speed change", "",
            "Produced by `.venv/bin/python analysis/rows_by_speed_change.py "
            + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
            + "`.", ""]
    for path, label in zip(args.rows, labels):
        with open(path) as f:
            rows = json.load(f)
        text += [f"## {label}", ""] + table(rows) + [""]
    out = "\n".join(text)
    print(out)
    if args.out:
        write_text_atomic(args.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
