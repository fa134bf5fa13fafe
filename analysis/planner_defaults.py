"""Choosing PlannerConfig's defaults on tuning seeds of the random-terrain benchmark:
analysis/results/planner_defaults.{md,json}.

    .venv/bin/python analysis/planner_defaults.py [--terrains 30] [--first-seed 0]

Each candidate is a `planner:` block. For each, `quadstep benchmark` runs the A* planner on
the packaged distribution (scenarios/random_terrain.yaml) with that block in its base
scenario, on the tuning seeds (--first-seed .. + --terrains - 1), on the ground-truth and
the camera map. The report on disjoint test seeds is a separate run of `quadstep benchmark`
with the chosen defaults (analysis/README.md), never this one.
"""

import argparse
import datetime
import json
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")
DISTRIBUTION = os.path.join(ROOT, "scenarios", "random_terrain.yaml")
TURN_AND_BACK = "yaw_rates_radps: [-0.1, 0.1], forward_speed_min_mps: -0.2"
CANDIDATES = {
    "the defaults": "{}",
    "the defaults without the escape search": "{escape_after_s: 0.0}",
    "the defaults, falls priced at 500 (a failed run's worth of progress, 5 m)": "{fall_risk_weight: 500.0}",
    "the defaults without the fall price": "{fall_risk_weight: 0.0}",
    "the defaults, forward speeds up to 0.8 m/s": "{forward_speed_max_mps: 0.8}",
    "the defaults, forward speeds up to 0.7 m/s": "{forward_speed_max_mps: 0.7}",
    "the defaults, a swing foot changes level by at most 6 cm (one riser or platform, not two risers)":
        "{foothold_rules: {max_foot_height_change_m: 0.06}}",
    "the defaults without the risk price": "{unsafe_risk_weight: 0.0}",
    "the paper's action set (forward speeds 0-1 m/s)": "{forward_speed_min_mps: 0.0, yaw_rates_radps: []}",
    "yaw rates and backward speeds near rest": "{" + TURN_AND_BACK + "}",
    "the same, step-up margin and speed-change limit (Table II's block)":
        "{" + TURN_AND_BACK + ", foothold_rules: {step_up_margin_m: 0.05, "
        "level_change_max_speed_change_mps: 0.7}}",
    "lateral speeds of 0.1 m/s": "{forward_speed_min_mps: 0.0, lateral_speeds_mps: [-0.1, 0.1]}",
    "yaw rates, backward and lateral speeds":
        "{" + TURN_AND_BACK + ", lateral_speeds_mps: [-0.1, 0.1], lateral_max_forward_speed_mps: 2.0}",
    "backward and lateral speeds near rest":
        "{forward_speed_min_mps: -0.2, yaw_rates_radps: [], lateral_speeds_mps: [-0.1, 0.1], "
        "lateral_max_forward_speed_mps: 0.3}",
    "yaw rates, backward and lateral speeds near rest":
        "{" + TURN_AND_BACK + ", lateral_speeds_mps: [-0.1, 0.1], lateral_max_forward_speed_mps: 0.3}",
    "the defaults, clearance growing with the speed change as the models' foothold error does (0.066 m per m/s)":
        "{foothold_rules: {clearance_per_speed_change_s: 0.066}}",
    "the defaults, half that clearance growth (0.033 m per m/s)":
        "{foothold_rules: {clearance_per_speed_change_s: 0.033}}",
    "the defaults at N = 7, clearance growing 0.066 m per m/s":
        "{horizon: 7, foothold_rules: {clearance_per_speed_change_s: 0.066}}",
    "the defaults, error margin k = 0.5 (error model refitted on the new surrogate)":
        "{foothold_rules: {error_margin_sigmas: 0.5}}",
    "the defaults, error margin k = 1 (error model refitted on the new surrogate)":
        "{foothold_rules: {error_margin_sigmas: 1.0}}",
    "the paper's action set at N = 7": "{forward_speed_min_mps: 0.0, yaw_rates_radps: [], horizon: 7}",
    "yaw rates and backward speeds, error margin k = 0.5":
        "{" + TURN_AND_BACK + ", foothold_rules: {error_margin_sigmas: 0.5}}",
    "yaw rates and backward speeds, error margin k = 1":
        "{" + TURN_AND_BACK + ", foothold_rules: {error_margin_sigmas: 1.0}}",
    "yaw rates and backward speeds, clearance 0.03 m, error margin k = 1":
        "{" + TURN_AND_BACK + ", min_foot_clearance_m: 0.03, "
        "foothold_rules: {error_margin_sigmas: 1.0}}",
    "the defaults with the terrain correction (the models' level-change terms, fitted on "
    "walks over the benchmark distribution's training seeds)": "{terrain_correction: true}",
    "the same, clearance growing 0.066 m per m/s of speed change":
        "{terrain_correction: true, foothold_rules: {clearance_per_speed_change_s: 0.066}}",
    "the same, error margin k = 0.5":
        "{terrain_correction: true, foothold_rules: {error_margin_sigmas: 0.5}}",
    "the defaults, the risk of an unsafe foothold priced at 50":
        "{unsafe_risk_weight: 50.0}",
    "the defaults, the risk of an unsafe foothold priced at 200":
        "{unsafe_risk_weight: 200.0}",
    "the 2nd-order models (Table I's lowest held-out error)": "{model_variant: poly2}",
    "the defaults, the risk priced at 20": "{unsafe_risk_weight: 20.0}",
    "the defaults, the risk of an unsafe foothold priced at 100": "{unsafe_risk_weight: 100.0}",
    "the defaults, the risk of an unsafe foothold priced at 500 (a failed run's worth of progress, 5 m)":
        "{unsafe_risk_weight: 500.0}",
    "the defaults, clearance 0.07 m": "{min_foot_clearance_m: 0.07}",
    "the terrain correction, the risk priced at 50":
        "{terrain_correction: true, unsafe_risk_weight: 50.0}",
    "the terrain correction, the risk priced at 200":
        "{terrain_correction: true, unsafe_risk_weight: 200.0}",
}


