"""How far the swing feet land from the motion models' prediction, and what that depends on:
analysis/results/foothold_error.{md,json}.

    .venv/bin/python analysis/foothold_error.py [--walks 120] [--workers 2]

Closed-loop walks (A* at N = 5, ground-truth map, PlannerConfig's defaults: scenario_1's
planner, which has no block) over random terrains of the paper's kind
(analysis/terrain_correction.py's generator at seeds 3000 + k: none of its training or
held-out walks, none of random_terrains.py's).
For every swing foot of every footstep, the error of the FDM's foothold (the foot's measured
minus the predicted swing-foot displacement, metres, its norm over x and y) beside what the
planner knows when it predicts it: the forward speed change (command minus CoM forward
speed), the foot's level change (up or down, from the ground truth at the predicted
foothold) and the lateral and yaw-rate commands. It reports the error's quantiles per condition and fits
a linear model of its mean absolute value (a heteroscedastic error model: sigma as a
function of those features) on the even-seeded walks, checked on the odd-seeded ones.

    .venv/bin/python analysis/foothold_error.py --source benchmark --first-seed 6000 \
        --walks 60 --models DIR --walk-set "{terrain_correction: true}" --name NAME

walks instead over the random-terrain benchmark's distribution (analysis/terrain_correction.py's
`benchmark_training_scenario`, seeds 6000 on: none of the tuning, test or correction
walks), with PlannerConfig's defaults and --walk-set's overrides, the model set DIR; with
the terrain correction on, the error is that of the corrected prediction (what the planner
uses), and the model is written to DIR. Likewise with a model set that has an attitude
correction (attitude.json, on by default): the error is that of the first footstep as the
planner predicts it, bent by the trunk's tilt at its touchdown. With
`--controller-from FILE:NAME` the walks use that scenario's controller block (the twin:
models/controller/aliengo_real.yaml:calibrated, with `--models models/motion/aliengo_twin`).
"""

import argparse
import json
import multiprocessing
import shlex
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
FIRST_SEED = 3000
sys.path.insert(0, HERE)

# Distances at which the tails are compared (m): the planner's foothold clearances.
TAIL_DISTANCES_M = (0.04, 0.06, 0.08, 0.10)
FEATURES = ("1", "|dv| (m/s)", "up (m)", "down (m)", "|vy| (m/s)", "|yaw rate| (rad/s)",
            "acceleration (m/s)")
LURCH_FEATURES = ("1", "uneven step down (m)", "up (m)", "acceleration (m/s)",
                  "deceleration (m/s)")


def _walk(job):
    import dataclasses as dc

    from quadstep.evaluation.collect import RECORDS_DROPPED_BEFORE_FALL
    from quadstep.evaluation.runs import RunTraversal
    from quadstep.motion_models.terrain import terrain_samples
    from quadstep.motion_models.touchdowns import samples_from_touchdowns
    from quadstep.motion_models.dataset import FootstepDataset, DIAGONAL_FEET
    from quadstep.scenario import LoadScenario
    from terrain_correction import benchmark_training_scenario, training_scenario

    seed, source, walk_set, model_dir, controller = job
    if source == "benchmark":
        scenario, run_seed = benchmark_training_scenario(seed, walk_set), 0
    else:
        scenario = dc.replace(training_scenario(seed),
                              planner=LoadScenario(None, "scenario_1").planner)
        run_seed = seed % 3
    from attitude_correction import with_controller
    scenario = with_controller(scenario, controller)
    outcome = RunTraversal(scenario, f"walk{seed}", map_source="truth", seed=run_seed,
                           models=model_dir)
    correction = outcome.traversal.models.terrain if scenario.planner.terrain_correction else None
    records, terrain = outcome.records, outcome.traversal.world.terrain
    if not outcome.result["reason"].startswith("reached"):
        # Not the steps that led to a fall.
        records = records[:max(0, len(records) - RECORDS_DROPPED_BEFORE_FALL)]
    samples, _ = samples_from_touchdowns(records, run_id=f"walk{seed}")
    data = FootstepDataset(samples, {})
    if len(data) == 0:
        return seed, outcome.result["reason"], np.zeros((0, 8))
    models = outcome.traversal.models
    predicted = np.array(models.predict_inputs(data.inputs, swing_diagonal=data.swing_diagonal),
                         float)
    if correction is not None:
        # The planner's prediction: the flat one bent by the level changes under it (the
        # features as the correction was fitted on, one row per sample of `data`).
        features, _, _ = terrain_samples(records, terrain.height_at, models, f"walk{seed}")
        predicted += correction.correction(features)
    attitude = models.attitude if scenario.planner.attitude_correction else None
    if attitude is not None:
        # The planner's first footstep: bent by the trunk's tilt at its touchdown, in the
        # regime of the level changes under it, with its speed change (the features as the
        # correction was fitted on).
        from quadstep.motion_models.attitude import attitude_samples
        features, _, regime, _ = attitude_samples(records, terrain.height_at, models,
                                                  f"walk{seed}")
        predicted += attitude.of_features(features, data.swing_diagonal, regime)
    index = {float(r.time_s): k for k, r in enumerate(records)}
    from quadstep.motion_models.foothold_error import lateral_feature
    lateral = lateral_feature(data.v_ref[:, 1], data.v_ref_prev[:, 1])
    rows = []      # one per swing foot: its error (x, y), dv, its level change (twice), the
    #                lateral feature, yaw rate, its swing partner's level change
    for row, t in enumerate(data.time_s):
        record = records[index[float(t)]]
        feet_W = record.p_com_W[:2] + (record.R_WB @ record.feet_rel_B.T).T[:, :2]
        swing = list(DIAGONAL_FEET[int(data.swing_diagonal[row])])
        c, s = np.cos(record.yaw), np.sin(record.yaw)
        dx, dy = predicted[row, 3:5]
        target = feet_W[swing] + np.array([c * dx - s * dy, s * dx + c * dy])
        dh = (terrain.height_at(target[:, 0], target[:, 1])
              - terrain.height_at(feet_W[swing, 0], feet_W[swing, 1]))
        dh = np.where(np.abs(dh) < 0.12, dh, 0.0)          # beyond: into a gap, not a level
        for k, foot in enumerate(swing):
            error = data.feet_displacement_B[row, foot] - predicted[row, 3:5]
            rows.append([error[0], error[1], data.v_ref[row, 0] - data.v_com_B[row, 0],
                         dh[k], dh[k], lateral[row], data.v_ref[row, 2], dh[1 - k]])
    return seed, outcome.result["reason"], np.array(rows)


