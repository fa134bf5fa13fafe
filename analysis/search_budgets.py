"""How much of its budget each search uses in closed loop, on the benchmark's tuning seeds:
every planner call's expansions, wall-clock time and status, for the normal search and the
escape search apart. Writes analysis/results/<name>.md and .json.

    .venv/bin/python analysis/search_budgets.py --terrains 60 --first-seed 0 --maps truth camera
    .venv/bin/python analysis/search_budgets.py --planner-set "{expansion_budget: 0}" --name X

The planner's budgets are counted in expansions (`expansion_budget`,
`escape_expansion_budget`), with wall-clock budgets (`time_budget_s`,
`escape_time_budget_s`) behind them. A count gives the same plan on any machine; a clock
does not. This script measures what a count costs in time on this machine, while the sweep
runs as many simulations at a time as it has workers (the load a sweep puts on it): the
time per expansion of the calls that expanded at least MIN_EXPANSIONS nodes (fewer are
dominated by the call's fixed cost), its median and 99th percentile, and so the count that
a wall-clock budget buys at that 99th percentile. It also counts the calls that ended on a
budget, and of those, the ones that ended on the clock.
"""

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "src"))
sys.path.insert(0, HERE)

from quadstep.evaluation.cluster import FinishedResults  # noqa: E402
from unsafe_footholds import add_suite_arguments, tuning_terrains  # noqa: E402

# Calls that expanded fewer nodes than this are left out of the time per expansion.
MIN_EXPANSIONS = 100
SEARCHES = ("normal", "escape")


def one_run(scenario_text, name, map_source, planner_set):
    """One run's outcome and every planner call's (escape, expansions, ms, status)."""
    from quadstep.evaluation.runs import RunTraversal
    from quadstep.planning.astar import AStarPlanner
    from quadstep.scenario import LoadScenarioFromString
    from unsafe_footholds import with_planner_set
    scenario = with_planner_set(LoadScenarioFromString(scenario_text, name), planner_set)
    calls = []
    search = AStarPlanner.plan

    def recorded(self, start, goal_xy, costmap, escape=False, previous=None):
        plan = search(self, start, goal_xy, costmap, escape, previous)
        calls.append((bool(escape), int(plan.expansions), float(plan.planning_time_ms),
                      plan.status))
        return plan

    AStarPlanner.plan = recorded
    try:
        outcome = RunTraversal(scenario, name, map_source=map_source, seed=0)
    finally:
        AStarPlanner.plan = search
    result = outcome.result
    return {"name": name, "map": map_source, "success": result["success"],
            "reason": result["reason"], "calls": calls,
            "budgets": {"expansion_budget": scenario.planner.expansion_budget,
                        "time_budget_s": scenario.planner.time_budget_s,
                        "escape_expansion_budget": scenario.planner.escape_expansion_budget,
                        "escape_time_budget_s": scenario.planner.escape_time_budget_s}}


def search_statistics(calls, expansion_budget, time_budget_s) -> dict:
    """The figures of one search's calls [(expansions, ms, status)]."""
    if not calls:
        return {"calls": 0}
    expansions = np.array([c[0] for c in calls], dtype=float)
    ms = np.array([c[1] for c in calls], dtype=float)
    budget = np.array([c[2] == "time_budget" for c in calls])
    on_count = budget & (expansions >= expansion_budget) if expansion_budget > 0 else \
        np.zeros_like(budget)
    big = expansions >= MIN_EXPANSIONS
    us = 1000.0 * ms[big] / expansions[big]
    stats = {
        "calls": int(len(calls)),
        "expansions": {"median": float(np.median(expansions)),
                       "p99": float(np.percentile(expansions, 99)),
                       "max": int(np.max(expansions))},
        "ms": {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)),
               "max": float(np.max(ms))},
        "over_10ms": int(np.sum(ms > 10.0)),
        "ended_on_budget": int(np.sum(budget)),
        "ended_on_the_clock": int(np.sum(budget & ~on_count)),
        f"calls_over_{MIN_EXPANSIONS}_expansions": int(np.sum(big)),
    }
    if us.size:
        p99 = float(np.percentile(us, 99))
        stats["us_per_expansion"] = {"median": float(np.median(us)), "p99": p99}
        stats["expansions_the_time_budget_buys_at_p99"] = int(1e6 * time_budget_s / p99)
    return stats


def summarise(runs) -> dict:
    summary = {}
    for map_source in sorted({r["map"] for r in runs}):
        mine = [r for r in runs if r["map"] == map_source]
        budgets = mine[0]["budgets"]
        entry = {"runs": len(mine), "successes": int(sum(r["success"] for r in mine))}
        for search in SEARCHES:
            escape = search == "escape"
            calls = [c[1:] for r in mine for c in r["calls"] if c[0] == escape]
            prefix = "escape_" if escape else ""
            entry[search] = search_statistics(calls, budgets[f"{prefix}expansion_budget"],
                                              budgets[f"{prefix}time_budget_s"])
        summary[map_source] = entry
    return summary


