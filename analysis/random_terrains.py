"""Planner settings on random terrains of the paper's kind, none of them the paper's.

    .venv/bin/python analysis/random_terrains.py              # 36 terrains, both maps
    .venv/bin/python analysis/random_terrains.py --terrains 6 # a quick look
    .venv/bin/python analysis/random_terrains.py --only defaults --out analysis/results/random_terrains_defaults

The paper's three scenarios are few, and the planner's settings were chosen on them
(analysis/planner_tuning.py); this checks a choice on terrains it was not made on. Each
terrain is analysis/terrain_correction.py's generator at seeds that its training walks do
not use: 3-5 features 0.45-0.75 m apart, each a step (4-7 cm high, 0.35-0.7 m long) or a
gap (8-15 cm wide, across the walkway or under one side). For each setting (a `planner:`
block), writes the terrains into one scenario file, runs `quadstep evaluate` on all of them
(one attempt each at the nominal start, horizon 5) on the ground-truth and on the camera
map, and writes analysis/results/random_terrains.md (and .json: every run).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(ROOT, "analysis", "results")
# terrain_correction.py's walks use generator seeds 0-95; these start well past them.
FIRST_SEED = 500
sys.path.insert(0, HERE)
from planner_tuning import QUADSTEP, paper_planner_block  # noqa: E402
from terrain_correction import training_scenario  # noqa: E402
SETTINGS = [
    ("defaults", "PlannerConfig's defaults, what a user's own scenario gets", "{}"),
    ("turns", "yaw rates and backward speeds near rest, no step-up margin, no speed-change limit",
     QUADSTEP + "}"),
    ("step_up_margin", "step-up margin 0.05 m where both swing feet step up",
     QUADSTEP + ", foothold_rules: {step_up_margin_m: 0.05}}"),
    ("paper_yaml", "scenarios/paper.yaml's planner block", paper_planner_block()),
    ("step_up_margin_any", "step-up margin 0.05 m for every foot that steps up",
     QUADSTEP + ", foothold_rules: {step_up_margin_m: 0.05, step_up_margin_feet: any}}"),
]
# The settings run when --only is not given: those of the committed random_terrains.md.
HISTORY = ("turns", "step_up_margin", "paper_yaml", "step_up_margin_any")


def _feature_yaml(feature):
    from quadstep.scenario import Gap, Step
    side = "".join(f", {k}: {getattr(feature, k)}" for k in ("y_min", "y_max")
                   if getattr(feature, k) is not None)
    if isinstance(feature, Step):
        return (f"!Step {{x: {feature.x}, length: {feature.length}, height: {feature.height}"
                f"{side}}}")
    assert isinstance(feature, Gap)
    return f"!Gap {{x: {feature.x}, width: {feature.width}{side}}}"


def scenario_file(seeds, planner_yaml, folder):
    """A scenario file (docs/scenario-format.md) with terrain `random_<seed>` per seed."""
    lines = [f"# Random terrains (analysis/random_terrains.py), planner: {planner_yaml}", ""]
    for seed in seeds:
        s = training_scenario(seed)
        lines += [f"random_{seed}:", f"  planner: {planner_yaml}",
                  f"  start: {{x: {s.start.x}, y: {s.start.y}, yaw: {s.start.yaw}}}",
                  f"  goal: {{x: {s.goal.x}, y: {s.goal.y}}}",
                  f"  time_limit: {round(s.time_limit, 3)}",
                  "  terrain:", f"    length: {round(s.terrain.length, 3)}", "    features:"]
        lines += [f"    - {_feature_yaml(f)}" for f in s.terrain.features]
    path = os.path.join(folder, "random_terrains.yaml")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--terrains", type=int, default=36)
    parser.add_argument("--out", default=os.path.join(RESULTS, "random_terrains"))
    parser.add_argument("--only", nargs="+", default=list(HISTORY),
                        choices=[key for key, _, _ in SETTINGS],
                        help="the settings to run (default: the four of the committed "
                             "random_terrains.md)")
    args = parser.parse_args(argv)
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        parser.error(f"--out {args.out}: no directory {out_dir}")
    seeds = list(range(FIRST_SEED, FIRST_SEED + args.terrains))
    names = [f"random_{s}" for s in seeds]
    quadstep = os.path.join(ROOT, ".venv", "bin", "quadstep")
    command = [quadstep] if os.path.exists(quadstep) else [sys.executable, "-m", "quadstep"]
    lines = ["# Planner settings on random terrains", "",
             f"Made by `.venv/bin/python analysis/random_terrains.py --terrains {args.terrains}"
             + (f" --only {' '.join(args.only)}" if args.only != list(HISTORY) else "")
             + (f" --out {os.path.relpath(args.out, ROOT)}" if os.path.abspath(args.out)
                != os.path.join(RESULTS, "random_terrains") else "") + "`: "
             f"{args.terrains} random terrains of the paper's kind (analysis/terrain_correction.py's "
             f"generator, seeds {seeds[0]}-{seeds[-1]}, which its training walks do not use), "
             "one attempt each at the nominal start, A* at horizon 5, as "
             "`quadstep evaluate --scenario-file <the terrains with the setting's planner: block> "
             "--scenario random_... --attempts 1 --horizons 5 --map truth|camera`.", "",
             "| setting | truth map | camera map | both | wall (s) |", "| --- | --- | --- | --- | --- |"]
    record = {"terrains": names, "settings": []}
    failures = []
    for key, label, planner_yaml in SETTINGS:
        if key not in args.only:
            continue
        counts, runs_by_map, started = {}, {}, time.perf_counter()
        with tempfile.TemporaryDirectory() as folder:
            path = scenario_file(seeds, planner_yaml, folder)
            for map_source in ("truth", "camera"):
                out = os.path.join(folder, f"{map_source}.json")
                subprocess.run(command + ["evaluate", "--scenario-file", path, "--scenario",
                                          *names, "--attempts", "1", "--horizons", "5",
                                          "--map", map_source, "--json", out],
                               check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                with open(out) as f:
                    runs = json.load(f)["runs"]
                runs_by_map[map_source] = runs
                counts[map_source] = sum(r["success"] for r in runs)
                failures += [f"{label}, {map_source}: {r['scenario']}: {r['reason']}"
                             for r in runs if not r["success"]]
        wall = time.perf_counter() - started
        n = len(names)
        lines.append(f"| {label} (`planner: {planner_yaml}`) | {counts['truth']}/{n} | "
                     f"{counts['camera']}/{n} | {counts['truth'] + counts['camera']}/{2 * n} | "
                     f"{wall:.0f} |")
        record["settings"].append({"label": label, "planner": planner_yaml, "runs": runs_by_map})
        print(lines[-1], flush=True)
    lines += ["", "Failures:", ""] + [f"- {f}" for f in failures]
    with open(args.out + ".md", "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(args.out + ".json", "w") as f:
        json.dump(record, f, indent=1)
    print(f"wrote {args.out}.md and .json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
