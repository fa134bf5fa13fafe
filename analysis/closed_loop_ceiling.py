"""How fast the closed loop could be if its Python cost nothing: the C++ floor of each run.

    .venv/bin/python analysis/closed_loop_ceiling.py [--out analysis/results/closed_loop_ceiling.md]

Runs Table II's runs (scenario_1..3 x N = 3, 5, 7, seed 0) on each map, one at a time and
two at a time (an embedded cluster of 1 and of 2 workers), each run twice in its worker:
once plain (the contract's `realtime_factor`: simulated s / wall s of the simulation loop)
and once under cProfile, which splits the loop's time between Python (every LeafSystem's
callbacks, the run loop's checks) and the C++ it calls: the self time of
`Simulator.AdvanceTo` (the plant's step: geometry queries, the SAP contact solve, the
events' dispatch) plus that of the ports' `Eval` (the depth camera's rendering among it).
The C++ floor's RTF is simulated s / that C++ time: the real-time factor of the loop with
all of its Python free. Reported per map and mode: medians over the runs.
"""

import argparse
import os
import statistics
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))

from quadstep.evaluation.cluster import FinishedResults  # noqa: E402

SCENARIOS = ("scenario_1", "scenario_2", "scenario_3")
HORIZONS = (3, 5, 7)
MAPS = ("truth", "camera")


def profiled_run(name, horizon, map_source):
    """One run plain and once under cProfile: its RTF and its C++ and Python seconds."""
    import cProfile
    import pstats

    from quadstep.evaluation.runs import RunTraversal
    from quadstep.scenario import LoadScenario
    scenario = LoadScenario(None, name)
    plain = RunTraversal(scenario, name, horizon=horizon, map_source=map_source).result
    profile = cProfile.Profile()
    profile.enable()
    profiled = RunTraversal(scenario, name, horizon=horizon, map_source=map_source).result
    profile.disable()
    stats = pstats.Stats(profile).stats
    # Built-ins are keyed ("~", 0, "<built-in method pydrake...AdvanceTo>").
    builtin = {k[2].strip("<>{}").rsplit(".", 1)[-1]: v for k, v in stats.items() if k[0] == "~"}
    advance = builtin["AdvanceTo"][2]
    evaluate = builtin.get("Eval", (0, 0, 0.0))[2]
    return {"name": name, "horizon": horizon, "map": map_source,
            "success": bool(plain["success"]), "sim_time_s": plain["sim_time_s"],
            "rtf": plain["realtime_factor"], "profiled_wall_s": profiled["wall_time_s"],
            "profiled_sim_s": profiled["sim_time_s"], "advance_self_s": advance,
            "eval_self_s": evaluate}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(ROOT, "analysis", "results",
                                                      "closed_loop_ceiling.md"))
    args = parser.parse_args(argv)
    from quadstep.errors import UsageError
    from quadstep.files import check_output_file, write_json_atomic, write_text_atomic
    try:
        check_output_file(args.out, "--out")
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    tasks = [(i, (name, horizon, map_source)) for i, (map_source, name, horizon) in enumerate(
        (m, s, n) for m in MAPS for s in SCENARIOS for n in HORIZONS)]
    rows, records = [], []
    for workers, mode in ((1, "one"), (2, "two")):
        runs = FinishedResults(profiled_run, tasks, workers)
        for run in runs:
            run["at_a_time"] = mode
        records += runs
        for map_source in MAPS:
            these = [r for r in runs if r["map"] == map_source]
            med = lambda f: statistics.median(f(r) for r in these)  # noqa: E731
            rows.append(
                f"| {map_source} | {mode} | {len(these)} | {med(lambda r: r['rtf']):.2f} | "
                f"{med(lambda r: r['profiled_sim_s'] / r['profiled_wall_s']):.2f} | "
                f"{med(lambda r: r['profiled_sim_s'] / r['advance_self_s']):.2f} | "
                f"{med(lambda r: r['profiled_sim_s'] / (r['advance_self_s'] + r['eval_self_s'])):.2f} | "
                f"{med(lambda r: (r['advance_self_s'] + r['eval_self_s']) / r['profiled_wall_s']):.2f} |")
    text = "\n".join([
        "# The closed loop's C++ floor", "",
        "Produced by `.venv/bin/python analysis/closed_loop_ceiling.py`"
        + (f" --out {os.path.relpath(args.out, ROOT)}" if os.path.abspath(args.out) != os.path.join(
            ROOT, "analysis", "results", "closed_loop_ceiling.md") else "") + ".", "",
        "Table II's runs (scenario_1..3 x N = 3, 5, 7, seed 0), each run plain and then under "
        "cProfile in its worker. RTF: the contract's `realtime_factor` of the plain run. The "
        "floors: simulated s over the C++ seconds of the profiled run, the self time of "
        "`Simulator.AdvanceTo` (the plant's steps and the events' dispatch) alone, and with "
        "the ports' `Eval` (C++ work that Python asks for: the depth camera's rendering): the "
        "real-time factor if every Python callback cost nothing. Medians over the runs.", "",
        "| map | at a time | runs | RTF | RTF under the profiler | floor: AdvanceTo's C++ | "
        "floor: with Eval's C++ | C++ share of the profiled loop |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |"] + rows) + "\n"
    print(text)
    write_text_atomic(args.out, text)
    write_json_atomic(os.path.splitext(args.out)[0] + ".json", {"runs": records})
    return 0


if __name__ == "__main__":
    sys.exit(main())
