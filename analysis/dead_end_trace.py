"""A dead end traced replan by replan: what the search chose, and what a deep search from
the same state finds.

    .venv/bin/python analysis/dead_end_trace.py --seed 77 --map truth --depth 10

Runs one terrain of the benchmark's distribution (tuning seed `--seed`, tag "tuning") in
closed loop with the defaults, keeping every planner call's start state and costmap. Then,
for the first `--replans` calls, plans again from the same state with a deep search: the
escape search (a node that steps in place does not end it), `--depth` footsteps deep,
with `--budget` expansions and no clock. Prints, per call, the simulated time, the CoM's
x and forward speed, the plan's forward commands and where its last footstep puts the CoM,
for the search that ran and for the deep one. A state from which even the deep search
ends before the hazard is one that no longer has a way through in the planner's own
model of the robot.
"""

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))


def _end_x(plan):
    return float(plan.com_poses_W[-1][0]) if len(plan.commands) else float("nan")


def _speeds(plan):
    return "[" + ", ".join(f"{c[0]:.1f}" for c in plan.commands) + "]"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, required=True, help="tuning seed of the terrain")
    parser.add_argument("--map", default="truth", choices=["truth", "camera"])
    parser.add_argument("--depth", type=int, default=10, help="the deep search's footsteps")
    parser.add_argument("--budget", type=int, default=300_000,
                        help="the deep search's expansions")
    parser.add_argument("--replans", type=int, default=8, help="planner calls to search again")
    args = parser.parse_args(argv)
    if args.depth < 1 or args.budget < 1 or args.replans < 0:
        print("error: --depth and --budget must be at least 1, --replans at least 0",
              file=sys.stderr)
        return 2

    from quadstep.evaluation.runs import RunTraversal
    from quadstep.evaluation.terrain_suite import LoadTerrainDistribution, TerrainSuite
    from quadstep.planning.astar import AStarPlanner
    from quadstep.scenario import DumpScenario, LoadScenarioFromString

    terrain = TerrainSuite(LoadTerrainDistribution(None), [args.seed], "tuning",
                           distribution_folder=os.path.join(ROOT, "scenarios"))[0]
    scenario = LoadScenarioFromString(DumpScenario(terrain.scenario, terrain.name, ""),
                                      terrain.name)
    calls = []
    search = AStarPlanner.plan

    def kept(self, start, goal_xy, costmap, escape=False, previous=None):
        plan = search(self, start, goal_xy, costmap, escape, previous)
        calls.append((self, start, goal_xy, costmap, escape, previous, plan))
        return plan

    AStarPlanner.plan = kept
    try:
        outcome = RunTraversal(scenario, terrain.name, map_source=args.map, seed=0,
                               keep_plans=True)
    finally:
        AStarPlanner.plan = search
    print(f"{terrain.name} ({args.map} map): {outcome.result['reason']}")
    print(terrain.scenario.description)
    print("feet x: RL RR (rear), FL FR (front), at the call's touchdown (m)")
    times = [plan.time_s for plan in outcome.plans]
    print(f"{'call':>4} {'t (s)':>6} {'CoM x':>6} {'vx':>5} {'rear x':>11} {'front x':>11}"
          f"  search that ran (status, "
          f"end x, vx commands)  |  deep search, {args.depth} footsteps (status, "
          f"expansions, end x, vx commands)")
    for k, (planner, start, goal_xy, costmap, escape, previous, plan) in enumerate(
            calls[:args.replans]):
        # The planner's own escape settings, deepened for this call only (horizon,
        # wall-clock budget, expansions): the same models, rules and terrain as it ran.
        settings = planner._escape
        planner._escape = (args.depth, 1e9, float(args.budget)) + tuple(settings[3:])
        try:
            deep = search(planner, start, goal_xy, costmap, True, previous)
        finally:
            planner._escape = settings
        t = times[k] if k < len(times) else float("nan")
        feet_x = start.feet_W[:, 0]   # FL, FR, RL, RR
        print(f"{k:>4} {t:6.2f} {start.p_com_W[0]:6.2f} {start.v_com_B[0]:5.2f} "
              f"{feet_x[2]:5.2f} {feet_x[3]:5.2f} {feet_x[0]:5.2f} {feet_x[1]:5.2f}  "
              f"{'escape ' if escape else ''}{plan.status} {_end_x(plan):.2f} {_speeds(plan)}"
              f"  |  {deep.status} {deep.expansions} {_end_x(deep):.2f} {_speeds(deep)}",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
