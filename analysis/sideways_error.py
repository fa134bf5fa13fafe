"""Where the swing feet's error across the heading grows: a summary of the rows that
`analysis/unsafe_footholds.py --rows ROWS.json` writes (every executed swing foot).

    .venv/bin/python analysis/unsafe_footholds.py --terrains 60 --maps truth camera \
        --no-write --rows ROWS.json
    .venv/bin/python analysis/sideways_error.py ROWS.json

Prints |error across| of the swing feet and of the CoM (median, 90 %) by the time into the run
at which the footstep was planned, the same on level ground at vx > 0.9 m/s, by whether the
foot changes level, the signed mean of the CoM's error across (a bias to one side), and its
correlation with the CoM's sideways speed when the footstep was planned.
"""

import argparse
import json
import sys

import numpy as np

TIME_BINS_S = ((0.0, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, np.inf))
LEVEL_M = 0.02


def _quantiles(values) -> str:
    values = np.abs(np.asarray(values, dtype=float))
    if not len(values):
        return "n 0"
    return f"n {len(values)}, median {np.median(values):.3f}, 90 % {np.percentile(values, 90):.3f}"


def summary(rows) -> str:
    """The summary's lines for the rows (dicts as unsafe_footholds.one_run makes them)."""
    column = {key: np.array([np.nan if r[key] is None else r[key] for r in rows], dtype=float)
              for key in ("t", "error_across", "com_error_across", "com_vx", "com_vy",
                          "level_change")}
    t, feet, com = column["t"], column["error_across"], column["com_error_across"]
    level = np.abs(column["level_change"]) < LEVEL_M   # NaN (unknown) counts as a change
    fast_level = level & (column["com_vx"] > 0.9)
    lines = [f"{len(rows)} swing feet; |error across| (m) of the feet and of the CoM:"]
    for name, mask in [(f"planned at {lo:g}-{hi:g} s", (t >= lo) & (t < hi))
                       for lo, hi in TIME_BINS_S]:
        lines.append(f"  {name}: feet {_quantiles(feet[mask])}; CoM {_quantiles(com[mask])}")
    for lo, hi in TIME_BINS_S:
        mask = fast_level & (t >= lo) & (t < hi)
        lines.append(f"  level, vx > 0.9 m/s, planned at {lo:g}-{hi:g} s: feet "
                     f"{_quantiles(feet[mask])}")
    lines.append(f"  level (< {LEVEL_M * 100:.0f} cm): feet {_quantiles(feet[level])}; "
                 f"changing level: feet {_quantiles(feet[~level])}")
    lines.append(f"Signed mean of the CoM's error across: {np.mean(com):+.4f} m (+: left)")
    lines.append("Correlation of the CoM's error across with its vy when planned: "
                 f"{np.corrcoef(com, column['com_vy'])[0, 1]:+.2f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rows", metavar="ROWS.json",
                        help="the rows of `analysis/unsafe_footholds.py --rows`")
    args = parser.parse_args(argv)
    try:
        with open(args.rows) as f:
            rows = json.load(f)
    except (OSError, ValueError) as e:
        print(f"sideways_error.py: {args.rows}: cannot read the rows ({e})", file=sys.stderr)
        return 2
    if not isinstance(rows, list) or not rows:
        print(f"sideways_error.py: {args.rows}: no rows", file=sys.stderr)
        return 2
    print(summary(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
