"""Learns the motion models' terrain correction from closed-loop walks over random steps.

    .venv/bin/python analysis/terrain_correction.py            # 96 walks, writes terrain.json
    .venv/bin/python analysis/terrain_correction.py --walks 8 --no-write   # a quick look
    .venv/bin/python analysis/terrain_correction.py --source benchmark --first-seed 5000 \
        --walks 60 --models /tmp/m --skip-closed-loop       # walks on the benchmark's terrains

With `--source benchmark` the training terrains are drawn from the random-terrain
benchmark's distribution (scenarios/random_terrain.yaml) at seeds --first-seed, +1, ...
(5000 on: disjoint from the tuning seeds 0-29 and the test seeds 1000-1099), walked with
PlannerConfig's defaults, or with `--walk-set`'s overrides: `--walk-set "{terrain_correction:
true}" --models DIR` walks with DIR's own correction on, one DAgger iteration (the states
the corrected planner visits, the residuals still those of the flat-ground models).

The planner (A*, horizon 5, ground-truth map, the flat-ground models without correction)
walks over random training terrains of the paper's kind: 3-5 features 0.45-0.75 m apart,
each a step (4-7 cm high, 0.35-0.7 m long) or a gap (8-15 cm wide, across the walkway or
under one side). None of them is one of the paper's scenarios. Each footstep's residual of the flat-ground models is
regressed on its level changes (motion_models/terrain.py). The walks are split by walk into
a training and a held-out quarter to report the error with and without the correction,
per kind of level change; the correction written to models/motion/surrogate/terrain.json
is then refitted on all walks. Last, the paper's scenario_1..3 run in closed loop (9 seeds,
N = 5, both maps) with and without it. Writes analysis/results/terrain_correction.md, .json.

The correction is off by default (PlannerConfig.terrain_correction): it makes the held-out
predictions better but the closed loop worse (the table at the end of the .md).
"""

import argparse
import dataclasses as dc
import json
import multiprocessing
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "analysis", "results")
ALPHA = 5.0
# Only the level changes up: stepping up, the residual is consistent (the trunk lags 4-7 cm
# behind the flat-ground prediction); stepping down it scatters too much to correct, and a
# fitted down term made the paper scenarios' step-downs worse in closed loop.
BASE_FEATURES_DEFAULT = ("up_front", "up_rear")


def training_scenario(seed):
    """A random step terrain (seeded), with the planner that the training walks used."""
    from quadstep.scenario import Gap, LoadScenario, PlannerConfig, Point2, Step, Terrain
    base = LoadScenario(None, "scenario_2")          # its planner block, start and limits
    rng = np.random.default_rng(1000 + seed)
    features, x = [], 0.8 + rng.uniform(0.0, 0.4)
    for _ in range(int(rng.integers(3, 6))):
        kind = rng.uniform()
        if kind < 0.45:
            length = float(rng.uniform(0.35, 0.7))
            features.append(Step(x=round(x, 3), length=round(length, 3),
                                 height=round(float(rng.uniform(0.04, 0.07)), 3)))
        else:
            length = float(rng.uniform(0.08, 0.15))
            side = {}
            if kind > 0.7:
                side = dict(y_min=0.0) if rng.uniform() < 0.5 else dict(y_max=0.0)
            features.append(Gap(x=round(x, 3), width=round(length, 3), **side))
        x += length + rng.uniform(0.45, 0.75)
    goal = Point2(x=round(x + 0.2, 3), y=0.0)
    terrain = Terrain(length=x + 2.0, features=features)
    # The planner of the walks that the committed correction was learned from: yaw rates,
    # without the backward speeds and the step-up margin that scenarios/paper.yaml added later.
    planner = PlannerConfig(yaw_rates_radps=[-0.1, 0.1], terrain_correction=False)
    return dc.replace(base, goal=goal, terrain=terrain, planner=planner,
                      time_limit=3.0 * goal.x + 4.0)


