"""The planner core against the one it replaced, timed side by side in one run:
analysis/results/planner_core_speed.{md,json}.

    .venv/bin/python analysis/planner_core_speed.py [--repeats 3] [--old-commit a112173]

The old core (src/quadstep/planning/astar.py at --old-commit, the numpy search with its
affine fast path) is read from git and imported beside the current one. Every problem of
`quadstep bench planner` (bench.make_problems) is planned by both, alternately, `--repeats`
times each, with the paper's 11 forward speeds (PlannerConfig's defaults until issue 14) and
with scenarios/paper.yaml's planner block of then (39 actions and two foothold rules), at
N = 3, 5 and 7, each as PlannerSystem calls it (the old core: astar_plan per replan; the
new one: an AStarPlanner set up once, then plan per replan). Reported per core: median and
p99 of the wall time per plan and of the time per expansion (a plan's time over its
expansions), and how many first commands differ.
"""

import argparse
import dataclasses as dc
import datetime
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
import types

import numpy as np

from quadstep.motion_models import MotionModelSet, default_model_set_dir
from quadstep.planning import astar
from quadstep.planning.bench import make_problems
from quadstep.scenario import PlannerConfig

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")


def load_old_core(commit):
    """The planner module at `commit`, imported from git under another name."""
    source = subprocess.run(["git", "-C", ROOT, "show", f"{commit}:src/quadstep/planning/astar.py"],
                            check=True, capture_output=True, text=True).stdout
    folder = tempfile.mkdtemp(prefix="quadstep_old_core_")
    path = os.path.join(folder, "astar_old.py")
    with open(path, "w") as f:
        f.write(source)
    spec = importlib.util.spec_from_file_location("quadstep_astar_old", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def flat_config(config):
    """The old core's view of a PlannerConfig: every field at the top level, -1 for an
    automatic lateral goal tolerance."""
    fields = {f.name: getattr(config, f.name) for f in dc.fields(config)}
    rules = fields.pop("foothold_rules", None)
    if rules is not None:
        fields.update({f.name: getattr(rules, f.name) for f in dc.fields(rules)})
    if fields.get("goal_lateral_tolerance_m") is None:
        fields["goal_lateral_tolerance_m"] = -1.0
    return types.SimpleNamespace(**fields)


def _summary(plan_ms, per_expansion_us):
    t, e = np.asarray(plan_ms), np.asarray(per_expansion_us)
    return {"median_ms": float(np.median(t)), "p99_ms": float(np.percentile(t, 99)),
            "max_ms": float(t.max()), "us_per_expansion_median": float(np.median(e)),
            "us_per_expansion_p99": float(np.percentile(e, 99))}


def time_both(old, problems, models, old_models, config, repeats):
    old_config = flat_config(config)
    times = {"old": ([], []), "new": ([], [])}
    differ = 0
    planners = {}       # the new core set up once per tolerances, as PlannerSystem does
    for problem in problems:
        kwargs = dict(goal_tolerance_m=problem.goal_tolerance_m, d_max_m=problem.d_max_m)
        key = tuple(kwargs.values())
        if key not in planners:
            planners[key] = astar.AStarPlanner(models, config, **kwargs)
        new_plan = planners[key].plan
        for _ in range(repeats):
            firsts = []
            for label, plan_fn in (
                    ("old", lambda: old.astar_plan(problem.start, problem.goal_xy, old_models,
                                                   problem.costmap, old_config, **kwargs)),
                    ("new", lambda: new_plan(problem.start, problem.goal_xy, problem.costmap))):
                t0 = time.perf_counter()
                plan = plan_fn()
                elapsed = time.perf_counter() - t0
                times[label][0].append(elapsed * 1e3)
                times[label][1].append(elapsed * 1e6 / max(plan.expansions, 1))
                firsts.append(plan.first_command.tolist())
            differ += firsts[0] != firsts[1]
    return {label: _summary(*values) for label, values in times.items()} | {
        "first_commands_differ": differ, "plans": len(problems) * repeats}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--old-commit", default="a112173")
    parser.add_argument("--out", default=RESULTS)
    args = parser.parse_args(argv)
    old = load_old_core(args.old_commit)
    models = MotionModelSet.load(default_model_set_dir())
    old_models = old.fast_models(models)
    problems = make_problems(None, ("scenario_1", "scenario_2", "scenario_3"),
                             (0.0, 0.3, 0.6, 0.9), 0.05)
    # The two settings this comparison was first made with, spelled out: PlannerConfig's
    # defaults then (the paper's 11 forward speeds) and scenarios/paper.yaml's planner block
    # then (39 actions and two foothold rules); both files have changed since.
    paper = PlannerConfig(forward_speed_min_mps=0.0, lateral_speeds_mps=[])
    settings = {"the paper's action set (11 actions)": paper,
                "paper.yaml's former block (39 actions)": dc.replace(
                    paper, yaw_rates_radps=[-0.1, 0.1], forward_speed_min_mps=-0.2,
                    foothold_rules=dc.replace(paper.foothold_rules, step_up_margin_m=0.05,
                                              level_change_max_speed_change_mps=0.7))}
    # Untimed, as in `quadstep bench planner`: one pass over every problem (compilation,
    # memo tables, each costmap's first look-up).
    time_both(old, problems, models, old_models, PlannerConfig(horizon=3), 1)
    result = {"old_commit": args.old_commit, "problems": len(problems), "repeats": args.repeats,
              "load_average": round(os.getloadavg()[0], 2), "date": datetime.date.today().isoformat(),
              "settings": {}}
    for label, config in settings.items():
        for horizon in (3, 5, 7):
            stats = time_both(old, problems, models, old_models, dc.replace(config, horizon=horizon),
                              args.repeats)
            result["settings"][f"{label} N={horizon}"] = stats
            print(f"{label} N={horizon}: old {stats['old']['us_per_expansion_median']:.1f} us/exp, "
                  f"new {stats['new']['us_per_expansion_median']:.1f} us/exp; p99 "
                  f"{stats['old']['p99_ms']:.3f} / {stats['new']['p99_ms']:.3f} ms", flush=True)
    lines = ["# The planner core against the one it replaced, side by side",
             "",
             f"Produced by `.venv/bin/python analysis/planner_core_speed.py --repeats {args.repeats}"
             f" --old-commit {args.old_commit}` on {result['date']} (2 cores, 1-minute load "
             f"average {result['load_average']} at the start). {result['problems']} problems of "
             f"`quadstep bench planner`, each planned {args.repeats} times by each core, "
             "alternately. Time per expansion: a plan's wall time over its expansions "
             "(median and p99 over plans).",
             "",
             "| settings | N | old µs/expansion | new µs/expansion | ratio | old median / p99 ms | "
             "new median / p99 ms | first commands differ |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for key, stats in result["settings"].items():
        label, horizon = key.rsplit(" N=", 1)
        o, n = stats["old"], stats["new"]
        lines.append(f"| {label} | {horizon} | {o['us_per_expansion_median']:.1f} | "
                     f"{n['us_per_expansion_median']:.1f} | "
                     f"{o['us_per_expansion_median'] / n['us_per_expansion_median']:.1f} | "
                     f"{o['median_ms']:.3f} / {o['p99_ms']:.3f} | {n['median_ms']:.3f} / "
                     f"{n['p99_ms']:.3f} | {stats['first_commands_differ']} of {stats['plans']} |")
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "planner_core_speed.json"), "w") as f:
        json.dump(result, f, indent=1)
    with open(os.path.join(args.out, "planner_core_speed.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
