"""How far swing feet land short of the planner's prediction, against the speed change, and
the foothold error model's shortfall fitted to it: analysis/results/response_shortfall.{md,json}.

    .venv/bin/python analysis/unsafe_footholds.py --terrains 60 --first-seed 0 \\
        --maps truth camera --workers 2 --no-write --rows R0
    .venv/bin/python analysis/unsafe_footholds.py --terrains 60 --first-seed 60 \\
        --maps truth camera --workers 2 --no-write --rows R60
    .venv/bin/python analysis/response_shortfall.py --rows R0 R60 [--write-models DIR]

The rows are analysis/unsafe_footholds.py's, one per executed swing foot of the benchmark's
tuning seeds: the first footstep of each plan against where its feet touched down. The error
along the heading, counted against the speed change (command vx minus CoM vx: short when
speeding up, long when slowing down), is the shortfall (motion_models/foothold_error.py). It
fits the shortfall's scale on the even-seeded terrains and checks it on the odd-seeded ones
(the share of feet more than 4, 6 and 8 cm short, observed against predicted, by speed
change, with the other side's share beside it), then fits it on every row; --write-models
adds that fit to DIR's foothold_error.json (its other coefficients unchanged).
"""

import argparse
import dataclasses as dc
import json
import os
import shlex
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
DISTANCES_M = (0.04, 0.06, 0.08)
BINS_MPS = ((0.0, 0.15), (0.15, 0.3), (0.3, 0.5), (0.5, np.inf))
LEVEL_M = 0.02      # a swing pair whose larger level change is above this changes level
SWAY_FAST_MPS = 0.3  # the held-out check of the sway: feet that began faster sideways (m/s)


def load_rows(files):
    """(seed, speed change, error along, error across, the swing pair's level change, the
    error model's features (n, 8)) arrays of the rows in the files (no yaw-rate command: the
    benchmark's action set has none). A row's partner is the other foot of its footstep
    (the same run, map and time)."""
    from quadstep.motion_models.foothold_error import (error_features, lateral_feature,
                                                       pair_level_change)
    rows = []
    for name in files:
        with open(name) as f:
            rows += json.load(f)
    seed = np.array([int(r["name"].rsplit("_", 1)[1]) for r in rows])
    dv = np.array([r["command_vx"] - r["com_vx"] for r in rows], float)
    along = np.array([r["error_along"] for r in rows], float)
    across = np.array([r["error_across"] for r in rows], float)
    level = np.array([r["level_change"] if r["level_change"] is not None else np.nan
                      for r in rows], float)
    footsteps = {}
    for k, r in enumerate(rows):
        footsteps.setdefault((r["name"], r["map"], r["t"]), []).append(k)
    partner = level.copy()              # a foot without a partner row: its own
    for pair in footsteps.values():
        if len(pair) == 2:
            partner[pair[0]], partner[pair[1]] = level[pair[1]], level[pair[0]]
    # Rows written before they kept the previous command count this one alone.
    now = np.array([r["command_vy"] for r in rows], float)
    before = np.array([r.get("previous_command_vy", 0.0) for r in rows], float)
    lateral = lateral_feature(now, before)
    com_vy = np.array([r["com_vy"] for r in rows], float)
    unsafe = np.array([bool(r["unsafe"]) for r in rows])
    kind = np.where(now != 0, "this footstep", np.where(before != 0, "the footstep before only",
                                                         "neither"))
    # Each row's footstep in its run: 2 for the one planned at the first touchdown (the run's
    # first footstep, planned standing, has no touchdown before it and no row).
    times = {}
    for r in rows:
        times.setdefault((r["name"], r["map"]), set()).add(r["t"])
    rank = {key: {t: k for k, t in enumerate(sorted(ts))} for key, ts in times.items()}
    footstep = np.array([2 + rank[(r["name"], r["map"])][r["t"]] for r in rows])
    return (seed, dv, along, across, pair_level_change(level, partner),
            error_features(dv, level, lateral, np.zeros(len(dv)), com_vy), unsafe, kind,
            footstep)


def by_footstep(footstep, along, unsafe) -> list:
    """The error along the heading of the run's first footsteps (2, 3, 4) and the rest:
    feet, mean and median error along (m), unsafe touchdowns."""
    out = []
    for label, m in (("2", footstep == 2), ("3", footstep == 3), ("4", footstep == 4),
                     ("5 and later", footstep >= 5)):
        if m.any():
            out.append(dict(footstep=label, feet=int(m.sum()), mean_m=float(along[m].mean()),
                            median_m=float(np.median(along[m])), unsafe=int(unsafe[m].sum())))
    return out


