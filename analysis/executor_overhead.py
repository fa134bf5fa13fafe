"""What the Dask executor costs against the multiprocessing pool it replaced, timed side by
side in one run: analysis/results/executor_overhead.{md,json}.

    .venv/bin/python analysis/executor_overhead.py [--rounds 3] [--sizes 2 4] [--workers 2]

The same small sweep (the flat walkway with its goal 0.8 m ahead, the A* planner at N = 3,
seeds 0 .. S-1 for each size S in --sizes) runs on both executors, alternately, --rounds
times each, so that the machine's other work weighs on both alike:

- **pool**: the process pool of `quadstep evaluate` before it moved to Dask (kept here, and
  only here): a spawned `multiprocessing.Pool` of --workers processes and `imap_unordered`;
- **cluster**: what `quadstep evaluate` runs now, `SweepClient` and `RunTasks`
  (src/quadstep/evaluation/cluster.py): an embedded LocalCluster of --workers processes of
  one thread, each prepared once (quadstep imported, the planner's compiled search loaded).

Both run the same task function (`_evaluate_one` with the scenario's text and the model
set's files), and each sweep's wall time runs from starting the executor to having it shut
down again. The records are compared too (apart from their wall-clock fields). Table II's
truth-map sweep itself is not run: its time on the pool is the one analysis/table2.py
recorded in analysis/results/table2.json, and the cluster's is that plus the difference
measured here.
"""

import argparse
import datetime
import json
import multiprocessing
import os
import signal
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "src"))

from quadstep.evaluation.cli import ModelSetFiles, _evaluate_one  # noqa: E402
from quadstep.evaluation.cluster import ClusterOptions, RunTasks, SweepClient  # noqa: E402
from quadstep.scenario import DumpScenario, LoadScenarioFromString  # noqa: E402

SCENARIO = "near:\n  goal: {x: 0.8, y: 0.0}\n  time_limit: 8.0\n"
WALL_CLOCK_FIELDS = ("wall_time_s", "realtime_factor", "realtime_factor_cpu", "planning_time_ms")
# Table II's truth-map sweep: 3 scenarios x 3 horizons x 3 attempts.
TABLE2_RUNS = 27


# --- The pool that evaluation/cli.py used before (its WorkerPool and _run_on_pool). ---
def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _indexed_call(task):
    function, index, arguments = task
    return index, function(*arguments)


def run_on_pool(function, tasks, workers):
    with multiprocessing.get_context("spawn").Pool(processes=workers,
                                                   initializer=_ignore_sigint) as pool:
        return dict(pool.imap_unordered(_indexed_call, [(function, index, arguments)
                                                        for index, arguments in tasks]))
# ---


def run_on_cluster(function, tasks, workers):
    with SweepClient(ClusterOptions(workers=workers), len(tasks)) as client:
        return dict(RunTasks(client, function, tasks))


def sweep_tasks(seeds):
    text = DumpScenario(LoadScenarioFromString(SCENARIO, "near"), "near")
    files = ModelSetFiles(None)
    return [(seed, ((None, "near", "astar", 3, "truth", None, 0.5, seed), text, files))
            for seed in range(seeds)]


def differing_fields(a, b):
    return sorted(k for k in set(a) | set(b)
                  if k not in WALL_CLOCK_FIELDS and json.dumps(a.get(k)) != json.dumps(b.get(k)))