def benchmark_training_scenario(seed, walk_set=None):
    """Terrain `seed` of the benchmark's packaged distribution, with PlannerConfig's
    defaults (and walk_set's overrides, a planner: block's YAML)."""
    from pydrake.common.yaml import yaml_load_typed

    from quadstep.evaluation.terrain_suite import GenerateTerrain, LoadTerrainDistribution
    from quadstep.scenario import PlannerConfig
    scenario = GenerateTerrain(LoadTerrainDistribution(), seed, f"train{seed}").scenario
    if walk_set:
        scenario = dc.replace(scenario, planner=yaml_load_typed(
            schema=PlannerConfig, data=walk_set, defaults=scenario.planner,
            allow_yaml_with_no_schema=False))
    return scenario


def _walk(job):
    from quadstep.evaluation.collect import RECORDS_DROPPED_BEFORE_FALL
    from quadstep.evaluation.runs import RunTraversal
    from quadstep.motion_models.terrain import terrain_samples
    seed, source, walk_set, models = job
    if source == "benchmark":
        scenario, run_seed = benchmark_training_scenario(seed, walk_set), 0
    else:
        scenario, run_seed = training_scenario(seed), seed % 3
    outcome = RunTraversal(scenario, f"train{seed}", map_source="truth", seed=run_seed,
                           models=models)
    terrain = outcome.traversal.world.terrain
    records = outcome.records
    if not outcome.result["reason"].startswith("reached"):
        # Not the steps that led to a fall.
        records = records[:max(0, len(records) - RECORDS_DROPPED_BEFORE_FALL)]
    features, residuals, dh = terrain_samples(records, terrain.height_at,
                                              outcome.traversal.models, f"train{seed}")
    return seed, outcome.result["reason"], features, residuals, dh