SWAY_BINS_MPS = (0.0, 0.1, 0.2, 0.3, 0.4, np.inf)


def by_sway(com_vy, along, across, unsafe) -> list:
    """By the CoM's sideways speed when the footstep began (|vy| bins): feet, unsafe
    touchdowns and their share, the median error norm and its share beyond 4 cm."""
    speed, norm = np.abs(com_vy), np.hypot(along, across)
    out = []
    for lo, hi in zip(SWAY_BINS_MPS[:-1], SWAY_BINS_MPS[1:]):
        m = (speed >= lo) & (speed < hi)
        if m.any():
            out.append(dict(low=lo, high=None if not np.isfinite(hi) else hi, feet=int(m.sum()),
                            unsafe=int(unsafe[m].sum()), unsafe_share=float(unsafe[m].mean()),
                            median_norm_m=float(np.median(norm[m])),
                            beyond_4cm=float(np.mean(norm[m] > 0.04))))
    return out


def across_by_lateral(across, unsafe, kind) -> list:
    """The error across the heading by where the lateral command was (this footstep, only
    the one before, neither): feet, median |error| and the shares beyond DISTANCES_M."""
    out = []
    for label in ("neither", "this footstep", "the footstep before only"):
        m = kind == label
        if m.any():
            out.append(dict(lateral_command=label, feet=int(m.sum()),
                            unsafe=int(unsafe[m].sum()),
                            median_m=float(np.median(np.abs(across[m]))),
                            beyond=[float(np.mean(np.abs(across[m]) > d)) for d in DISTANCES_M]))
    return out


def unsafe_against_the_speed_change(dv, along, unsafe) -> dict:
    """Of the unsafe touchdowns: how many erred along the heading against the speed change
    by more than 2 cm, and, speeding up / slowing down by more than 0.15 m/s, how many and how
    far (m) short / long those landed."""
    from quadstep.motion_models.foothold_error import shortfall
    short = shortfall(dv, along)
    out = dict(unsafe=int(unsafe.sum()), against=int(np.sum(unsafe & (short > 0.02))))
    for label, m in (("speeding_up", unsafe & (dv > 0.15)), ("slowing_down", unsafe & (dv < -0.15))):
        against = m & (short > 0)
        out[label] = dict(touchdowns=int(m.sum()), against=int(against.sum()),
                          range_m=[float(short[against].min()), float(short[against].max())]
                          if against.any() else None)
    return out


def core_calibration(model, features, across):
    """The share of feet whose error across the heading exceeds each of DISTANCES_M,
    observed against the core's prediction (one side: half of `beyond`)."""
    return [dict(distance_m=d, observed=float(np.mean(np.abs(across) > d)),
                 predicted=float(np.mean(model.beyond(features, d))))
            for d in DISTANCES_M]


