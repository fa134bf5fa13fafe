"""Learns the motion models' attitude correction from closed-loop walks over random terrains.

    .venv/bin/python analysis/attitude_correction.py --models DIR      # 60 walks, writes DIR/attitude.json
    .venv/bin/python analysis/attitude_correction.py --walks 8 --no-write   # a quick look

The planner (A*, PlannerConfig's defaults, the ground-truth map, the model set DIR as it
is, without an attitude correction of its own in the walks) walks over terrains of the
random-terrain benchmark's packaged distribution at seeds --first-seed, +1, ... (8000 on:
disjoint from the tuning seeds 0-59, the test seeds 1000-1099 and every other analysis's
walks). Each executed footstep's residual of the models (measured - predicted: CoM
displacement, swing-foot displacement, next CoM velocity, base frame) is regressed, per
swing diagonal and per regime (level, or a level change under the predicted footholds or
the stance pair), on the trunk's roll and pitch at the touchdown it started from and the footstep's forward
speed change (motion_models/attitude.py; by default the speed change's terms are left at
zero, as in the committed model set: `--speed-change` fits them, measured and not adopted,
analysis/README.md). The walks are split by seed parity into a fitting and a held-out
half to report the error with and without the correction, by regime and by how far the trunk
was rolled, and the swing feet's error along the heading by the speed change, with the
correction and with one by tilt alone; a regime whose correction does not predict the
held-out swing feet better is dropped (zero), and the correction written to
DIR/attitude.json is then refitted on all walks.
Writes analysis/results/<name>.md and .json.
"""

import argparse
import json
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))

from quadstep.evaluation.cluster import FinishedResults  # noqa: E402

FIRST_SEED = 8000
ALPHA = 1.0
DEFAULT_MODELS = os.path.join(ROOT, "models", "motion", "surrogate")
# Roll bins of the report (deg).
ROLL_BINS_DEG = (-90.0, -0.75, -0.25, 0.25, 0.75, 90.0)
# Speed change bins of the report (m/s: the command's forward speed minus the CoM's).
SPEED_BINS_MPS = ((-2.0, -0.3), (-0.3, -0.1), (-0.1, 0.1), (0.1, 0.3), (0.3, 2.0))


def controller_block(spec):
    """The controller block (a dict) of scenario NAME in FILE, from "FILE:NAME"; None for
    None. Raises UsageError for a missing file or scenario or one without such a block."""
    if spec is None:
        return None
    from pydrake.common.yaml import yaml_load

    from quadstep.errors import UsageError
    path, _, name = spec.rpartition(":")
    if not path or not name:
        raise UsageError(f"--controller-from {spec!r}: give FILE:NAME")
    if not os.path.isfile(path):
        raise UsageError(f"--controller-from {spec!r}: no such file {path}")
    document = yaml_load(filename=path)
    block = document.get(name, {}).get("controller") if isinstance(document, dict) else None
    if not isinstance(block, dict):
        raise UsageError(f"--controller-from {spec!r}: {path} has no scenario {name!r} with a "
                         "controller block")
    return block


def with_controller(scenario, block):
    """The scenario with the controller block's fields over its controller's."""
    if not block:
        return scenario
    import dataclasses as dc

    from pydrake.common.yaml import yaml_load_typed

    from quadstep.scenario import ControllerConfig
    return dc.replace(scenario, controller=yaml_load_typed(
        schema=ControllerConfig, data=json.dumps(block), defaults=scenario.controller,
        allow_yaml_with_no_schema=False))


def walk(seed, model_dir, controller=None, on_policy=False):
    """One walk's seed, reason, features (n, 5), swing diagonals (n,), regimes (n,) and
    residuals (n, 8); controller: a controller block over the scenario's (None: none);
    on_policy: the planner applies the model set's own correction (else none)."""
    import dataclasses as dc

    from quadstep.evaluation.collect import RECORDS_DROPPED_BEFORE_FALL
    from quadstep.evaluation.runs import RunTraversal
    from quadstep.evaluation.terrain_suite import GenerateTerrain, LoadTerrainDistribution
    from quadstep.motion_models.attitude import attitude_samples
    scenario = GenerateTerrain(LoadTerrainDistribution(), seed, f"attitude{seed}").scenario
    scenario = with_controller(scenario, controller)
    scenario = dc.replace(scenario, planner=dc.replace(scenario.planner,
                                                       attitude_correction=bool(on_policy)))
    outcome = RunTraversal(scenario, f"attitude{seed}", map_source="truth", seed=0,
                           models=model_dir)
    records = outcome.records
    if not outcome.result["reason"].startswith("reached"):
        # Not the steps that led to a fall.
        records = records[:max(0, len(records) - RECORDS_DROPPED_BEFORE_FALL)]
    features, diagonal, regime, residuals = attitude_samples(
        records, outcome.traversal.world.terrain.height_at, outcome.traversal.models,
        f"attitude{seed}")
    return {"seed": seed, "on_policy": bool(on_policy), "reason": outcome.result["reason"],
            "features": features.tolist(),
            "diagonal": diagonal.tolist(), "regime": regime.tolist(),
            "residuals": residuals.tolist()}