def _kind(dh, threshold=0.02):
    def one(d):
        return "up" if d > threshold else ("down" if d < -threshold else "level")
    return np.array([f"{one(a)}/{one(b)}" for a, b in dh])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walks", type=int, default=96)
    parser.add_argument("--source", choices=["paper", "benchmark"], default="paper",
                        help="training terrains: random steps and gaps of the paper's kind "
                        "(default), or the random-terrain benchmark's distribution")
    parser.add_argument("--first-seed", type=int, default=5000,
                        help="with --source benchmark: the first terrain seed (default 5000)")
    parser.add_argument("--walk-set", default=None, metavar="YAML",
                        help="with --source benchmark: the walks' planner overrides")
    parser.add_argument("--models", default=None, metavar="DIR",
                        help="the model set walked with and written to (default: the "
                        "surrogate's, models/motion/surrogate)")
    parser.add_argument("--name", default="terrain_correction",
                        help="results file name under analysis/results")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--features", nargs="+", default=list(BASE_FEATURES_DEFAULT),
                        help="the base features that may act (motion_models/terrain.py)")
    parser.add_argument("--cache", default=None, metavar="NPZ",
                        help="reuse (or save) the walks' samples in this file")
    parser.add_argument("--add-walks", nargs="+", default=[], metavar="NPZ",
                        help="earlier walks' samples (files of --cache) added to the training "
                        "walks and to the final fit: a DAgger aggregate")
    parser.add_argument("--skip-closed-loop", action="store_true",
                        help="do not run the paper's scenarios with and without it")
    parser.add_argument("--no-write", action="store_true",
                        help="report only; do not write models/motion/surrogate/terrain.json")
    args = parser.parse_args(argv)

    from quadstep.motion_models import default_model_set_dir
    from quadstep.motion_models.terrain import OUTPUTS, fit_terrain_correction
    t0 = time.perf_counter()
    if args.cache and os.path.isfile(args.cache):
        cached = np.load(args.cache, allow_pickle=False)
        walks = [(int(seed), str(reason), cached[f"X{seed}"], cached[f"R{seed}"],
                  cached[f"dh{seed}"]) for seed, reason in zip(cached["seeds"],
                                                               cached["reasons"])]
        walks = walks[:args.walks]
        seeds = [w[0] for w in walks]
        wall = float(cached["wall_s"])
    else:
        seeds = (range(args.first_seed, args.first_seed + args.walks)
                 if args.source == "benchmark" else range(args.walks))
        jobs = [(seed, args.source, args.walk_set, args.models) for seed in seeds]
        with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
            walks = pool.map(_walk, jobs, chunksize=1)
        wall = time.perf_counter() - t0
        if args.cache:
            np.savez(args.cache, wall_s=wall, seeds=[w[0] for w in walks],
                     reasons=[w[1] for w in walks],
                     **{f"{k}{w[0]}": w[i] for w in walks
                        for k, i in (("X", 2), ("R", 3), ("dh", 4))})
    reasons = [w[1] for w in walks]
    added = []
    for name in args.add_walks:
        cached = np.load(name, allow_pickle=False)
        added += [(int(seed), str(reason), cached[f"X{seed}"], cached[f"R{seed}"],
                   cached[f"dh{seed}"]) for seed, reason in zip(cached["seeds"],
                                                                cached["reasons"])]
    held_out = [w for i, w in enumerate(walks) if i % 4 == 3]
    training = [w for i, w in enumerate(walks) if i % 4 != 3] + added

    def stack(ws, i):
        return np.concatenate([w[i] for w in ws]) if ws else np.zeros((0, 1))

    fit = fit_terrain_correction(stack(training, 2), stack(training, 3), ALPHA, args.features)
    X_test, R_test, dh_test = stack(held_out, 2), stack(held_out, 3), stack(held_out, 4)
    after = R_test - fit.correction(X_test)
    kinds = _kind(dh_test)
    rows = []
    for kind in sorted(set(kinds.tolist())):
        m = kinds == kind
        rows.append({"kind": kind, "footsteps": int(m.sum()),
                     "mae_before": np.abs(R_test[m]).mean(axis=0).round(4).tolist(),
                     "mae_after": np.abs(after[m]).mean(axis=0).round(4).tolist(),
                     "bias_before": R_test[m].mean(axis=0).round(4).tolist(),
                     "bias_after": after[m].mean(axis=0).round(4).tolist()})
    final = fit_terrain_correction(stack(walks + added, 2), stack(walks + added, 3), ALPHA,
                                   args.features)
    final.meta.update({"walks": args.walks, "added_walks": len(added),
                       "added_from": [os.path.basename(n) for n in args.add_walks], "source": "analysis/terrain_correction.py",
                       "terrains": (f"benchmark distribution seeds {seeds[0]}-{seeds[-1]}"
                                    if args.source == "benchmark" else "paper-like steps"),
                       "walk_set": args.walk_set,
                       "falls_or_timeouts": int(sum(not r.startswith("reached")
                                                    for r in reasons))})
    report = {"walks": args.walks, "wall_s": round(wall, 1), "reasons": reasons,
              "held_out_walks": [w[0] for w in held_out], "outputs": list(OUTPUTS),
              "per_kind": rows, "alpha": ALPHA, "meta": final.meta}
    os.makedirs(RESULTS, exist_ok=True)
    with open(os.path.join(RESULTS, f"{args.name}.json"), "w") as f:
        json.dump(report, f, indent=1)
    command = " ".join(["analysis/terrain_correction.py"] + (argv or sys.argv[1:]))
    lines = ["# The motion models' terrain correction", "",
             f"Made by `.venv/bin/python {command}` "
             f"({args.walks} closed-loop walks over {final.meta['terrains']}, simulated in {wall:.0f} s "
             "wall; "
             f"{final.meta['falls_or_timeouts']} did not reach their goal, their last 3 "
             "footsteps dropped). Held out: every fourth walk "
             f"({len(held_out)} walks); the correction shown was fitted on the others.", "",
             "Kind: the swing pair's front/rear level change at its predicted foothold "
             "(more than 2 cm up or down). MAE of the flat-ground models' prediction before "
             "and after the correction, on the held-out walks (bias: mean error, "
             "measured - predicted).", "",
             "| kind | footsteps | CDM dx (m) | CDM dy (m) | FDM dx (m) | FDM dy (m) | "
             "CVM vx (m/s) | bias FDM dx (m) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        b, a = r["mae_before"], r["mae_after"]
        lines.append(f"| {r['kind']} | {r['footsteps']} | {b[0]:.4f} → {a[0]:.4f} | "
                     f"{b[1]:.4f} → {a[1]:.4f} | {b[3]:.4f} → {a[3]:.4f} | "
                     f"{b[4]:.4f} → {a[4]:.4f} | {b[5]:.4f} → {a[5]:.4f} | "
                     f"{r['bias_before'][3]:+.4f} → {r['bias_after'][3]:+.4f} |")
    with open(os.path.join(RESULTS, f"{args.name}.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    if args.no_write:
        return 0
    path = final.save(args.models or default_model_set_dir())
    print(f"wrote {os.path.relpath(path, ROOT)} ({final.meta['samples']} footsteps, "
          f"{final.meta['terrain_samples']} with a level change)")
    if args.skip_closed_loop:
        return 0
    # Closed loop on the paper's scenarios, with and without the correction, side by side.
    lines += ["", "## Closed loop on the paper's scenarios", "",
              f"`quadstep evaluate --scenario {' '.join(CLOSED_LOOP_SCENARIOS)} --attempts "
              f"{CLOSED_LOOP_ATTEMPTS} --horizons 5 --map truth|camera` on a copy of "
              "scenarios/paper.yaml whose planner blocks carry the setting "
              "(analysis/planner_tuning.py's method). Successes:", "",
              "| setting | truth map | camera map | failures |", "| --- | --- | --- | --- |"]
    closed_loop = {}
    for label, planner_yaml in CLOSED_LOOP_SETTINGS:
        row, failures = [], []
        for map_source in ("truth", "camera"):
            runs = _evaluate(planner_yaml, map_source)
            ok = sum(r["success"] for r in runs)
            per = [sum(r["success"] for r in runs if r["scenario"] == name)
                   for name in CLOSED_LOOP_SCENARIOS]
            row.append(f"{ok}/{len(runs)} ({' + '.join(map(str, per))})")
            failures += [f"{map_source} {r['scenario']} seed {r['seed']}: {r['reason']}"
                         for r in runs if not r["success"]]
            closed_loop.setdefault(label, {})[map_source] = runs
        lines.append(f"| {label} | {row[0]} | {row[1]} | {'; '.join(failures) or '-'} |")
    report["closed_loop"] = {k: {m: [{key: r[key] for key in ("scenario", "seed", "success",
                                                               "reason")} for r in v]
                                 for m, v in maps.items()} for k, maps in closed_loop.items()}
    with open(os.path.join(RESULTS, f"{args.name}.json"), "w") as f:
        json.dump(report, f, indent=1)
    with open(os.path.join(RESULTS, f"{args.name}.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines[-len(CLOSED_LOOP_SETTINGS) - 2:]))
    return 0


CLOSED_LOOP_SCENARIOS = ("scenario_1", "scenario_2", "scenario_3")
CLOSED_LOOP_ATTEMPTS = 9
CLOSED_LOOP_SETTINGS = [
    ("yaw rates +-0.1 rad/s (quadstep's settings before the backward speeds and the step-up "
     "margin), no correction", "{yaw_rates_radps: [-0.1, 0.1]}"),
    ("the same with the terrain correction",
     "{yaw_rates_radps: [-0.1, 0.1], terrain_correction: true}"),
]


def _evaluate(planner_yaml, map_source):
    import subprocess
    import tempfile

    from planner_tuning import scenario_file_with
    quadstep = os.path.join(ROOT, ".venv", "bin", "quadstep")
    command = [quadstep] if os.path.exists(quadstep) else [sys.executable, "-m", "quadstep"]
    with tempfile.TemporaryDirectory() as folder:
        out = os.path.join(folder, "runs.json")
        subprocess.run(command + ["evaluate", "--scenario-file",
                                  scenario_file_with(planner_yaml, folder), "--scenario",
                                  *CLOSED_LOOP_SCENARIOS, "--attempts",
                                  str(CLOSED_LOOP_ATTEMPTS), "--horizons", "5", "--map",
                                  map_source, "--json", out],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with open(out) as f:
            return json.load(f)["runs"]


if __name__ == "__main__":
    sys.exit(main())
