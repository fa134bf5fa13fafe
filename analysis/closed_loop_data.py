"""Footsteps the planner's own closed loop makes on level ground, added to the motion models' data.

    .venv/bin/python analysis/closed_loop_data.py --walks 200 --first-seed 9000 \
        --closed-loop-only --out data/closed_loop          # what start_correction.py reads
    .venv/bin/python analysis/closed_loop_data.py --walks 200 --out DATA
    .venv/bin/quadstep fit --data DATA --out DIR --force     # DIR: a copy of a model set

The collected data (`quadstep collect`, data/surrogate) hold the command sequences of its
protocol: holds, steps up and down in speed, mixed episodes. The planner commands others: it
brakes before a hazard and accelerates hard after it, and every run begins with the footstep
from its first touchdown, which the data never hold (motion_models/start.py: 3.9 cm short at
1.0 m/s).

This script walks the planner (PlannerConfig's defaults without the start correction, which
is fitted on these walks; ground-truth map, the model set of --models) over terrains of the
benchmark's distribution at training seeds --first-seed on (9000 on by default: disjoint
from the tuning seeds 0-119, the test seeds 1000-1099 and the other analysis scripts'
training seeds), turns each walk's touchdowns into footstep samples
(motion_models/touchdowns.py, with the footstep from standing, as every run begins), and
keeps those whose four feet stand on one level at both ends of the footstep (all eight
ground heights within --level-tolerance): there the flat-ground models are meant to be right,
and any residual is the command history's, not the terrain's. A walk that falls loses its
last three footsteps. The output is a dataset folder: the base dataset's samples (default
data/surrogate) and the kept ones, each walk a run `closed_loop_SEED`, so that `quadstep fit`'s
held-out split holds out whole walks as it does episodes. With --closed-loop-only, the kept
footsteps alone (data/closed_loop, from which analysis/start_correction.py fits the model
set's start correction).

Measured (analysis/README.md, "the footstep from the first touchdown"): refitted on
data/surrogate plus 200 walks' level footsteps, the models predict those footsteps better
in sample, and the closed loop gets much worse; only the start correction is adopted.
"""

import argparse
import multiprocessing
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "analysis"))

# The walks' planner: the defaults without the start correction (fitted on these walks).
WALK_SET = "{start_correction: false}"


def level_footsteps(records, height_at, tolerance_m):
    """(n - 1,) bool: whether footstep k, from record k to k + 1, has all four feet on one
    level at both of its touchdowns (eight ground heights within tolerance_m)."""
    if len(records) < 2:
        return np.zeros(0, bool)
    heights = np.array([np.asarray(height_at(r.feet_W[:, 0], r.feet_W[:, 1]), float)
                        for r in records])
    both = np.concatenate([heights[:-1], heights[1:]], axis=1)
    return np.all(np.isfinite(both), axis=1) & (np.ptp(both, axis=1) <= tolerance_m)


