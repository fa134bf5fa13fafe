"""How the planner's settings decide closed-loop success.

    .venv/bin/python analysis/planner_tuning.py
    .venv/bin/python analysis/planner_tuning.py --reuse   # only the rows not in the last file

For each setting, runs `quadstep evaluate` on scenario_1..3 at horizon 5 with 9 attempts
(seed k > 0 perturbs the start by up to 3 cm and 0.03 rad), on the ground-truth and on the
camera map, with the setting as the `planner:` block of each scenario in a copy of
scenarios/paper.yaml (its own planner blocks removed; the rest of PlannerConfig at its
defaults), and writes analysis/results/planner_tuning.md: successes per scenario and map,
and each failure's reason.
"""

import json
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SCENARIOS = ("scenario_1", "scenario_2", "scenario_3")
ATTEMPTS = 9
QUADSTEP = "{yaw_rates_radps: [-0.1, 0.1], forward_speed_min_mps: -0.2"


# The planner block that scenarios/paper.yaml carried when this script's results were made
# (its `&quadstep_planner` anchor; the file has had no planner blocks since issue 14).
TABLE_II_BLOCK = ("{yaw_rates_radps: [-0.1, 0.1], forward_speed_min_mps: -0.2, foothold_rules: "
                  "{step_up_margin_m: 0.05, level_change_max_speed_change_mps: 0.7}}")


def paper_planner_block():
    """scenarios/paper.yaml's planner block (its `&quadstep_planner` anchor), as written, or
    the one it carried when this script's results were made."""
    with open(os.path.join(ROOT, "scenarios", "paper.yaml")) as f:
        found = re.search(r"(?m)^  planner: &quadstep_planner (\{.*\})$", f.read())
    return found.group(1) if found else TABLE_II_BLOCK


SETTINGS = [
    ("the paper's: forward speeds only, clearance 0.025 m",
     "{yaw_rates_radps: [], min_foot_clearance_m: 0.025}"),
    ("forward speeds only, clearance 0.05 m", "{yaw_rates_radps: []}"),
    ("yaw rates +-0.1 rad/s, clearance 0.025 m",
     "{yaw_rates_radps: [-0.1, 0.1], min_foot_clearance_m: 0.025}"),
    ("yaw rates +-0.1 rad/s, clearance 0.05 m", "{yaw_rates_radps: [-0.1, 0.1]}"),
    ("yaw rates, clearance 0.05 m, backward speeds -0.2 and -0.1 m/s near rest",
     QUADSTEP + "}"),
    ("quadstep's (scenarios/paper.yaml): yaw rates, clearance 0.05 m, backward speeds near "
     "rest, step-up margin 0.05 m where both swing feet step up, speed changes of at most "
     "0.7 m/s where a swing foot changes level", paper_planner_block()),
    ("quadstep's, speed changes of at most 0.6 m/s where a swing foot changes level",
     QUADSTEP + ", foothold_rules: {step_up_margin_m: 0.05, level_change_max_speed_change_mps: 0.6}}"),
    ("quadstep's, speed changes of at most 0.8 m/s where a swing foot changes level",
     QUADSTEP + ", foothold_rules: {step_up_margin_m: 0.05, level_change_max_speed_change_mps: 0.8}}"),
    ("quadstep's without the speed-change limit: step-up margin 0.05 m where both swing feet "
     "step up", QUADSTEP + ", foothold_rules: {step_up_margin_m: 0.05}}"),
    ("the same at 0.03 m", QUADSTEP + ", foothold_rules: {step_up_margin_m: 0.03}}"),
    ("the same at 0.07 m", QUADSTEP + ", foothold_rules: {step_up_margin_m: 0.07}}"),
    ("the same at 0.05 m for every foot that steps up",
     QUADSTEP + ", foothold_rules: {step_up_margin_m: 0.05, step_up_margin_feet: any}}"),
    ("quadstep's without the step-up margin: speed-change limit 0.7 m/s only",
     QUADSTEP + ", foothold_rules: {level_change_max_speed_change_mps: 0.7}}"),
    ("yaw rates, clearance 0.07 m", "{yaw_rates_radps: [-0.1, 0.1], min_foot_clearance_m: 0.07}"),
    ("yaw rates without the heading term and the steer cost",
     "{yaw_rates_radps: [-0.1, 0.1], heading_weight_per_rad: 0.0, steer_cost: 0.0}"),
    ("yaw rates, the 2nd-order models", "{yaw_rates_radps: [-0.1, 0.1], model_variant: poly2}"),
]


