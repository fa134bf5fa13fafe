"""How the planner's foot weight and foot clearance decide closed-loop success.

    .venv/bin/python analysis/planner_tuning.py

For each setting, runs `quadstep evaluate` on scenario_1..3 at horizon 5 with 3 attempts on
the ground-truth map (the planner's settings put into a copy of scenarios/paper.yaml),
and writes analysis/results/planner_tuning.md with success and the failures' reasons.
"""

import json
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SETTINGS = [
    ("the original's weights: foot weight 500, clearance 0.025 m",
     "{foot_weight_per_m: 500, min_foot_clearance_m: 0.025}"),
    ("foot term off (the original's final experiments), clearance 0.025 m",
     "{foot_weight_per_m: 0, min_foot_clearance_m: 0.025}"),
    ("foot weight 10, clearance 0.05 m", "{foot_weight_per_m: 10, min_foot_clearance_m: 0.05}"),
    ("foot weight 5, clearance 0.07 m", "{foot_weight_per_m: 5, min_foot_clearance_m: 0.07}"),
    ("quadstep's defaults: foot weight 5, clearance 0.025 m",
     "{foot_weight_per_m: 5, min_foot_clearance_m: 0.025}"),
    ("defaults plus lateral commands +-0.1 m/s",
     "{foot_weight_per_m: 5, min_foot_clearance_m: 0.025, lateral_speeds_mps: [-0.1, 0.1]}"),
]


def scenario_file_with(planner_yaml, folder):
    """A copy of scenarios/paper.yaml whose paper scenarios carry `planner: planner_yaml`."""
    text = open(os.path.join(ROOT, "scenarios", "paper.yaml")).read()
    blocks = re.split(r"\n(?=\S)", text)
    out = [b.rstrip() + f"\n  planner: {planner_yaml}\n" if b.startswith("scenario_") else b
           for b in blocks]
    path = os.path.join(folder, "paper_variant.yaml")
    with open(path, "w") as f:
        f.write("\n".join(out))
    return path


def main():
    quadstep = os.path.join(ROOT, ".venv", "bin", "quadstep")
    command = [quadstep] if os.path.exists(quadstep) else [sys.executable, "-m", "quadstep"]
    lines = ["# Planner settings against closed-loop success", "",
             "Made by `.venv/bin/python analysis/planner_tuning.py`: scenario_1..3, horizon 5, "
             "3 attempts (seed k: start perturbed by up to 3 cm and 0.03 rad for k > 0), "
             "ground-truth map, models/motion/surrogate.", "",
             "| setting | successes | failures |", "| --- | --- | --- |"]
    for name, planner_yaml in SETTINGS:
        with tempfile.TemporaryDirectory() as folder:
            scenario_file = scenario_file_with(planner_yaml, folder)
            out = os.path.join(folder, "runs.json")
            subprocess.run(command + ["evaluate", "--scenario-file", scenario_file, "--horizons", "5",
                                      "--attempts", "3", "--json", out], check=True, cwd=ROOT,
                           stdout=subprocess.DEVNULL)
            runs = json.load(open(out))["runs"]
        ok = sum(r["success"] for r in runs)
        failures = "; ".join(f"{r['scenario']} seed {r['seed']}: {r['reason']}"
                             for r in runs if not r["success"]) or "-"
        lines.append(f"| {name} (`planner: {planner_yaml}`) | {ok} of {len(runs)} | {failures} |")
        print(lines[-1], flush=True)
    with open(os.path.join(HERE, "results", "planner_tuning.md"), "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