def _walk(job):
    from terrain_correction import benchmark_training_scenario

    from quadstep.evaluation.collect import RECORDS_DROPPED_BEFORE_FALL
    from quadstep.evaluation.runs import RunTraversal
    from quadstep.motion_models.touchdowns import samples_from_touchdowns
    seed, models, tolerance_m = job
    # Without the model set's start correction: the walks are the data it is fitted on.
    scenario = benchmark_training_scenario(seed, WALK_SET)
    outcome = RunTraversal(scenario, f"closed_loop_{seed}", map_source="truth", seed=0,
                           models=models)
    reason = outcome.result["reason"]
    records = list(outcome.records)
    if not reason.startswith("reached"):
        records = records[:max(0, len(records) - RECORDS_DROPPED_BEFORE_FALL)]
    samples, _ = samples_from_touchdowns(records, f"closed_loop_{seed}", standing_start=True)
    level = level_footsteps(records, outcome.traversal.world.terrain.height_at, tolerance_m)
    index = {float(r.time_s): k for k, r in enumerate(records)}
    keep = np.array([level[index[float(t)]] for t in samples["time_s"]], bool)
    kept = {name: np.asarray(column)[keep] for name, column in samples.items()}
    return seed, reason, len(samples["time_s"]), kept


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walks", type=int, default=120)
    parser.add_argument("--first-seed", type=int, default=9000)
    parser.add_argument("--out", required=True, metavar="DIR", help="the dataset folder to write")
    parser.add_argument("--force", action="store_true", help="replace a dataset already at --out")
    parser.add_argument("--base", default=None, metavar="DIR",
                        help="the dataset whose samples come first (default: data/surrogate)")
    parser.add_argument("--closed-loop-only", action="store_true",
                        help="write the walks' kept footsteps alone, without a base dataset "
                        "(what analysis/start_correction.py reads)")
    parser.add_argument("--models", default=None, metavar="DIR",
                        help="the model set walked with (default: the surrogate's)")
    parser.add_argument("--level-tolerance", type=float, default=0.01, metavar="M",
                        help="largest spread of a kept footstep's eight ground heights (m)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)

    from quadstep.errors import UsageError
    from quadstep.motion_models.dataset import (check_dataset_output, concatenate_samples,
                                                read_dataset, write_dataset)
    try:
        if args.walks < 1:
            raise UsageError(f"--walks must be at least 1, got {args.walks}")
        if not args.level_tolerance >= 0:
            raise UsageError(f"--level-tolerance must be >= 0, got {args.level_tolerance}")
        if args.closed_loop_only and args.base:
            raise UsageError("--closed-loop-only writes no base dataset: drop --base")
        check_dataset_output(args.out, force=args.force)
        base_dir = args.base or os.path.join(ROOT, "data", "surrogate")
        base = read_dataset(base_dir)
    except UsageError as e:
        print(f"closed_loop_data.py: error: {e}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    jobs = [(seed, args.models, args.level_tolerance)
            for seed in range(args.first_seed, args.first_seed + args.walks)]
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        walks = pool.map(_walk, jobs, chunksize=1)
    parts = ([] if args.closed_loop_only else [base.columns]) + [w[3] for w in walks]
    samples = concatenate_samples(parts)
    n_walk = sum(w[2] for w in walks)
    n_kept = sum(len(w[3]["time_s"]) for w in walks)
    reasons = {}
    for w in walks:
        reasons[w[1]] = reasons.get(w[1], 0) + 1
    meta = {k: v for k, v in base.meta.items()
            if k not in ("format", "format_version", "n_samples", "n_runs",
                         "footsteps_sha256", "columns")}
    if args.closed_loop_only:
        # The walks' controller is the base's (the default surrogate); their source is ours.
        meta["source"] = {"kind": "analysis/closed_loop_data.py",
                          "terrain": "the random-terrain benchmark's packaged distribution"}
    meta["closed_loop"] = {
        "source": "analysis/closed_loop_data.py",
        "base": None if args.closed_loop_only else os.path.relpath(os.path.abspath(base_dir), ROOT),
        "base_samples": 0 if args.closed_loop_only else int(len(base.columns["time_s"])),
        "walks": args.walks, "seeds": [args.first_seed, args.first_seed + args.walks - 1],
        "terrains": "the random-terrain benchmark's packaged distribution",
        "planner": f"PlannerConfig defaults with {WALK_SET}, N = 5, truth map",
        "models": args.models or "models/motion/surrogate",
        "level_tolerance_m": args.level_tolerance,
        "walk_samples": int(n_walk), "kept_samples": int(n_kept),
        "outcomes": reasons, "wall_s": round(time.perf_counter() - t0, 1)}
    write_dataset(args.out, samples, meta)
    print(f"{args.walks} walks ({', '.join(f'{k}: {v}' for k, v in sorted(reasons.items()))}); "
          f"{n_kept} of their {n_walk} footsteps on level ground"
          + ("" if args.closed_loop_only else
             f", added to {len(base.columns['time_s'])} base samples") + f": {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