def scenario_file_with(planner_yaml, folder):
    """A copy of scenarios/paper.yaml whose scenario_1..3 carry `planner: planner_yaml`."""
    with open(os.path.join(ROOT, "scenarios", "paper.yaml")) as f:
        text = re.sub(r"(?m)^  planner: .*\n", "", f.read())
    text = re.sub(r"(?m)^(scenario_\d+:)\n", lambda m: f"{m.group(1)}\n  planner: {planner_yaml}\n",
                  text)
    path = os.path.join(folder, "paper_variant.yaml")
    with open(path, "w") as f:
        f.write(text)
    return path


def _existing_rows(path):
    """{planner block: its row} of an earlier planner_tuning.md."""
    rows = {}
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                found = re.search(r"\(`planner: (\{.*?\})`\) \|", line)
                if line.startswith("| ") and found:
                    rows[found.group(1)] = line.rstrip("\n")
    return rows


def main(argv=None):
    import argparse
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reuse", action="store_true",
                        help="keep the rows of the existing planner_tuning.md whose planner "
                             "block is the same and run only the others (valid only if nothing "
                             "those rows depend on changed since they were made)")
    args = parser.parse_args(argv)
    out_path = os.path.join(HERE, "results", "planner_tuning.md")
    existing = _existing_rows(out_path) if args.reuse else {}
    quadstep = os.path.join(ROOT, ".venv", "bin", "quadstep")
    command = [quadstep] if os.path.exists(quadstep) else [sys.executable, "-m", "quadstep"]
    lines = ["# Planner settings against closed-loop success", "",
             f"Made by `.venv/bin/python analysis/planner_tuning.py`: scenario_1..3, horizon 5, "
             f"{ATTEMPTS} attempts (seed k: start perturbed by up to 3 cm and 0.03 rad for k > 0), "
             "models/motion/surrogate; successes per scenario in brackets.", "",
             "| setting | truth map | camera map | failures |", "| --- | --- | --- | --- |"]
    for name, planner_yaml in SETTINGS:
        if planner_yaml in existing:
            row = existing[planner_yaml]
            lines.append(f"| {name} (`planner: {planner_yaml}`) |" + row.split("`) |", 1)[1])
            print(lines[-1], flush=True)
            continue
        cells, failures = [], []
        for map_source in ("truth", "camera"):
            with tempfile.TemporaryDirectory() as folder:
                scenario_file = scenario_file_with(planner_yaml, folder)
                out = os.path.join(folder, "runs.json")
                subprocess.run(command + ["evaluate", "--scenario-file", scenario_file,
                                          "--scenario", *SCENARIOS, "--horizons", "5",
                                          "--attempts", str(ATTEMPTS), "--map", map_source,
                                          "--json", out],
                               check=True, cwd=ROOT, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
                with open(out) as f:
                    runs = json.load(f)["runs"]
            ok = sum(r["success"] for r in runs)
            per = ", ".join(str(sum(r["success"] for r in runs if r["scenario"] == s))
                            for s in SCENARIOS)
            cells.append(f"{ok} of {len(runs)} [{per}]")
            failures += [f"{map_source} {r['scenario']} seed {r['seed']}: {r['reason']}"
                         for r in runs if not r["success"]]
        lines.append(f"| {name} (`planner: {planner_yaml}`) | {cells[0]} | {cells[1]} "
                     f"| {'; '.join(failures) or '-'} |")
        print(lines[-1], flush=True)
    with open(out_path, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
