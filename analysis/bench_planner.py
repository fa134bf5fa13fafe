"""Planning time of the A* planner alone: analysis/results/bench_planner.{md,json}.

    .venv/bin/python analysis/bench_planner.py [--repeats 3] [--quick]

Runs the `quadstep bench planner` benchmark (quadstep.planning.bench) two ways on the
same problems, both with the planner's default model set (models/motion/surrogate):
  1. the default configuration, the paper's action set and the widened one
     (-> bench_planner.json, the command's JSON);
  2. goal_lateral_tolerance_m = 0 (the goal disc only, instead of the default along-heading
     test for a forward-only action set): the real model's lateral drift then puts the disc
     out of reach near the goal and the search turns breadth-first there
     (-> bench_planner_variants.json)
and writes bench_planner.md with the paper's figures beside ours and the command lines.
"""

import argparse
import datetime
import os
import platform
import sys

from quadstep.files import write_json_atomic, write_text_atomic
from quadstep.planning.bench import PAPER_MS, format_table, run_bench
from quadstep.scenario import PlannerConfig

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")


def _row(label, stats):
    return (f"| {label} | {stats['median_ms']:.3f} | {stats['p99_ms']:.3f} | "
            f"{stats['max_ms']:.3f} | {stats['us_per_expansion_median']:.1f} | "
            f"{stats['cpu_ms']['median']:.3f} | "
            f"{stats['expansions']['median']:.0f} / {stats['expansions']['max']} | "
            f"{stats['over_10ms']} ({stats['over_10ms_cpu']} in CPU time) |")


_config = PlannerConfig()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="fewer problems (a smoke run)")
    parser.add_argument("--out", default=RESULTS)
    args = parser.parse_args(argv)
    common = dict(repeats=args.repeats, step_m=0.2 if args.quick else 0.05,
                  progress=lambda line: print(line, flush=True))

    main_result = run_bench(**common)
    lateral = run_bench(widened=False, goal_lateral_tolerance_m=0.0, **common)
    variants = {"goal_disc_only": lateral}

    command = "PYTHONPATH=src .venv/bin/python analysis/bench_planner.py"
    command += f" --repeats {args.repeats}" if args.repeats != 3 else ""
    command += " --quick" if args.quick else ""
    lines = [
        "# Planning time of the A* planner alone",
        "",
        f"Produced by `{command}` on {datetime.date.today().isoformat()} "
        f"({platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"{os.cpu_count()} cores, 1-minute load average {main_result['load_average']} at the "
        "start: other engineers' jobs shared the machine, so the tails include preemption; "
        "the CPU-time median is the search's own time).",
        "The same figures come from `quadstep bench planner --horizons 3 5 7 --json "
        "analysis/results/bench_planner.json` (the first part of this script).",
        "",
        f"Problems: {main_result['problems']} touchdown states on straight approaches to the "
        "goals of scenario_1..3 (CoM every "
        f"{main_result['step_m']} m from the start, at {main_result['speeds_mps']} m/s in "
        "steady state, feet at the real Aliengo's mean stance staggered by a quarter stride, "
        "states whose feet stand on unsafe cells left out), each with the ground-truth foot "
        "costmap of its map window (truth_elevation_grid + build_costmap); each planned "
        f"{main_result['repeats']} times. Models: `{os.path.relpath(main_result['models'])}` "
        "(the compiled search evaluates their polynomial form). Planner: `PlannerConfig()` defaults "
        f"(weights {_config.step_cost:g} / {_config.goal_weight_per_m:g} / "
        f"{_config.foot_weight_per_m:g}, d_max 0.12 m, clearance {_config.min_foot_clearance_m:g} m, "
        f"duplicate cells {_config.com_resolution_m:g} m, time budget "
        f"{1e3 * _config.time_budget_s:g} ms, no height-change check, automatic goal test: along "
        "the heading for the forward-only set). Times: wall clock around astar_plan, ms.",
        "",
        "## Against the paper (target: median at most half of the paper's, no replan over 10 ms)",
        "",
        format_table(main_result),
        "",
        "## Variants (paper action set)",
        "",
        "| variant | N | median (ms) | p99 | max | µs per expansion (median) | CPU median | "
        "expansions median / max | over 10 ms |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, result in (("default", main_result),
                          ("goal disc only (goal_lateral_tolerance_m 0)", lateral)):
        for horizon, stats in result["horizons"].items():
            lines.append(_row(f"{label} | {horizon}", stats))
    for horizon, stats in main_result["widened"].items():
        lines.append(_row(f"widened ({stats['actions']} actions) | {horizon}", stats))
    lines += [
        "",
        "Paper (Table II, C++ on the robot's computer): "
        + "; ".join(f"{name} " + "/".join(f"{v:.3f}" for v in PAPER_MS[name].values())
                    + " ms at N = 3/5/7" for name in PAPER_MS) + ".",
        "",
        "Statuses: `horizon` includes stepping in place (a stop); `no_safe_step` are states "
        "too fast and too close to a gap edge for any command (the closed loop does not reach "
        "them); `time_budget` plans hit PlannerConfig.time_budget_s (8 ms) and returned the "
        "deepest safe sequence found. The widened set is forward x {0, +-0.1 m/s lateral} x "
        "{0, +-0.2 rad/s yaw} with yaw in the duplicate key (0.02 rad). "
        f"Models of the widened set: {main_result['widened_models']}"
        + (" (bench.isotropic_extension: a model set that never saw lateral or yaw commands "
           "predicts them as 0, which makes the 9 variants of each forward speed twins; "
           "these figures then measure the search's cost, not a validated sideways model)."
           if "synthetic" in main_result["widened_models"] else "."),
        "",
    ]
    os.makedirs(args.out, exist_ok=True)
    write_json_atomic(os.path.join(args.out, "bench_planner.json"), main_result)
    write_json_atomic(os.path.join(args.out, "bench_planner_variants.json"), variants)
    write_text_atomic(os.path.join(args.out, "bench_planner.md"), "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