def format_markdown(summary, budgets) -> str:
    lines = ["| map | search | calls | expansions median / p99 / max | ms median / p99 / max | "
             "over 10 ms | µs per expansion median / p99 (calls) | ended on a budget "
             "(on the clock) | expansions the time budget buys at p99 |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for map_source, entry in summary.items():
        for search in SEARCHES:
            s = entry[search]
            if not s["calls"]:
                lines.append(f"| {map_source} | {search} | 0 | | | | | | |")
                continue
            us = s.get("us_per_expansion")
            lines.append(
                f"| {map_source} | {search} | {s['calls']} | "
                f"{s['expansions']['median']:.0f} / {s['expansions']['p99']:.0f} / "
                f"{s['expansions']['max']} | {s['ms']['median']:.2f} / {s['ms']['p99']:.2f} / "
                f"{s['ms']['max']:.2f} | {s['over_10ms']} | "
                + (f"{us['median']:.1f} / {us['p99']:.1f} "
                   f"({s[f'calls_over_{MIN_EXPANSIONS}_expansions']})" if us else "")
                + f" | {s['ended_on_budget']} ({s['ended_on_the_clock']}) | "
                + (f"{s['expansions_the_time_budget_buys_at_p99']}" if us else "") + " |")
    lines += ["", "| map | runs | successes |", "| --- | --- | --- |"]
    lines += [f"| {m} | {e['runs']} | {e['successes']} |" for m, e in summary.items()]
    lines += ["", "Budgets: " + ", ".join(f"`{k}` {v:g}" for k, v in budgets.items())
              + " (0: none)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_suite_arguments(parser, terrains=60, maps=["truth", "camera"])
    parser.add_argument("--name", default="search_budgets")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)

    from quadstep.errors import UsageError
    from quadstep.files import check_output_file, write_json_atomic, write_text_atomic
    from quadstep.scenario import DumpScenario
    out_md = os.path.join(ROOT, "analysis", "results", f"{args.name}.md")
    out_json = os.path.join(ROOT, "analysis", "results", f"{args.name}.json")
    try:
        if args.terrains < 1 or args.workers < 1:
            raise UsageError("--terrains and --workers must be at least 1")
        if not args.no_write:
            for path in (out_md, out_json):
                check_output_file(path)
        terrains = tuning_terrains(args)
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    seeds = range(args.first_seed, args.first_seed + args.terrains)
    tasks = [(i, (DumpScenario(t.scenario, t.name, ""), t.name, m, args.planner_set))
             for i, (t, m) in enumerate((t, m) for t in terrains for m in args.maps)]
    runs = FinishedResults(one_run, tasks, args.workers, each=lambda result: print(
        f"{result['name']} {result['map']}: {result['reason']}", flush=True))
    if len(runs) < len(tasks):
        print(f"error: {len(tasks) - len(runs)} of {len(tasks)} runs crashed (above); nothing "
              f"written", file=sys.stderr)
        return 1
    runs.sort(key=lambda r: (r["map"], int(r["name"].rsplit("_", 1)[1])))
    summary = summarise(runs)
    command = ("`.venv/bin/python analysis/search_budgets.py "
               + (f"--distribution {args.distribution} " if args.distribution else "")
               + f"--terrains {args.terrains} --first-seed {args.first_seed} "
               f"--maps {' '.join(args.maps)} --workers {args.workers}"
               + (f" --planner-set \"{args.planner_set}\"" if args.planner_set else "")
               + (f" --name {args.name}" if args.name != "search_budgets" else "") + "`")
    text = (f"# The searches' budgets in closed loop, tuning seeds {seeds[0]}-{seeds[-1]}\n\n"
            f"Produced by {command} ({args.workers} simulations at a time on "
            f"{os.cpu_count()} cores). Time per expansion: the calls of at least "
            f"{MIN_EXPANSIONS} expansions.\n\n" + format_markdown(summary, runs[0]["budgets"]))
    print(text)
    if not args.no_write:
        write_text_atomic(out_md, text)
        write_json_atomic(out_json, {"command": command, "seeds": [seeds[0], seeds[-1]],
                                     "workers": args.workers, "summary": summary,
                                     "runs": [{k: r[k] for k in ("name", "map", "success",
                                                                  "reason")}
                                              for r in runs]})
    return 0


if __name__ == "__main__":
    sys.exit(main())