def _rmse(e):
    return float(np.sqrt(np.mean(np.square(e)))) if len(e) else float("nan")


def _p90(e):
    return float(np.percentile(np.abs(e), 90)) if len(e) else float("nan")


def tilt_only(X):
    """The features with the speed change's set to zero (a correction by tilt alone)."""
    from quadstep.motion_models.attitude import TILT_FEATURES
    X = np.array(X, float)
    X[:, len(TILT_FEATURES):] = 0.0
    return X


def held_out_residuals(X, D, G, Y, seeds, alpha):
    """The held-out rows' residuals (odd seeds) after a correction fitted on the even ones."""
    from quadstep.motion_models.attitude import fit_attitude_correction
    fit_rows, test_rows = seeds % 2 == 0, seeds % 2 == 1
    model = fit_attitude_correction(X[fit_rows], D[fit_rows], G[fit_rows], Y[fit_rows], alpha)
    return Y[test_rows] - model.of_features(X[test_rows], D[test_rows], G[test_rows])


def speed_change_report(X, D, G, Y, seeds, alpha):
    """The held-out swing feet's error along the heading (dx) by the footstep's speed change
    and regime: without a correction, with one by tilt alone, with the tilt and the speed
    change. A markdown table and its rows."""
    from quadstep.motion_models.attitude import REGIMES, SPEED_SCALE_MPS
    test_rows = seeds % 2 == 1
    dv = (X[test_rows, 3] - X[test_rows, 4]) * SPEED_SCALE_MPS
    arms = (("none", Y[test_rows]),
            ("tilt", held_out_residuals(tilt_only(X), D, G, Y, seeds, alpha)),
            ("tilt + speed change", held_out_residuals(X, D, G, Y, seeds, alpha)))
    lines = ["| regime | speed change (m/s) | footsteps | "
             + " | ".join(f"feet dx bias / RMSE / beyond 4 cm, {name}" for name, _ in arms)
             + " |", "| --- | --- | --- |" + " --- |" * len(arms)]
    table = []
    for g, name in enumerate(REGIMES):
        for lo, hi in SPEED_BINS_MPS:
            k = (G[test_rows] == g) & (dv >= lo) & (dv < hi)
            row = {"regime": name, "speed_change_mps": [lo, hi], "n": int(k.sum())}
            cells = []
            for arm, e in arms:
                dx = e[k, 3]
                stats = ([float(np.mean(dx)), _rmse(dx), float(np.mean(np.abs(dx) > 0.04))]
                         if len(dx) else [float("nan")] * 3)
                row[arm] = stats
                cells.append(f"{stats[0]:+.4f} / {stats[1]:.4f} / {100 * stats[2]:.1f} %")
            table.append(row)
            lines.append(f"| {name} | {lo:g} to {hi:g} | {row['n']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n", table


def report(X, D, G, Y, seeds, alpha):
    """The held-out comparison (fit on even seeds, test on odd), by regime and roll: a
    markdown table and a list of its rows."""
    from quadstep.motion_models.attitude import ANGLE_SCALE_RAD, REGIMES
    test_rows = seeds % 2 == 1
    raw = Y[test_rows]
    corrected = held_out_residuals(X, D, G, Y, seeds, alpha)
    roll_deg = np.degrees(X[test_rows, 1] * ANGLE_SCALE_RAD)
    regime = G[test_rows]
    columns = (("com_dy_rmse", 1, _rmse), ("com_dy_p90", 1, _p90), ("feet_dy_rmse", 4, _rmse),
               ("feet_dy_p90", 4, _p90), ("com_dx_rmse", 0, _rmse), ("feet_dx_rmse", 3, _rmse),
               ("vy_rmse", 6, _rmse))
    lines = ["| regime | roll at the touchdown (deg) | footsteps | CoM dy RMSE before / after (m) "
             "| CoM dy p90 | swing feet dy RMSE | swing feet dy p90 | CoM dx RMSE | swing feet "
             "dx RMSE | next vy RMSE (m/s) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    table = []
    bins = list(zip(ROLL_BINS_DEG[:-1], ROLL_BINS_DEG[1:])) + [(ROLL_BINS_DEG[0], ROLL_BINS_DEG[-1])]
    for g, name in list(enumerate(REGIMES)) + [(None, "both")]:
        for lo, hi in bins if g is not None else bins[-1:]:
            k = (roll_deg >= lo) & (roll_deg < hi) & ((regime == g) if g is not None else True)
            label = ("all" if (lo, hi) == (ROLL_BINS_DEG[0], ROLL_BINS_DEG[-1])
                     else f"{lo:g} to {hi:g}")
            row = {"regime": name, "roll_deg": label, "n": int(k.sum())}
            for column, index, fn in columns:
                row[column] = [fn(raw[k, index]), fn(corrected[k, index])]
            table.append(row)
            lines.append(f"| {name} | {label} | {row['n']} | " + " | ".join(
                f"{row[c][0]:.4f} / {row[c][1]:.4f}" for c, _, _ in columns) + " |")
    return "\n".join(lines) + "\n", table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walks", type=int, default=60)
    parser.add_argument("--first-seed", type=int, default=FIRST_SEED)
    parser.add_argument("--models", default=DEFAULT_MODELS, metavar="DIR",
                        help="the model set walked with, whose residuals are learned and into "
                             "which attitude.json is written (default models/motion/surrogate)")
    parser.add_argument("--alpha", type=float, default=ALPHA, help="ridge penalty on the slopes")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--name", default="attitude_correction",
                        help="results file name under analysis/results")
    parser.add_argument("--no-write", action="store_true",
                        help="report only; write neither the results nor DIR/attitude.json")
    parser.add_argument("--controller-from", default=None, metavar="FILE:NAME",
                        help="walk with the controller block of scenario NAME in FILE (e.g. "
                             "models/controller/aliengo_real.yaml:calibrated, the twin)")
    parser.add_argument("--speed-change", action="store_true",
                        help="fit and write the correction with the speed change terms too "
                             "(default: by roll and pitch alone, the committed model set's)")
    parser.add_argument("--on-policy", action="store_true",
                        help="walk with the model set's own attitude correction on (the "
                             "planner as deployed; default: without one)")
    parser.add_argument("--cache", default=None, metavar="WALKS.json",
                        help="reuse the walks saved here (or walk and save them)")
    args = parser.parse_args(argv)

    from quadstep.errors import UsageError
    from quadstep.files import check_output_file, write_json_atomic, write_text_atomic
    from quadstep.motion_models.attitude import (ATTITUDE_FILE, FEATURE_NAMES, REGIMES,
                                                 SPEED_SCALE_MPS, AttitudeCorrection,
                                                 fit_attitude_correction)
    from quadstep.motion_models.model_set import MotionModelSet
    if args.walks < 2:
        parser.error("--walks must be at least 2 (a fitting and a held-out half)")
    try:
        MotionModelSet.load(args.models)
        controller = controller_block(args.controller_from)
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out_md = os.path.join(ROOT, "analysis", "results", f"{args.name}.md")
    out_json = os.path.join(ROOT, "analysis", "results", f"{args.name}.json")
    if not args.no_write:
        for path in (out_md, out_json, os.path.join(args.models, ATTITUDE_FILE)):
            check_output_file(path)
    seeds = list(range(args.first_seed, args.first_seed + args.walks))
    tasks = [(i, (seed, os.path.abspath(args.models), controller, args.on_policy))
             for i, seed in enumerate(seeds)]
    walks = []
    if args.cache and os.path.isfile(args.cache):
        import json
        with open(args.cache) as f:
            walks = [w for w in json.load(f) if w["seed"] in seeds]
    else:
        walks = FinishedResults(walk, tasks, args.workers)
        if args.cache:
            write_json_atomic(args.cache, walks)
    walks.sort(key=lambda w: w["seed"])
    X = np.concatenate([np.asarray(w["features"], float).reshape(-1, len(FEATURE_NAMES))
                        for w in walks])
    D = np.concatenate([np.asarray(w["diagonal"], int) for w in walks])
    G = np.concatenate([np.asarray(w["regime"], int) for w in walks])
    Y = np.concatenate([np.asarray(w["residuals"], float).reshape(-1, 8) for w in walks])
    S = np.concatenate([np.full(len(w["diagonal"]), w["seed"]) for w in walks])
    speed_md, speed_table = speed_change_report(X, D, G, Y, S, args.alpha)
    if not args.speed_change:
        X = tilt_only(X)
    table_md, table = report(X, D, G, Y, S, args.alpha)
    # A regime keeps its correction only if it predicts the held-out swing feet better
    # (their RMSE over dx and dy): where the tilt says nothing, the fit is noise.
    kept = []
    for name in REGIMES:
        row = next(r for r in table if r["regime"] == name and r["roll_deg"] == "all")
        before = np.hypot(row["feet_dx_rmse"][0], row["feet_dy_rmse"][0])
        after = np.hypot(row["feet_dx_rmse"][1], row["feet_dy_rmse"][1])
        kept.append(bool(after < before))
    fitted = fit_attitude_correction(X, D, G, Y, args.alpha)
    weights = np.array(fitted.weights)
    weights[:, [not k for k in kept]] = 0.0
    model = AttitudeCorrection(weights, dict(fitted.meta, regimes_kept=kept))
    model.meta.update({"walks": len(walks), "seeds": [seeds[0], seeds[-1]],
                       "speed_change": bool(args.speed_change),
                       "controller_from": args.controller_from,
                       "models": os.path.relpath(os.path.abspath(args.models), ROOT)})
    reasons = {}
    for w in walks:
        reasons[w["reason"]] = reasons.get(w["reason"], 0) + 1
    command = ("`.venv/bin/python analysis/attitude_correction.py"
               + (f" --walks {args.walks}" if args.walks != 60 else "")
               + (f" --first-seed {args.first_seed}" if args.first_seed != FIRST_SEED else "")
               + (f" --models {os.path.relpath(os.path.abspath(args.models), ROOT)}"
                  if os.path.abspath(args.models) != DEFAULT_MODELS else "")
               + (f" --controller-from {args.controller_from}" if args.controller_from else "")
               + (" --speed-change" if args.speed_change else "")
               + (" --on-policy" if args.on_policy else "")
               + (f" --name {args.name}" if args.name != "attitude_correction" else "") + "`")
    w = model.weights
    text = (f"# The attitude correction of the first footstep\n\nProduced by {command}: "
            f"{len(walks)} walks (seeds {seeds[0]}-{seeds[-1]} of the benchmark's packaged "
            f"distribution, A* with PlannerConfig's defaults, ground-truth map"
            + (f", the controller of {args.controller_from}" if args.controller_from else "")
            + f"), {len(X)} "
            f"footsteps.\n\nHeld out (fitted on even seeds, tested on odd), before / after the "
            f"correction, by the trunk's roll at the touchdown:\n\n{table_md}\n"
            "A regime keeps its correction where it predicts the held-out swing feet better "
            "(the RMSE of dx and dy together): "
            + ", ".join(f"{n} {'kept' if k else 'dropped (zero)'}" for n, k in zip(REGIMES, kept))
            + ".\n\nThe held-out swing feet's error along the heading (measured - predicted, "
            "m) by the footstep's forward speed change (the command's minus the CoM's at the "
            "touchdown), without a correction, with one by the tilt alone and with the tilt and "
            "the speed change, each fitted on the even seeds:\n\n" + speed_md
            + ("\nWritten: the correction with the speed change terms (`--speed-change`)."
               if args.speed_change else "\nWritten: the correction by the tilt alone (the "
               "speed change terms zero; `--speed-change` fits them).")
            + "\n\nWritten (fitted on every walk), per swing diagonal (0: FL+RR, 1: FR+RL) and "
            "regime, the correction of the CoM's dy and the swing feet's dy (m), each as "
            "constant + per 0.01 rad of roll + per 0.01 rad of pitch: "
            + "; ".join(f"diagonal {d}, {REGIMES[g]}: CoM dy {w[d, g, 0, 1]:+.4f} "
                        f"{w[d, g, 1, 1]:+.4f} {w[d, g, 2, 1]:+.4f}, feet dy {w[d, g, 0, 4]:+.4f} "
                        f"{w[d, g, 1, 4]:+.4f} {w[d, g, 2, 4]:+.4f}"
                        for d in (0, 1) for g in range(len(REGIMES)))
            + f"; the swing feet's dx per {SPEED_SCALE_MPS:g} m/s of speeding up / slowing down: "
            + "; ".join(f"diagonal {d}, {REGIMES[g]}: {w[d, g, 3, 3]:+.4f} / {w[d, g, 4, 3]:+.4f}"
                        for d in (0, 1) for g in range(len(REGIMES)))
            + ".\n\nWalk outcomes: " + "; ".join(f"{k}: {v}" for k, v in sorted(reasons.items()))
            + ".\n")
    print(text)
    if not args.no_write:
        write_text_atomic(out_md, text)
        write_json_atomic(out_json, {"command": command, "footsteps": int(len(X)),
                                     "held_out": table, "held_out_by_speed_change": speed_table,
                                     "weights": w.tolist(),
                                     "walks": [{"seed": w_["seed"], "reason": w_["reason"]}
                                               for w_ in walks]})
        print("wrote", model.save(args.models))
    return 0


if __name__ == "__main__":
    sys.exit(main())