def run_candidate(block, terrains, first_seed, maps, workers, folder, controller=None,
                  models=None, keep=None, tag="tuning"):
    """`quadstep benchmark` with `block` as the base scenario's planner (and `controller`
    as its controller section, `models` as the model set, if given); its summary rows. With
    `keep`, the benchmark's whole JSON is copied there."""
    base = os.path.join(folder, "base.yaml")
    with open(base, "w") as f:
        f.write(f"tune:\n  planner: {block}\n")
        if controller:
            f.write(f"  controller: {controller}\n")
    distribution = os.path.join(folder, "distribution.yaml")
    with open(DISTRIBUTION) as f:
        text = f.read()
    with open(distribution, "w") as f:
        f.write(text + "\nbase: {file: base.yaml, name: tune}\n")
    out = os.path.join(folder, "benchmark.json")
    command = [sys.executable, "-m", "quadstep", "benchmark", "--distribution", distribution,
               "--terrains", str(terrains), "--first-seed", str(first_seed), "--maps", *maps,
               "--planner", "astar", "--workers", str(workers), "--json", out,
               "--tag", tag] + (["--models", models] if models else [])
    subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    if keep:
        shutil.copyfile(out, keep)
    with open(out) as f:
        return json.load(f)["summary"]["by_planner_map"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--terrains", type=int, default=30)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--maps", nargs="+", default=["truth", "camera"])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--only", nargs="+", default=None, help="candidate labels to run")
    parser.add_argument("--controller", default=None, metavar="YAML",
                        help="the base scenario's controller section, e.g. "
                        "\"{force_distribution_bounded: true}\" (default: the defaults)")
    parser.add_argument("--models", default=None, metavar="DIR",
                        help="the planner's model set (default: models/motion/surrogate)")
    parser.add_argument("--keep", default=None, metavar="DIR",
                        help="keep each candidate's benchmark JSON in DIR (<label>.json)")
    parser.add_argument("--name", default="planner_defaults",
                        help="results file name under analysis/results (default: planner_defaults)")
    args = parser.parse_args(argv)
    path = os.path.join(RESULTS, f"{args.name}.json")
    results = {}
    if os.path.isfile(path):
        with open(path) as f:
            previous = json.load(f)
        if (previous.get("terrains"), previous.get("first_seed")) == (args.terrains, args.first_seed):
            results = previous["candidates"]
    for label, block in CANDIDATES.items():
        if args.only and label not in args.only:
            continue
        with tempfile.TemporaryDirectory() as folder:
            keep = None
            if args.keep:
                os.makedirs(args.keep, exist_ok=True)
                keep = os.path.join(args.keep, "".join(
                    c if c.isalnum() else "_" for c in label)[:80] + ".json")
            rows = run_candidate(block, args.terrains, args.first_seed, args.maps, args.workers,
                                 folder, args.controller, args.models, keep)
        results[label] = {"planner": block, "models": args.models, "by_map": {
            row["map"]: {"successes": row["successes"], "runs": row["runs"],
                         "failures": row["failures"]} for row in rows}}
        print(label, {m: f"{v['successes']}/{v['runs']}" for m, v in results[label]["by_map"].items()},
              flush=True)
    seeds = f"{args.first_seed}-{args.first_seed + args.terrains - 1}"
    document = {"terrains": args.terrains, "first_seed": args.first_seed, "seeds": seeds,
                "controller": args.controller,
                "distribution": "scenarios/random_terrain.yaml", "candidates": results,
                "date": datetime.date.today().isoformat()}
    lines = ["# PlannerConfig's defaults, chosen on tuning seeds of the random-terrain benchmark",
             "", f"Produced by `.venv/bin/python analysis/planner_defaults.py --terrains "
             f"{args.terrains} --first-seed {args.first_seed}"
             + (f" --controller \"{args.controller}\"" if args.controller else "")
             + (f" --name {args.name}" if args.name != "planner_defaults" else "")
             + f"` on {document['date']}: A* at N = 5 "
             f"on scenarios/random_terrain.yaml's terrains of **tuning seeds {seeds}** (one run "
             "each, the terrain's own start). The test seeds are reported elsewhere.", "",
             "| planner block | truth map | camera map | failures (truth; camera) |",
             "| --- | --- | --- | --- |"]
    for label, result in results.items():
        cells = []
        for m in ("truth", "camera"):
            v = result["by_map"].get(m)
            cells.append("-" if v is None else f"{v['successes']}/{v['runs']}")
        failures = "; ".join(
            ", ".join(f"{k} {n}" for k, n in result["by_map"][m]["failures"].items() if n)
            or "none" for m in ("truth", "camera") if m in result["by_map"])
        models = f" (models: {result['models']})" if result.get("models") else ""
        lines.append(f"| {label}: `{result['planner']}`{models} | {cells[0]} | {cells[1]} | "
                     f"{failures} |")
    os.makedirs(RESULTS, exist_ok=True)
    with open(path, "w") as f:
        json.dump(document, f, indent=1)
    with open(os.path.join(RESULTS, f"{args.name}.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