def design(rows):
    """(n, 8) features of the error model (motion_models.foothold_error) from the rows (the
    walks keep no CoM sideways speed: the sway feature is 0)."""
    from quadstep.motion_models.foothold_error import error_features
    return error_features(rows[:, 2], rows[:, 3], rows[:, 5], rows[:, 6])


def lurch_design(rows):
    """(n, 5) features of the mixture tail's lurch probability from the rows."""
    from quadstep.motion_models.foothold_error import lurch_features
    return lurch_features(rows[:, 2], rows[:, 3], rows[:, 7])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walks", type=int, default=120)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--cache", default=None, help="reuse (or save) the walks' rows (npz)")
    parser.add_argument("--source", choices=["paper", "benchmark"], default="paper",
                        help="walk terrains: the paper's kind (default) or the benchmark's")
    parser.add_argument("--first-seed", type=int, default=None,
                        help=f"first walk seed (default {FIRST_SEED}; 6000 with --source benchmark)")
    parser.add_argument("--walk-set", default=None, metavar="YAML",
                        help="with --source benchmark: the walks' planner overrides")
    parser.add_argument("--models", default=None, metavar="DIR",
                        help="the model set walked with and written to (default: the surrogate's)")
    parser.add_argument("--controller-from", default=None, metavar="FILE:NAME",
                        help="walk with the controller block of scenario NAME in FILE (e.g. "
                             "models/controller/aliengo_real.yaml:calibrated, the twin)")
    parser.add_argument("--name", default="foothold_error",
                        help="results file name under analysis/results")
    parser.add_argument("--no-write", action="store_true",
                        help="do not write the model set's foothold_error.json (the report, "
                             "analysis/results/NAME.md and .json, is written all the same)")
    args = parser.parse_args(argv)
    from scipy.optimize import nnls

    from attitude_correction import controller_block
    from quadstep.errors import UsageError
    try:
        controller = controller_block(args.controller_from)
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    first = args.first_seed if args.first_seed is not None else (
        6000 if args.source == "benchmark" else FIRST_SEED)
    seeds = [first + k for k in range(args.walks)]
    if args.cache and os.path.isfile(args.cache):
        cached = np.load(args.cache)
        walks = [(int(s), str(r), cached[f"w{s}"]) for s, r in zip(cached["seeds"], cached["reasons"])]
    else:
        with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
            walks = pool.map(_walk, [(seed, args.source, args.walk_set, args.models, controller)
                                     for seed in seeds], chunksize=1)
        if args.cache:
            np.savez(args.cache, seeds=[w[0] for w in walks], reasons=[w[1] for w in walks],
                     **{f"w{w[0]}": w[2] for w in walks})
    rows = np.concatenate([w[2] for w in walks if len(w[2])])
    seed_of = np.concatenate([np.full(len(w[2]), w[0]) for w in walks if len(w[2])])
    norm = np.hypot(rows[:, 0], rows[:, 1])
    conditions = {
        "level, |dv| <= 0.1": (np.abs(rows[:, 2]) <= 0.1) & (rows[:, 3] < 0.02) & (rows[:, 4] > -0.02),
        "level, 0.1 < |dv| <= 0.4": (np.abs(rows[:, 2]) > 0.1) & (np.abs(rows[:, 2]) <= 0.4)
        & (rows[:, 3] < 0.02) & (rows[:, 4] > -0.02),
        "level, |dv| > 0.4": (np.abs(rows[:, 2]) > 0.4) & (rows[:, 3] < 0.02) & (rows[:, 4] > -0.02),
        "the foot steps up > 2 cm": rows[:, 3] >= 0.02,
        "the foot steps down > 2 cm": rows[:, 4] <= -0.02,
        "turning (yaw rate != 0)": rows[:, 6] != 0.0,
        "speeding up (dv > 0.15)": rows[:, 2] > 0.15,
        "steady (|dv| <= 0.15)": np.abs(rows[:, 2]) <= 0.15,
        "slowing down (dv < -0.15)": rows[:, 2] < -0.15,
    }
    table = []
    for label, mask in conditions.items():
        e = norm[mask]
        quantiles = ({**{f"q{q}": float(np.percentile(e, q)) for q in (50, 90, 99)},
                      "beyond_6cm": float(np.mean(e > 0.06))} if len(e) else {})
        table.append({"condition": label, "footsteps": int(mask.sum()), **quantiles})
    fit_mask, test_mask = seed_of % 2 == 0, seed_of % 2 == 1
    X = design(rows)
    # Mean absolute error as a non-negative combination of the features (sigma's shape).
    coef, _ = nnls(X[fit_mask], norm[fit_mask])
    predicted = X @ coef
    ratio = norm / np.maximum(predicted, 1e-9)
    # The error's distribution about the prediction, per axis (the planner's risk price
    # reads it): the family whose tail predicts the held-out walks' share of errors beyond
    # the distances the planner keeps feet from hazards (TAIL_DISTANCES_M) best, by the mean
    # |log(predicted / observed)|. (The log-likelihood, reported beside it, is dominated by
    # the small errors, not the misses the price is for.)
    # The mixture (a core Gaussian and a wide one for footsteps that lurch) has its own core
    # coefficients, fitted with it by expectation-maximisation on the even seeds.
    from quadstep.motion_models.foothold_error import TAILS, FootholdErrorModel
    L = lurch_design(rows)
    even = {tail: FootholdErrorModel(coef, tail=tail) for tail in TAILS if tail != "mixture"}
    even["mixture"] = FootholdErrorModel.fit_mixture(X[fit_mask], L[fit_mask], rows[fit_mask, :2])
    log_likelihood = {tail: even[tail].axis_log_likelihood(X[test_mask], rows[test_mask, :2],
                                                           tail, L[test_mask])
                      for tail in TAILS}
    beyond = {"observed": [float(np.mean(np.abs(rows[test_mask, :2]) > d))
                           for d in TAIL_DISTANCES_M]}
    for name in TAILS:
        beyond[name] = [float(np.mean(even[name].beyond(X[test_mask], d, name, L[test_mask])))
                        for d in TAIL_DISTANCES_M]
    observed = np.maximum(beyond["observed"], 1e-6)
    calibration = {tail: float(np.mean(np.abs(np.log(np.maximum(beyond[tail], 1e-9) / observed))))
                   for tail in TAILS}
    tail = min(TAILS, key=lambda name: calibration[name])
    result = {"walks": len(walks), "footsteps": int(len(rows)), "features": FEATURES,
              "tail": tail, "held_out_log_likelihood_per_axis": log_likelihood,
              "held_out_tail_calibration": calibration, "held_out_beyond": beyond,
              "coef": coef.tolist(), "conditions": table,
              "reasons": {r: sum(w[1] == r for w in walks) for r in sorted({w[1] for w in walks})},
              "held_out": {"mae": float(np.abs(norm[test_mask] - predicted[test_mask]).mean()),
                           "constant_mae": float(np.abs(norm[test_mask] - norm[fit_mask].mean()).mean()),
                           "ratio_quantiles": {q: float(np.percentile(ratio[test_mask], q))
                                               for q in (50, 90, 95, 99)}}}
    lines = ["# Foothold error of the motion models in closed loop, and what it depends on", "",
             "Produced by `.venv/bin/python analysis/foothold_error.py "
             + shlex.join(argv or sys.argv[1:]) + "`: "
             f"{len(walks)} walks (seeds {seeds[0]}-{seeds[-1]}), {len(rows)} swing feet; "
             "error = |measured - predicted swing-foot displacement| (m).", "",
             "| condition | swing feet | median | 90 % | 99 % | beyond 6 cm |",
             "| --- | --- | --- | --- | --- | --- |"]
    for row in table:
        lines.append(f"| {row['condition']} | {row['footsteps']} | " + " | ".join(
            f"{row.get(f'q{q}', float('nan')):.3f}" for q in (50, 90, 99))
            + f" | {100 * row.get('beyond_6cm', float('nan')):.1f} % |")
    lines += ["", "Mean absolute error fitted on even seeds (non-negative least squares): "
              + ", ".join(f"{c:.4f} x {f}" for c, f in zip(coef, FEATURES)) + ".",
              f"Held-out (odd seeds) absolute deviation {result['held_out']['mae']:.4f} m "
              f"against {result['held_out']['constant_mae']:.4f} m for a constant; error / "
              "model quantiles " + ", ".join(f"{q} %: {v:.2f}" for q, v in
                                             result["held_out"]["ratio_quantiles"].items()) + ".",
              "Per-axis error distribution on the held-out walks: the share of errors beyond "
              "d, observed against each tail's prediction (the tail whose mean |log(predicted / "
              "observed)| is smaller is the model's):", "",
              "| d (m) | observed | " + " | ".join(TAILS) + " |",
              "| --- | --- | " + " | ".join("---" for _ in TAILS) + " |"]
    for k, d in enumerate(TAIL_DISTANCES_M):
        lines.append(f"| {d:.2f} | {beyond['observed'][k]:.4f} | "
                     + " | ".join(f"{beyond[name][k]:.4f}" for name in TAILS) + " |")
    lines += ["", "Mean |log(predicted / observed)|: " + ", ".join(
        f"{name} {calibration[name]:.3f}" for name in TAILS) + "; mean log-likelihood per axis: "
        + ", ".join(f"{name} {log_likelihood[name]:.3f}" for name in TAILS)
        + f". The model's tail: **{tail}**."]
    lines += ["", "Walk outcomes: " + "; ".join(f"{r}: {n}" for r, n in result["reasons"].items()) + "."]
    # The model the planner uses: fitted on every walk.
    from quadstep.motion_models import default_model_set_dir
    meta = {
        "source": "analysis/foothold_error.py", "walks": len(walks),
        "seeds": [seeds[0], seeds[-1]], "swing_feet": int(len(rows)),
        "generator": ("analysis/terrain_correction.py benchmark_training_scenario"
                      if args.source == "benchmark" else
                      "analysis/terrain_correction.py training_scenario"),
        "planner": (f"PlannerConfig defaults with {args.walk_set or 'no overrides'}"
                    if args.source == "benchmark" else "PlannerConfig defaults (scenario_1)")
        + ", N = 5, truth map"
        + (f", the controller of {args.controller_from}" if args.controller_from else ""),
        "tail": f"chosen by the held-out tail calibration (mean |log(predicted / observed)|): "
                f"{calibration}"}
    model = (FootholdErrorModel.fit_mixture(X, L, rows[:, :2], meta) if tail == "mixture"
             else FootholdErrorModel.fit(X, norm, meta, tail))
    result["model_coef"] = model.coef.tolist()
    if model.tail == "mixture":
        result["model_lurch_coef"] = model.lurch_coef.tolist()
        result["model_lurch_spread_m"] = model.lurch_spread_m
        share = model.lurch_probability(L)
        lines += ["", "The mixture's lurch (fitted on every walk): P(lurch) = logistic("
                  + ", ".join(f"{c:+.2f} x {f}" for c, f in zip(model.lurch_coef, LURCH_FEATURES))
                  + f"), a lurch's per-axis spread {model.lurch_spread_m:.3f} m; the mean "
                  f"P(lurch) {share.mean():.3f} over all swing feet, "
                  f"{share[L[:, 1] > 0.03].mean() if (L[:, 1] > 0.03).any() else float('nan'):.3f} "
                  "where a foot and its partner differ by more than 3 cm of step down."]
    lines += ["", "Written to the model set (fitted on every walk): "
              + ", ".join(f"{c:.4f} x {f}" for c, f in zip(model.coef, FEATURES)) + "."]
    if not args.no_write:
        print("wrote", model.save(args.models or default_model_set_dir()))
    os.makedirs(RESULTS, exist_ok=True)
    with open(os.path.join(RESULTS, f"{args.name}.json"), "w") as f:
        json.dump(result, f, indent=1)
    with open(os.path.join(RESULTS, f"{args.name}.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
