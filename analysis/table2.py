"""Table II of the paper in closed loop: success, planning time, cumulative cost and model MAE
of the A* planner over scenario_1..3 x horizons 3, 5, 7 x 3 attempts, beside the blind
baseline and the paper's figures.

    .venv/bin/python analysis/table2.py            # ground-truth and camera maps, and blind
    .venv/bin/python analysis/table2.py --maps truth

The A* sweeps use scenarios/paper.yaml as it is: the paper's terrains with PlannerConfig's
defaults (the file has no `planner:` blocks). One more sweep, on the ground-truth map, uses
the paper's own action set (forward speeds only): the same file with that as each
scenario's `planner:` block, written to a temporary folder.

Each map's N = 5 runs run a second time one at a time (`--workers 1`), for the traversal
diagram's real-time factor without a second simulation competing for the machine.

Runs `quadstep evaluate` (its commands are printed and written into the table) and writes
analysis/results/table2.md and analysis/results/table2.json (the evaluate JSON of all the
sweeps together, with each sweep's command).
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")
SCENARIOS = ["scenario_1", "scenario_2", "scenario_3"]
HORIZONS = [3, 5, 7]

# The paper's Table II (Taouil et al., IROS 2023): per scenario, horizons 3/5/7.
PAPER = {
    "scenario_1": {"planning_ms": [0.239, 0.924, 1.75], "cost": [32.6, 23.96, 20.95]},
    "scenario_2": {"planning_ms": [0.475, 0.765, 0.975], "cost": [25.2, 20.5, 18.1]},
    "scenario_3": {"planning_ms": [0.234, 0.825, 1.20], "cost": [32.3, 26.3, 24.3]},
}
PAPER_MAE = {"scenario_1": (0.0079, 0.0198, 0.0317), "scenario_2": (0.0036, 0.0203, 0.0369),
             "scenario_3": (0.0034, 0.0170, 0.0445)}


def quadstep():
    local = os.path.join(ROOT, ".venv", "bin", "quadstep")
    return [local] if os.path.exists(local) else [sys.executable, "-m", "quadstep"]


PAPER_ACTIONS = ("{forward_speed_min_mps: 0.0, lateral_speeds_mps: [], yaw_rates_radps: []}")


def forward_only_scenarios(folder):
    """scenarios/paper.yaml with the paper's action set (forward speeds 0.0-1.0 m/s only) as
    each scenario's `planner:` block."""
    with open(os.path.join(ROOT, "scenarios", "paper.yaml")) as f:
        text = f.read()
    text = re.sub(r"(?m)^(scenario_\d+):\n", lambda m: f"{m.group(1)}:\n  planner: {PAPER_ACTIONS}\n",
                  text)
    path = os.path.join(folder, "paper_forward_only.yaml")
    with open(path, "w") as f:
        f.write(text)
    return path


def run_sweep(name, extra, attempts, out_json):
    command = quadstep() + ["evaluate", "--scenario", *SCENARIOS, "--attempts", str(attempts),
                            "--json", out_json] + extra
    printable = "quadstep " + " ".join(command[len(quadstep()):]).replace(ROOT + "/", "")
    print(f"[{name}] {printable}", flush=True)
    start = time.perf_counter()
    subprocess.run(command, check=True, cwd=ROOT)
    with open(out_json) as f:
        document = json.load(f)
    document["command"] = printable
    document["wall_time_s"] = time.perf_counter() - start
    return document


def _fmt(value, digits):
    return "-" if value is None else f"{value:.{digits}f}"


def _realtime_factors(document):
    return [r["sim_time_s"] / r["wall_time_s"] for r in document["runs"] if r.get("wall_time_s")]


