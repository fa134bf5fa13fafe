"""Where the footholds' error comes from: the rows of analysis/unsafe_footholds.py, and the
linear models' residual by speed change on a collected dataset.

    .venv/bin/python analysis/unsafe_footholds.py ... --rows R.json     # first, per planner
    .venv/bin/python analysis/foothold_tail.py --rows A=R1.json B=R2.json \
        --residuals data/surrogate --out analysis/results/foothold_tail

For each rows file (LABEL=PATH): the swing feet's error across the heading (mean), the
error norm's median / 90 % / 99 %, the shares beyond 5 and 8 cm, how the CoM's error goes
with the foot's where the foot missed by more than 8 cm, and P(error > 8 cm) by the foot's
own and its swing partner's level change (at the predicted footholds). For --residuals: a
linear model per swing diagonal fitted on the whole dataset (least squares on the 20
inputs), its mean residual by the forward speed change dv = command vx - CoM vx, for the
swing feet's dx, the CoM's dx and the next forward speed.
"""

import argparse
import collections
import json
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))

BIG_M = 0.08
LEVEL_M = 0.01
STEP_M = 0.03
DV_BINS = (-2.0, -0.85, -0.5, -0.2, 0.2, 0.5, 0.85, 2.0)


def _column(rows, key):
    return np.array([np.nan if r[key] is None else r[key] for r in rows], float)


def error_summary(rows):
    """One row of the error table (plain values)."""
    along, across = _column(rows, "error_along"), _column(rows, "error_across")
    norm = np.hypot(along, across)
    com = np.hypot(_column(rows, "com_error_along"), _column(rows, "com_error_across"))
    big = norm > BIG_M
    return {"feet": len(rows), "across_mean_m": float(np.mean(across)),
            "norm_q50_q90_q99_m": [float(np.percentile(norm, q)) for q in (50, 90, 99)],
            "beyond_5cm": float(np.mean(norm > 0.05)), "beyond_8cm": float(np.mean(big)),
            "com_foot_across_correlation": float(np.corrcoef(
                _column(rows, "com_error_across"), across)[0, 1]),
            "com_error_median_m": {"foot beyond 8 cm": float(np.median(com[big])),
                                   "else": float(np.median(com[~big]))}}


def by_partner(rows):
    """P(error > 8 cm) per swing foot by its own and its partner's level change."""
    pairs = collections.defaultdict(list)
    for r in rows:
        pairs[(r["name"], r["map"], r["t"])].append(r)
    own, other, big = [], [], []
    for pair in pairs.values():
        if len(pair) != 2:
            continue
        for a, b in ((pair[0], pair[1]), (pair[1], pair[0])):
            if a["level_change"] is None or b["level_change"] is None:
                continue
            own.append(a["level_change"])
            other.append(b["level_change"])
            big.append(np.hypot(a["error_along"], a["error_across"]) > BIG_M)
    own, other, big = np.array(own), np.array(other), np.array(big)
    level = lambda h: np.abs(h) < LEVEL_M  # noqa: E731
    classes = {"both level": level(own) & level(other),
               "level, the other steps down": level(own) & (other < -STEP_M),
               "down, the other level": (own < -STEP_M) & level(other),
               "both step down": (own < -STEP_M) & (other < -STEP_M),
               "steps up": own > STEP_M}
    return {name: {"feet": int(m.sum()), "beyond_8cm": float(np.mean(big[m])) if m.any() else None}
            for name, m in classes.items()}


def speed_change_residuals(folder):
    """Mean residual of a per-diagonal linear fit by forward speed change bin."""
    from quadstep.motion_models import read_dataset
    data = read_dataset(folder)
    X = np.column_stack([np.ones(len(data)), data.inputs])
    targets = {"swing feet dx (m)": data.swing_foot_displacement_B[:, 0],
               "CoM dx (m)": data.com_displacement_B[:, 0],
               "next vx (m/s)": data.v_com_next_B[:, 0]}
    dv = data.v_ref[:, 0] - data.v_com_B[:, 0]
    out = {}
    for name, y in targets.items():
        residual = np.empty(len(y))
        for d in (0, 1):
            m = data.swing_diagonal == d
            coef, *_ = np.linalg.lstsq(X[m], y[m], rcond=None)
            residual[m] = y[m] - X[m] @ coef
        out[name] = [{"bin": [lo, hi], "n": int(np.sum((dv >= lo) & (dv < hi))),
                      "mean": float(np.mean(residual[(dv >= lo) & (dv < hi)]))}
                     for lo, hi in zip(DV_BINS[:-1], DV_BINS[1:])]
    return out


