"""Plans every problem of `quadstep bench planner` and records each plan, so that two
versions of the planner core can be compared plan by plan.

    .venv/bin/python analysis/planner_core_check.py --out plans.json
    .venv/bin/python analysis/planner_core_check.py --compare analysis/results/planner_core_a112173.json

Each problem (584: scenario_1..3's approach states, bench.make_problems) is planned at
horizons 3, 5 and 7 with five planner settings: PlannerConfig's defaults (the paper's 11
forward speeds), scenarios/paper.yaml's block (39 actions, the step-up margin and the
speed-change limit), the same with every optional foothold rule on, the same with the
terrain correction, and the bench's widened set (lateral speeds and yaw rates). The record
of a plan: first command, cost, first-step cost, status, depth, expansions and all its
commands. `--compare` reruns them and reports every plan whose first command differs or
whose cost differs by more than 1e-9 (exit 1 if any does).

It uses only the planner's public interface (astar_plan, MotionModelSet, PlannerConfig),
so the same script runs on old and new commits.
"""

import argparse
import dataclasses as dc
import json
import sys

import numpy as np

from quadstep.motion_models import MotionModelSet, default_model_set_dir
from quadstep.planning import astar
from quadstep.planning.bench import make_problems
from quadstep.scenario import LoadScenario

HORIZONS = (3, 5, 7)
NAMES = ("scenario_1", "scenario_2", "scenario_3")


def _set_rule(config, name, value):
    """Sets an optional foothold rule, wherever this version of PlannerConfig keeps it."""
    group = getattr(config, "foothold_rules", None)
    if group is not None and hasattr(group, name):
        return dc.replace(config, foothold_rules=dc.replace(group, **{name: value}))
    return dc.replace(config, **{name: value})


def settings():
    """{label: (PlannerConfig without its horizon, use the terrain correction)}."""
    paper_block = LoadScenario(None, "scenario_1").planner
    default = type(paper_block)()
    every_rule = paper_block
    for name, value in (("max_foot_height_change_m", 0.08), ("clearance_per_speed_change_s", 0.02),
                        ("step_up_margin_feet", "any")):
        every_rule = _set_rule(every_rule, name, value)
    widened = dc.replace(default, lateral_speeds_mps=[-0.1, 0.1], yaw_rates_radps=[-0.2, 0.2],
                         yaw_resolution_rad=0.02)
    # No time budget: a plan that hits it depends on the machine's speed, not on the code.
    return {label: (dc.replace(config, time_budget_s=120.0), terrain)
            for label, config, terrain in (("defaults", default, False),
                                           ("paper.yaml", paper_block, False),
                                           ("every rule", every_rule, False),
                                           ("terrain correction", paper_block, True),
                                           ("widened", widened, False))}


def run_all():
    models = MotionModelSet.load(default_model_set_dir())
    # The path the bench and PlannerSystem took in versions that linearised the model set.
    search_models = astar.fast_models(models) if hasattr(astar, "fast_models") else models
    problems = make_problems(None, NAMES, (0.0, 0.3, 0.6, 0.9), 0.05)
    records = {}
    for label, (config, use_terrain) in settings().items():
        terrain = models.terrain if use_terrain else None
        for horizon in HORIZONS:
            configured = dc.replace(config, horizon=horizon)
            rows = []
            for problem in problems:
                plan = astar.astar_plan(problem.start, problem.goal_xy, search_models,
                                        problem.costmap, configured,
                                        goal_tolerance_m=problem.goal_tolerance_m,
                                        d_max_m=problem.d_max_m, terrain=terrain)
                rows.append({"first_command": plan.first_command.tolist(),
                             "cost": plan.cost, "first_step_cost": plan.first_step_cost,
                             "status": plan.status, "depth": plan.depth,
                             "expansions": plan.expansions,
                             "commands": np.asarray(plan.commands).tolist()})
            records[f"{label} N={horizon}"] = rows
    return {"problems": len(problems), "records": records}


def compare(before, after) -> int:
    differences = 0
    for key, rows in before["records"].items():
        new_rows = after["records"][key]
        first, cost, plans, expansions = 0, 0, 0, 0
        for i, (old, new) in enumerate(zip(rows, new_rows)):
            if old["first_command"] != new["first_command"]:
                first += 1
                print(f"  {key} problem {i}: first command {old['first_command']} -> "
                      f"{new['first_command']} (cost {old['cost']:.9f} -> {new['cost']:.9f}, "
                      f"{old['status']} -> {new['status']})")
            elif abs(old["cost"] - new["cost"]) > 1e-9:
                cost += 1
                print(f"  {key} problem {i}: cost {old['cost']:.12f} -> {new['cost']:.12f}")
            plans += old["commands"] != new["commands"]
            expansions += old["expansions"] != new["expansions"]
        print(f"{key}: {len(rows)} plans, first command differs {first}, cost differs {cost}, "
              f"whole plan differs {plans}, expansions differ {expansions}")
        differences += first + cost
    return differences


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="write the plans as JSON")
    parser.add_argument("--compare", metavar="BEFORE.json", help="compare with recorded plans")
    args = parser.parse_args(argv)
    if not args.out and not args.compare:
        parser.error("give --out, --compare or both")
    if args.compare:
        with open(args.compare) as f:
            before = json.load(f)
    result = run_all()
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f)
    if args.compare:
        differences = compare(before, result)
        print(f"{differences} plans differ in their first command or cost")
        return 1 if differences else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