def calibration(model, dv, along, level):
    """Per swing pair (on its own level or changing level by more than 2 cm), direction and
    speed-change bin: feet, and the observed and predicted shares short by more than each of
    DISTANCES_M, with the observed share long by as much."""
    from quadstep.motion_models.foothold_error import shortfall
    short = shortfall(dv, along)
    table = []
    for pair, on_pair in (("level", level <= LEVEL_M), ("changes level", level > LEVEL_M)):
        for sign, label in ((1, "speeding up"), (-1, "slowing down")):
            for lo, hi in BINS_MPS:
                m = (on_pair & (np.abs(dv) >= lo) & (np.abs(dv) < hi)
                     & ((dv >= 0) if sign > 0 else (dv < 0)))
                if m.sum() == 0:
                    continue
                table.append(dict(
                    pair=pair, direction=label, low=lo, high=hi, feet=int(m.sum()),
                    observed=[float(np.mean(short[m] > d)) for d in DISTANCES_M],
                    predicted=[float(np.mean(model.shortfall_beyond(dv[m], d, level[m])))
                               for d in DISTANCES_M],
                    other_side=[float(np.mean(-short[m] > d)) for d in DISTANCES_M]))
    return table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", nargs="+", required=True, metavar="JSON",
                        help="rows of analysis/unsafe_footholds.py --rows")
    parser.add_argument("--models", default=os.path.join("models", "motion", "surrogate"),
                        metavar="DIR", help="the model set whose error model gets the fit")
    parser.add_argument("--write-models", default=None, metavar="DIR",
                        help="write the model set's error model, with the shortfall, into DIR")
    parser.add_argument("--fit-core", action="store_true",
                        help="also refit the error's symmetric core on the rows (Laplace tail)")
    parser.add_argument("--level-only", action="store_true",
                        help="the shortfall's level-change terms alone (none on a pair's own level)")
    parser.add_argument("--speed-only", action="store_true",
                        help="the shortfall's speed-change terms alone (the same at every level "
                             "change)")
    parser.add_argument("--fit-lateral", action="store_true",
                        help="also fit the error's lateral coefficient on the rows (the lateral "
                             "command of the footstep or the one before it), the other core "
                             "coefficients kept")
    parser.add_argument("--fit-sway", action="store_true",
                        help="also fit the error's sway coefficient on the rows (the CoM's "
                             "sideways speed, squared, when the footstep begins), the other core "
                             "coefficients kept (jointly with --fit-lateral's)")
    parser.add_argument("--no-shortfall", action="store_true",
                        help="--write-models writes the error model without a shortfall (the "
                             "refitted core terms only); the shortfall is still fitted and "
                             "reported")
    parser.add_argument("--name", default="response_shortfall")
    parser.add_argument("--no-write", action="store_true", help="print, write no results")
    args = parser.parse_args(argv)

    from quadstep.errors import UsageError
    from quadstep.motion_models.foothold_error import (FEATURES, SHORTFALL_FEATURES,
                                                       FootholdErrorModel)
    # The options as given, in the order the command line is written.
    options = [flag for flag, on in (("--fit-core", args.fit_core),
                                     ("--level-only", args.level_only),
                                     ("--speed-only", args.speed_only),
                                     ("--fit-lateral", args.fit_lateral),
                                     ("--fit-sway", args.fit_sway),
                                     ("--no-shortfall", args.no_shortfall)) if on]
    if args.level_only and args.speed_only:
        print("error: --level-only and --speed-only exclude each other", file=sys.stderr)
        return 2
    for name in args.rows:
        if not os.path.isfile(name):
            print(f"error: --rows {name}: no such file", file=sys.stderr)
            return 2
    if args.write_models is not None and not os.path.isdir(args.write_models):
        print(f"error: --write-models {args.write_models}: not a directory", file=sys.stderr)
        return 2
    try:
        base = FootholdErrorModel.load(args.models)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if base is None:
        print(f"error: --models {args.models}: no foothold_error.json", file=sys.stderr)
        return 2

    seed, dv, along, across, level, features, unsafe, kind, footstep = load_rows(args.rows)
    start = by_footstep(footstep, along, unsafe)
    by_lateral = across_by_lateral(across, unsafe, kind)
    sway = by_sway(features[:, -1] ** 0.5, along, across, unsafe)
    traced = unsafe_against_the_speed_change(dv, along, unsafe)
    even = seed % 2 == 0
    norm = np.hypot(along, across)
    core_held_out = None
    if args.fit_core:
        core = FootholdErrorModel.fit(features[even], norm[even], tail="laplace")
        core_held_out = core_calibration(core, features[~even], across[~even])
        base = FootholdErrorModel.fit(features, norm, dict(
            source="analysis/response_shortfall.py --fit-core", rows=int(len(dv)),
            terrain_seeds=[int(seed.min()), int(seed.max())],
            generator="the random-terrain benchmark's tuning seeds "
                      "(analysis/unsafe_footholds.py)"), tail="laplace")
    terms_held_out = None
    names = [name for name, on in (("lateral_mps", args.fit_lateral),
                                   ("sway_m2ps2", args.fit_sway)) if on]
    if names:
        refit = base.with_terms(features[even], norm[even], names)
        terms_held_out = []
        for name in names:
            on = features[:, FEATURES.index(name)] > 0
            if name == "sway_m2ps2":       # the feet that began faster sideways than a trot sways
                on = features[:, FEATURES.index(name)] > SWAY_FAST_MPS ** 2
            terms_held_out.append(dict(
                feature=name, feet=int(np.sum(on & ~even)),
                before=core_calibration(base, features[on & ~even], across[on & ~even]),
                after=core_calibration(refit, features[on & ~even], across[on & ~even])))
        base = base.with_terms(features, norm, names)
    held_out = calibration(base.with_shortfall(dv[even], along[even], level[even],
                                               args.level_only, args.speed_only),
                           dv[~even], along[~even], level[~even])
    fitted = base.with_shortfall(dv, along, level, args.level_only, args.speed_only)
    meta = dict(fitted.meta, shortfall=dict(
        source="analysis/response_shortfall.py", rows=int(len(dv)),
        terrain_seeds=[int(seed.min()), int(seed.max())],
        generator="the random-terrain benchmark's tuning seeds (analysis/unsafe_footholds.py)",
        options=options))
    fitted = dc.replace(fitted, meta=meta)

    command = shlex.join([".venv/bin/python", "analysis/response_shortfall.py", "--rows",
                          *[os.path.basename(r) for r in args.rows], *options]
                         + (["--write-models", args.write_models] if args.write_models else []))
    coef_text = ", ".join(f"{c:.4f} x {f}" for c, f in zip(fitted.shortfall_coef,
                                                           SHORTFALL_FEATURES))
    lines = [
        "# The response shortfall: feet land short of the prediction, against the speed change",
        "",
        f"Produced by `{command}` (the rows of analysis/unsafe_footholds.py on terrain seeds "
        f"{seed.min()}-{seed.max()}, both maps: {len(dv)} swing feet; each file written by "
        "`analysis/unsafe_footholds.py --terrains 60 --first-seed S --maps truth camera "
        "--workers 2 --no-write --rows FILE`). Shortfall: how far a foot "
        "landed behind its predicted foothold along the heading when the command was at or "
        "above the CoM's forward speed, ahead of it when below (negative: the other way).",
        "",
        f"Of the {traced['unsafe']} unsafe touchdowns among them, {traced['against']} erred along "
        "the heading against the speed change by more than 2 cm. " + " ".join(
            f"{label} by more than 0.15 m/s: {t['touchdowns']}, of which {t['against']} landed "
            f"{word} by {t['range_m'][0] * 100:.1f}-{t['range_m'][1] * 100:.1f} cm."
            for label, word, t in (("Speeding up", "short", traced["speeding_up"]),
                                   ("Slowing down", "long", traced["slowing_down"]))
            if t["range_m"] is not None),
        "",
        "Fitted on the even terrain seeds, checked on the odd ones: the share of feet more than "
        "d short, observed against the model's exp(-d / b) / 2, and the share more than d "
        "the other way; a swing pair changes level where either foot's level change at its "
        "predicted foothold exceeds 2 cm (a gap's depth counts as none):",
        "",
        "| swing pair | speed change | m/s | feet | " + " | ".join(
            f"> {d * 100:.0f} cm short: observed / predicted" for d in DISTANCES_M)
        + " | " + " | ".join(f"> {d * 100:.0f} cm the other way" for d in DISTANCES_M) + " |",
        "| --- | --- | --- | --- | " + " | ".join("---" for _ in DISTANCES_M) + " | "
        + " | ".join("---" for _ in DISTANCES_M) + " |",
    ]
    for row in held_out:
        span = f"{row['low']:.2f}-{row['high']:.2f}" if np.isfinite(row["high"]) else \
            f"> {row['low']:.2f}"
        shares = " | ".join(f"{o * 100:.1f} % / {p * 100:.1f} %"
                            for o, p in zip(row["observed"], row["predicted"]))
        other = " | ".join(f"{o * 100:.1f} %" for o in row["other_side"])
        lines.append(f"| {row['pair']} | {row['direction']} | {span} | {row['feet']} | "
                     f"{shares} | {other} |")
    lines += ["", f"Fitted on every row: b = {coef_text} (m)."]
    if core_held_out is not None:
        lines += ["", "The symmetric core refitted on the same rows (--fit-core: the mean error "
                  "norm, non-negative least squares, Laplace tail), fitted on the even seeds: the "
                  "share of feet whose error across the heading exceeds d on the odd ones, "
                  "observed / predicted: " + ", ".join(
                      f"{r['distance_m'] * 100:.0f} cm {r['observed'] * 100:.1f} % / "
                      f"{r['predicted'] * 100:.1f} %" for r in core_held_out) + ". On every "
                  "row: sigma = " + ", ".join(f"{c:.4f} x {f}" for c, f in zip(fitted.coef,
                                                                             FEATURES)) + "."]
    lines += ["", "The error across the heading by the lateral command (rows that keep the "
              "previous footstep's command; older rows count only their own):", "",
              "| lateral command in | feet | unsafe touchdowns | median |error| (m) | "
              + " | ".join(f"> {d * 100:.0f} cm" for d in DISTANCES_M) + " |",
              "| --- | --- | --- | --- | " + " | ".join("---" for _ in DISTANCES_M) + " |"]
    lines += [f"| {r['lateral_command']} | {r['feet']} | {r['unsafe']} | {r['median_m']:.3f} | "
              + " | ".join(f"{b * 100:.1f} %" for b in r["beyond"]) + " |" for r in by_lateral]
    lines += ["", "The error along the heading by the footstep's place in its run (footstep 1, "
              "the first from standing, is planned with no touchdown before it and has no row):",
              "", "| footstep | feet | mean error along (m) | median | unsafe touchdowns |",
              "| --- | --- | --- | --- | --- |"]
    lines += [f"| {r['footstep']} | {r['feet']} | {r['mean_m']:+.3f} | {r['median_m']:+.3f} | "
              f"{r['unsafe']} |" for r in start]
    lines += ["", "By the CoM's sideways speed when the footstep began:", "",
              "| abs(CoM vy) (m/s) | feet | unsafe touchdowns | share | median error norm (m) "
              "| error > 4 cm |", "| --- | --- | --- | --- | --- | --- |"]
    lines += [f"| {r['low']:.1f}-" + (f"{r['high']:.1f}" if r["high"] is not None else "")
              + f" | {r['feet']} | {r['unsafe']} | {r['unsafe_share'] * 100:.2f} % | "
              f"{r['median_norm_m']:.3f} | {r['beyond_4cm'] * 100:.1f} % |" for r in sway]
    if terms_held_out is not None:
        what = {"lateral_mps": "with a lateral command in the footstep or the one before it",
                "sway_m2ps2": f"that began at more than {SWAY_FAST_MPS} m/s sideways"}
        lines += ["", "The error's " + " and ".join(t["feature"] for t in terms_held_out)
                  + " coefficients fitted on the same rows (" + " ".join(
                      f"--fit-{'lateral' if t['feature'] == 'lateral_mps' else 'sway'}"
                      for t in terms_held_out)
                  + "; the lateral feature: the footstep's lateral command or the one before it, "
                  "whichever is larger; the sway: the CoM's sideways speed squared when the "
                  "footstep begins; the other core coefficients kept), fitted on the even seeds: "
                  "on the odd seeds' feet, the share whose error across the heading exceeds d, "
                  "observed / predicted before -> after:", ""]
        for t in terms_held_out:
            lines.append(f"- the {t['feet']} feet {what[t['feature']]}: " + ", ".join(
                f"{b['distance_m'] * 100:.0f} cm {b['observed'] * 100:.1f} % / "
                f"{b['predicted'] * 100:.1f} % -> {a['predicted'] * 100:.1f} %"
                for b, a in zip(t["before"], t["after"])) + ".")
        lines += ["", "On every row: " + ", ".join(
            f"{fitted.coef[FEATURES.index(t['feature'])]:.4f} x {t['feature']}"
            for t in terms_held_out) + " (m per unit)."]
    if args.write_models:
        lines.append(f"Written to `{args.write_models}/foothold_error.json`"
                     + (" without the shortfall." if args.no_shortfall else "."))
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write_models:
        written = dc.replace(fitted, shortfall_coef=(0.0,) * len(SHORTFALL_FEATURES)) \
            if args.no_shortfall else fitted
        written.save(args.write_models)
    if not args.no_write:
        from quadstep.files import write_json_atomic, write_text_atomic
        os.makedirs(RESULTS, exist_ok=True)
        write_text_atomic(os.path.join(RESULTS, f"{args.name}.md"), text)
        write_json_atomic(os.path.join(RESULTS, f"{args.name}.json"), dict(
            command=command, rows=int(len(dv)), terrain_seeds=[int(seed.min()), int(seed.max())],
            unsafe_touchdowns=traced,
            shortfall_features=list(SHORTFALL_FEATURES),
            shortfall_coef=[float(c) for c in fitted.shortfall_coef],
            held_out=[dict(r, high=None if not np.isfinite(r["high"]) else r["high"])
                      for r in held_out],
            core_coef=[float(c) for c in fitted.coef], core_tail=fitted.tail,
            terms_held_out=terms_held_out, across_by_lateral=by_lateral, by_sway=sway,
            by_footstep=start,
            core_held_out=core_held_out))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, os.path.join(os.path.dirname(HERE), "src"))
    sys.exit(main())