def table2_truth_sweep_s():
    """The wall time of Table II's truth-map sweep as analysis/table2.py recorded it (the
    pool, main's code), or None."""
    try:
        with open(os.path.join(HERE, "results", "table2.json")) as f:
            return json.load(f)["sweeps"]["A* planner, truth map"]["wall_time_s"]
    except (OSError, KeyError, ValueError):
        return None


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--sizes", type=int, nargs="+", default=[2, 4])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=os.path.join(HERE, "results", "executor_overhead"))
    args = parser.parse_args()
    executors = {"pool": run_on_pool, "cluster": run_on_cluster}
    times = {name: {size: [] for size in args.sizes} for name in executors}
    reference, differences = {}, {}  # seed -> the first pool record; field -> count
    load_before = os.getloadavg()[0]
    for round_index in range(args.rounds):
        for size in args.sizes:
            order = list(executors) if round_index % 2 == 0 else list(executors)[::-1]
            for name in order:
                tasks = sweep_tasks(size)
                start = time.perf_counter()
                results = executors[name](_evaluate_one, tasks, args.workers)
                elapsed = time.perf_counter() - start
                times[name][size].append(elapsed)
                for seed, record in results.items():
                    for field in differing_fields(reference.setdefault(seed, record), record):
                        differences[field] = differences.get(field, 0) + 1
                print(f"round {round_index} size {size} {name}: {elapsed:.2f} s", flush=True)
    medians = {name: {size: statistics.median(values) for size, values in by_size.items()}
               for name, by_size in times.items()}
    overhead = {size: medians["cluster"][size] - medians["pool"][size] for size in args.sizes}
    before_s = table2_truth_sweep_s()
    result = {"date": datetime.date.today().isoformat(), "workers": args.workers,
              "cores": os.cpu_count(), "rounds": args.rounds, "sizes": args.sizes,
              "load_average_before": round(load_before, 2),
              "load_average_after": round(os.getloadavg()[0], 2),
              "sweep_times_s": times, "median_sweep_s": medians,
              "cluster_overhead_s": overhead, "differing_fields": differences,
              "table2_truth_sweep_s": before_s}
    with open(args.out + ".json", "w") as f:
        json.dump(result, f, indent=1)
    runs_compared = sum(len(v) for by_size in times.values() for v in by_size.values())
    lines = [
        "# The Dask executor against the multiprocessing pool", "",
        f"`.venv/bin/python analysis/executor_overhead.py --rounds {args.rounds} --sizes "
        f"{' '.join(map(str, args.sizes))} --workers {args.workers}` ({result['date']}, "
        f"{result['cores']} cores shared with other work: load average "
        f"{result['load_average_before']} before, {result['load_average_after']} after).", "",
        "The same sweep (the flat walkway, goal 0.8 m ahead, A* at N = 3, seeds 0 .. S-1) on "
        f"each executor, alternately, {args.workers} worker processes each; a sweep's wall time "
        "includes starting and stopping the executor. Median (min - max) of "
        f"{args.rounds} rounds, in seconds:", "",
        "| executor | " + " | ".join(f"{s} runs" for s in args.sizes) + " |",
        "| --- | " + " | ".join("---" for _ in args.sizes) + " |"]
    for name in executors:
        lines.append(f"| {name} | " + " | ".join(
            f"{medians[name][s]:.2f} ({min(times[name][s]):.2f} - {max(times[name][s]):.2f})"
            for s in args.sizes) + " |")
    lines.append("| cluster - pool | " + " | ".join(f"{overhead[s]:+.2f}" for s in args.sizes)
                 + " |")
    largest = max(args.sizes)
    lines += ["", "The difference is mostly fixed cost: starting the scheduler, and preparing "
              "each worker before its first task (importing quadstep, loading the planner's "
              "compiled search), which the pool's first task pays inside its run instead.", ""]
    lines.append(
        "Records, apart from wall-clock fields, across every sweep of both executors: "
        + ("all the same, seed for seed." if not differences else
           "fields that differed from the first pool sweep's (count of records): "
           + ", ".join(f"`{k}` {v}" for k, v in sorted(differences.items()))
           + ". On a loaded machine the planner's time budget (wall-clock) can cut a "
             "search short, whichever executor runs it."))
    lines.append("")
    if before_s:
        after_s = before_s + overhead[largest]
        lines += [f"Table II's truth-map sweep ({TABLE2_RUNS} runs) was not run again: the machine "
                  "is busy with other work, so only the executors' difference is measured, here. "
                  f"analysis/results/table2.json recorded it at {before_s:.1f} s on the pool "
                  f"({3600 * TABLE2_RUNS / before_s:.0f} runs per hour); with the overhead "
                  f"measured at {largest} runs it would take {after_s:.1f} s on the cluster "
                  f"({3600 * TABLE2_RUNS / after_s:.0f} runs per hour).", ""]
    with open(args.out + ".md", "w") as f:
        f.write("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