def _median(values):
    return sorted(values)[len(values) // 2]


def markdown(sweeps):
    lines = ["# Table II in closed loop", "",
             "Made by `.venv/bin/python analysis/table2.py`; each sweep's command is given below.",
             "Paper figures (Taouil et al., Table II) beside ours. Success over 3 attempts "
             "(attempt k uses seed k: seed 0 the nominal start, seeds 1-2 perturbed by up to "
             "3 cm and 0.03 rad).", ""]
    for name, document in sweeps.items():
        lines += [f"## {name}", "", f"`{document['command']}` ({document['wall_time_s']:.0f} s wall)", ""]
        lines += ["| scenario | N | success | planning median (ms) [paper] | cumulative cost [paper] "
                  "| MAE CDM (m) [paper] | MAE FDM (m) [paper] | MAE CVM (m/s) [paper] |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for row in document["summary"]:
            scenario, horizon = row["scenario"], row["horizon"]
            paper = PAPER.get(scenario)
            k = HORIZONS.index(horizon) if horizon in HORIZONS else None
            paper_ms = f" [{paper['planning_ms'][k]}]" if paper and k is not None else ""
            paper_cost = f" [{paper['cost'][k]}]" if paper and k is not None else ""
            mae = row["model_mae"]
            pm = PAPER_MAE.get(scenario, (None,) * 3)
            lines.append(
                f"| {scenario} | {horizon or '-'} | {100 * row['success_rate']:.0f} % "
                f"| {_fmt(row['planning_time_ms_median'], 3)}{paper_ms} "
                f"| {_fmt(row['cumulative_cost_mean'], 1)}{paper_cost} "
                f"| {_fmt(mae['cdm_m'], 4)} [{pm[0]}] | {_fmt(mae['fdm_m'], 4)} [{pm[1]}] "
                f"| {_fmt(mae['cvm_mps'], 4)} [{pm[2]}] |")
        failures = [r for r in document["runs"] if not r["success"]]
        lines += ["", f"{len(document['runs']) - len(failures)} of {len(document['runs'])} runs "
                  "succeeded." + ("" if not failures else " Failures:"), ""]
        for r in failures:
            lines.append(f"- {r['scenario']} N={r['horizon']} seed {r['seed']}: {r['reason']}")
        realtime = _realtime_factors(document)
        if realtime:
            lines += ["", f"Whole-run real-time factor: median {_median(realtime):.2f}, "
                      f"min {min(realtime):.2f} (each run on one core, two runs at a time)."]
        alone = document.get("one_at_a_time")
        if alone:
            realtime = _realtime_factors(alone)
            lines += ["", f"One run at a time (`{alone['command']}`, the same runs at N = 5, "
                      f"with the other core idle): median {_median(realtime):.2f}, "
                      f"min {min(realtime):.2f}."]
        lines.append("")
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=["truth", "camera"], choices=["truth", "camera"])
    parser.add_argument("--attempts", type=int, default=3)
    parser.add_argument("--no-blind", action="store_true", help="skip the blind baseline")
    parser.add_argument("--no-forward-only", action="store_true",
                        help="skip the sweep with the paper's action set")
    parser.add_argument("--no-one-at-a-time", action="store_true",
                        help="skip re-running each map's N = 5 runs one at a time (real-time "
                             "factor without a second simulation on the other core)")
    args = parser.parse_args()
    os.makedirs(RESULTS, exist_ok=True)
    sweeps = {}
    for map_source in args.maps:
        sweeps[f"A* planner, {map_source} map"] = run_sweep(
            map_source, ["--planner", "astar", "--map", map_source, "--horizons", *map(str, HORIZONS)],
            args.attempts, os.path.join(RESULTS, f".table2_{map_source}.json"))
        if not args.no_one_at_a_time:
            sweeps[f"A* planner, {map_source} map"]["one_at_a_time"] = run_sweep(
                f"{map_source}, one at a time",
                ["--planner", "astar", "--map", map_source, "--horizons", "5", "--workers", "1"],
                args.attempts, os.path.join(RESULTS, f".table2_{map_source}_alone.json"))
    if not args.no_forward_only:
        with tempfile.TemporaryDirectory() as folder:
            path = forward_only_scenarios(folder)
            document = run_sweep(
                "forward_only", ["--scenario-file", path, "--planner", "astar", "--map", "truth",
                                 "--horizons", *map(str, HORIZONS)],
                args.attempts, os.path.join(RESULTS, ".table2_forward_only.json"))
            document["command"] = document["command"].replace(
                path, f"<scenarios/paper.yaml with planner: {PAPER_ACTIONS}>")
            sweeps["A* planner, the paper's action set (forward speeds only), truth map"] = document
    if not args.no_blind:
        sweeps["blind baseline (0.5 m/s)"] = run_sweep(
            "blind", ["--planner", "blind"], args.attempts, os.path.join(RESULTS, ".table2_blind.json"))
    # One evaluate JSON (runs and summary of every sweep; each run names its planner and
    # map), with each sweep's command beside it.
    merged = {"runs": [r for d in sweeps.values() for r in d["runs"]],
              "summary": [dict(row, map=(d["runs"][0]["map"] if d["runs"] else None))
                          for d in sweeps.values() for row in d["summary"]],
              "sweeps": {name: {"command": d["command"], "wall_time_s": d["wall_time_s"]}
                         for name, d in sweeps.items()}}
    for name, d in sweeps.items():
        alone = d.get("one_at_a_time")
        if alone:
            merged["sweeps"][name]["one_at_a_time"] = {
                "command": alone["command"], "wall_time_s": alone["wall_time_s"],
                "realtime_factors": [r["realtime_factor"] for r in alone["runs"]]}
    with open(os.path.join(RESULTS, "table2.json"), "w") as f:
        json.dump(merged, f, indent=1)
        f.write("\n")
    for name in ("truth", "camera", "blind", "forward_only", "truth_alone", "camera_alone"):
        path = os.path.join(RESULTS, f".table2_{name}.json")
        if os.path.exists(path):
            os.remove(path)
    with open(os.path.join(RESULTS, "table2.md"), "w") as f:
        f.write(markdown(sweeps))
    print(f"wrote {os.path.join(RESULTS, 'table2.md')} and table2.json")


if __name__ == "__main__":
    main()
