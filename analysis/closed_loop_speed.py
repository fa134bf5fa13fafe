"""The closed loop's real-time factor before and after a change, side by side in one run.

Runs Table II's runs (scenario_1..3 x horizons 3 5 7 x seeds 0..2, truth map and camera
map) with the code of a baseline commit ("before", extracted with `git archive`) and with
this working tree ("after"), alternating run by run so that a machine whose load drifts
slows both alike. Each side has two persistent worker processes: "one at a time" runs a
job on one worker while the other waits; "two at a time" runs two jobs at once (as
`quadstep evaluate` does on two cores). Reported per map and mode: the median over the
runs of the contract's `realtime_factor` (simulated time / wall time of the simulation
loop) and of the same over the process's CPU time (less sensitive to other work on the
machine), and whether every run's record is the same before and after (success, reason,
footsteps, replans, cost, simulated time, final CoM, and a digest of the touchdown
records and the plans' commands). Then a pyinstrument profile of one run per map and side.

    python analysis/closed_loop_speed.py [--baseline COMMIT] [--attempts 3] \
        [--out analysis/results/closed_loop_speed.md]
"""

import argparse
import hashlib
import json
import os
import pathlib
import shutil
import statistics
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
BASELINE = "f1be0bd"   # the commit this round started from (the branch point of rtf, issue 16 part 4)
SCENARIOS = ("scenario_1", "scenario_2", "scenario_3")
HORIZONS = (3, 5, 7)
# The equivalence runs' planning budget (s): far beyond any search, so that no plan
# depends on how fast the machine was (the default, PlannerConfig.time_budget_s = 8 ms,
# makes a loaded machine's plans differ from run to run).
EQUIVALENCE_BUDGET_S = 100.0
# Compared before/after: any difference here is a changed run.
SAME_FIELDS = ("success", "reason", "footsteps", "replans", "cumulative_cost", "sim_time_s",
               "final_com_W", "unsafe_footholds", "digest")


def _worker():
    """Reads jobs (JSON lines) on stdin, writes results (JSON lines) on stdout."""
    import dataclasses as dc
    import time

    import numpy as np

    from quadstep.evaluation.runs import RunTraversal
    from quadstep.scenario import LoadScenario

    for line in sys.stdin:
        job = json.loads(line)
        scenario = LoadScenario(None, job["scenario"])
        if job.get("time_budget_s"):
            scenario = dc.replace(scenario, planner=dc.replace(
                scenario.planner, time_budget_s=job["time_budget_s"]))
        kwargs = dict(horizon=job["horizon"], map_source=job["map"], seed=job["seed"],
                      keep_plans=True)
        profile = None
        if job.get("profile"):
            from pyinstrument import Profiler
            profiler = Profiler(interval=0.001)
            profiler.start()
        cpu_start = time.process_time()
        outcome = RunTraversal(scenario, job["scenario"], **kwargs)
        cpu_s = time.process_time() - cpu_start
        if job.get("profile"):
            profiler.stop()
            profile = profiler.output_text(unicode=False, color=False)
        digest = hashlib.sha256()
        for record in outcome.records:
            digest.update(np.asarray([record.time_s, *record.p_com_W, record.yaw,
                                      *record.v_com_B, *record.feet_rel_B.ravel(),
                                      *record.command_before], dtype=float).tobytes())
        for plan in outcome.plans:
            digest.update(np.asarray(getattr(plan, "commands", []), dtype=float).tobytes())
        result = dict(outcome.result, digest=digest.hexdigest()[:16], cpu_s=cpu_s,
                      profile=profile)
        print(json.dumps(result), flush=True)