def markdown(command, errors, partners, residuals):
    lines = ["# The footholds' error and its tail", "", f"Produced by `{command}`.", ""]
    if errors:
        lines += ["| rows | swing feet | across, mean (m) | norm median / 90 % / 99 % (m) | "
                  "beyond 5 cm | beyond 8 cm | CoM-foot correlation across | CoM error median, "
                  "foot beyond 8 cm / else (m) |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for label, e in errors.items():
            q = e["norm_q50_q90_q99_m"]
            c = e["com_error_median_m"]
            lines.append(f"| {label} | {e['feet']} | {e['across_mean_m']:+.4f} | {q[0]:.3f} / "
                         f"{q[1]:.3f} / {q[2]:.3f} | {100 * e['beyond_5cm']:.1f} % | "
                         f"{100 * e['beyond_8cm']:.1f} % | {e['com_foot_across_correlation']:.2f} | "
                         f"{c['foot beyond 8 cm']:.3f} / {c['else']:.3f} |")
        lines += ["", "P(error > 8 cm) per swing foot by its own and its partner's level change "
                  f"(level: within {LEVEL_M} m; a step: beyond {STEP_M} m):", "",
                  "| rows | " + " | ".join(next(iter(partners.values()))) + " |",
                  "| --- |" + " --- |" * len(next(iter(partners.values())))]
        for label, p in partners.items():
            lines.append(f"| {label} | " + " | ".join(
                "-" if v["beyond_8cm"] is None else f"{100 * v['beyond_8cm']:.1f} % (n {v['feet']})"
                for v in p.values()) + " |")
    if residuals:
        lines += ["", "Mean residual of a linear model per swing diagonal, by dv = command vx - "
                  "CoM vx (m/s):", "", "| quantity | " + " | ".join(
                      f"[{b['bin'][0]}, {b['bin'][1]})" for b in next(iter(residuals.values())))
                  + " |", "| --- |" + " --- |" * (len(DV_BINS) - 1)]
        for name, bins in residuals.items():
            lines.append(f"| {name} | " + " | ".join(f"{b['mean']:+.4f} (n {b['n']})" for b in bins)
                         + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", nargs="*", default=[], metavar="LABEL=PATH",
                        help="analysis/unsafe_footholds.py --rows files, each with a label")
    parser.add_argument("--residuals", default=None, metavar="DATASET",
                        help="a footstep dataset folder (e.g. data/surrogate)")
    parser.add_argument("--out", default=None, metavar="PATH",
                        help="write PATH.md and PATH.json (default: print only)")
    args = parser.parse_args(argv)
    files = {}
    for item in args.rows:
        label, sep, path = item.partition("=")
        if not sep or not label:
            parser.error(f"--rows {item!r}: give LABEL=PATH")
        if not os.path.isfile(path):
            parser.error(f"--rows {item!r}: no such file {path}")
        files[label] = path
    if args.residuals and not os.path.isdir(args.residuals):
        parser.error(f"--residuals {args.residuals}: no such folder")
    if not files and not args.residuals:
        parser.error("give --rows, --residuals or both")
    if args.out:
        from quadstep.files import check_output_file
        for ext in (".md", ".json"):
            check_output_file(args.out + ext, "--out")
    errors, partners = {}, {}
    for label, path in files.items():
        with open(path) as f:
            rows = json.load(f)
        errors[label], partners[label] = error_summary(rows), by_partner(rows)
    residuals = speed_change_residuals(args.residuals) if args.residuals else {}
    def shown(path):
        # Inside the repository relative to it; a rows file elsewhere by its name.
        path = os.path.abspath(path)
        inside = os.path.commonpath([path, ROOT]) == ROOT
        return os.path.relpath(path, ROOT) if inside else os.path.basename(path)
    command = (".venv/bin/python analysis/foothold_tail.py"
               + (" --rows " + " ".join(f"{k}={shown(v)}" for k, v in files.items())
                  if files else "")
               + (f" --residuals {shown(args.residuals)}" if args.residuals else "")
               + (f" --out {shown(args.out)}" if args.out else ""))
    text = markdown(command, errors, partners, residuals)
    print(text)
    if args.out:
        from quadstep.files import write_json_atomic, write_text_atomic
        write_json_atomic(args.out + ".json", {"errors": errors, "by_partner": partners,
                                               "speed_change_residuals": residuals})
        write_text_atomic(args.out + ".md", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