class Worker:
    """A persistent worker process on one source tree."""

    def __init__(self, src):
        env = dict(os.environ, PYTHONPATH=str(src))
        self.process = subprocess.Popen(
            [sys.executable, __file__, "--worker"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, text=True, env=env, cwd=str(src.parent))

    def send(self, job):
        self.process.stdin.write(json.dumps(job) + "\n")
        self.process.stdin.flush()

    def receive(self):
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError("a worker died")
        return json.loads(line)

    def close(self):
        self.process.stdin.close()
        self.process.wait()


def _baseline_tree(commit, directory):
    """The baseline's src/, scenarios/ and models/ under `directory` (planning/ shared with
    this tree when unchanged, so that numba's cache of the planner kernel is reused)."""
    archive = subprocess.run(["git", "archive", commit, "src", "scenarios", "models"],
                             cwd=ROOT, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(directory)], input=archive, check=True)
    planning = "src/quadstep/planning"
    unchanged = subprocess.run(["git", "diff", "--quiet", commit, "--", planning],
                               cwd=ROOT).returncode == 0
    if unchanged:
        shutil.rmtree(directory / planning)
        (directory / planning).symlink_to(ROOT / planning)
    return directory / "src"


def _median(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else float("nan")


def _run_side_by_side(workers, jobs, two_at_a_time):
    """Results {side: [result per job]}; sides alternate job by job (pair by pair)."""
    results = {side: [None] * len(jobs) for side in workers}
    step = 2 if two_at_a_time else 1
    for start in range(0, len(jobs), step):
        batch = list(range(start, min(start + step, len(jobs))))
        order = list(workers) if (start // step) % 2 == 0 else list(workers)[::-1]
        for side in order:
            for slot, k in enumerate(batch):
                workers[side][slot].send(jobs[k])
            for slot, k in enumerate(batch):
                results[side][k] = workers[side][slot].receive()
        print(f"  {'two' if two_at_a_time else 'one'} at a time: {batch[-1] + 1}/{len(jobs)}",
              file=sys.stderr, flush=True)
    return results


def _profile_top(text, lines=45):
    body = [line for line in text.splitlines() if line.strip()]
    start = next((i for i, line in enumerate(body) if "RunTraversal" in line), 0)
    return "\n".join(body[start:start + lines])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--baseline", default=BASELINE, help=f"before (default {BASELINE})")
    parser.add_argument("--attempts", type=int, default=3, help="seeds per scenario and horizon")
    parser.add_argument("--maps", nargs="+", default=["truth", "camera"])
    parser.add_argument("--modes", nargs="*", default=["one", "two"],
                        help="timed modes (none: only the equivalence runs)")
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--out", default=str(ROOT / "analysis/results/closed_loop_speed.md"))
    args = parser.parse_args()
    if args.worker:
        return _worker()

    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, check=True,
                          capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "src"], cwd=ROOT,
                           capture_output=True, text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        before_src = _baseline_tree(args.baseline, pathlib.Path(tmp))
        sides = {"before": before_src, "after": ROOT / "src"}
        workers = {side: [Worker(src), Worker(src)] for side, src in sides.items()}
        table, changed, profiles, raw, equivalence = [], [], {}, [], []
        try:
            for map_source in args.maps:
                jobs = [dict(scenario=name, horizon=h, seed=seed, map=map_source)
                        for name in args.scenarios for h in HORIZONS
                        for seed in range(args.attempts)]
                for mode in args.modes:
                    results = _run_side_by_side(workers, jobs, mode == "two")
                    row = {"map": map_source, "mode": mode, "runs": len(jobs)}
                    for side in sides:
                        runs = results[side]
                        row[side] = _median([r["realtime_factor"] for r in runs])
                        row[side + "_cpu"] = _median([r["sim_time_s"] / r["cpu_s"] for r in runs])
                    same = 0
                    for job, b, a in zip(jobs, results["before"], results["after"]):
                        differ = [f for f in SAME_FIELDS if b.get(f) != a.get(f)]
                        same += not differ
                        if differ:
                            changed.append((map_source, mode, job, differ))
                    row["same"] = same
                    table.append(row)
                    raw.append(dict(map=map_source, mode=mode, jobs=jobs, results={
                        side: [{k: v for k, v in r.items() if k != "profile"} for r in rs]
                        for side, rs in results.items()}))
                # The same runs with a planning budget no search reaches: the planner is
                # then deterministic, and every record must be the same before and after.
                budget_jobs = [dict(job, time_budget_s=EQUIVALENCE_BUDGET_S) for job in jobs]
                for job in budget_jobs:
                    for side in sides:
                        workers[side][0].send(job)
                    b, a = (workers[side][0].receive() for side in sides)
                    differ = [f for f in SAME_FIELDS if b.get(f) != a.get(f)]
                    equivalence.append((map_source, job, differ))
                print(f"  {map_source}: equivalence runs done", file=sys.stderr, flush=True)
                # One profiled run per side (scenario_2, N = 5, seed 0), alternately.
                job = dict(scenario="scenario_2", horizon=5, seed=0, map=map_source, profile=True)
                for side in sides:
                    workers[side][0].send(job)
                    profiles[(map_source, side)] = workers[side][0].receive()
        finally:
            for pair in workers.values():
                for worker in pair:
                    worker.close()

    lines = [
        "# Closed-loop speed: real-time factor before and after",
        "",
        f"Command: `python analysis/closed_loop_speed.py --baseline {args.baseline} "
        f"--attempts {args.attempts}"
        + (f" --modes {' '.join(args.modes)}" if args.modes != ["one", "two"] else "")
        + (f" --scenarios {' '.join(args.scenarios)}" if list(args.scenarios) != list(SCENARIOS) else "")
        + f"` (after = {head}{' + uncommitted changes' if dirty else ''}).",
        "",
        "Table II's runs (scenario_1..3 x N = 3, 5, 7 x seeds 0.."
        f"{args.attempts - 1}), before and after alternated run by run in one invocation. "
        "RTF: the run record's `realtime_factor` (simulated s / wall s of the simulation "
        "loop), median over the runs; CPU RTF: simulated s / the worker's CPU s for the "
        "whole run (diagram build included), less sensitive to other load on the machine. "
        "'same' counts runs whose records are identical before and after; with the "
        "default planning budget (8 ms of wall time a search) a plan can depend on how "
        "loaded the machine was, so these runs are rerun below with a budget no search "
        "reaches.",
        "",
        "| map | at a time | runs | RTF before | RTF after | ratio | CPU RTF before | "
        "CPU RTF after | ratio | same records |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in table:
        lines.append(
            f"| {row['map']} | {row['mode']} | {row['runs']} | {row['before']:.2f} | "
            f"{row['after']:.2f} | {row['after'] / row['before']:.2f} | "
            f"{row['before_cpu']:.2f} | {row['after_cpu']:.2f} | "
            f"{row['after_cpu'] / row['before_cpu']:.2f} | {row['same']}/{row['runs']} |")
    lines += ["", "Runs whose records differ: " + (
        "none." if not changed else "; ".join(
            f"{m} {mode} {j['scenario']} N={j['horizon']} seed {j['seed']}: {', '.join(d)}"
            for m, mode, j, d in changed)), ""]
    same = sum(not d for _, _, d in equivalence)
    lines += [f"With a planning budget of {EQUIVALENCE_BUDGET_S:g} s (deterministic plans), "
              f"before against after: {same}/{len(equivalence)} runs have identical records "
              "(success, reason, footsteps, replans, cost, simulated time, final CoM, and a "
              "digest of every touchdown record and every plan's commands)" + (
                  "." if same == len(equivalence) else "; differing: " + "; ".join(
                      f"{m} {j['scenario']} N={j['horizon']} seed {j['seed']}: {', '.join(d)}"
                      for m, j, d in equivalence if d)), ""]
    for (map_source, side), result in profiles.items():
        lines += [f"## Profile, {map_source} map, {side} (scenario_2, N = 5, seed 0; "
                  f"RTF {result['realtime_factor']:.2f} under the profiler)", "", "```",
                  _profile_top(result["profile"]), "```", ""]
    pathlib.Path(args.out).write_text("\n".join(lines))
    pathlib.Path(args.out).with_suffix(".json").write_text(json.dumps(
        {"table": table, "runs": raw,
         "equivalence": [dict(map=m, job=j, differ=d) for m, j, d in equivalence]}, indent=1))
    print("\n".join(lines[:next((i for i, line in enumerate(lines) if line.startswith("## ")),
                                 len(lines))]))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    sys.exit(main())
