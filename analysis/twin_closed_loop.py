"""Closed loop with the calibrated twin (issue 17, part 3): Table II and the random-terrain
benchmark with the controller of models/controller/aliengo_real.yaml and motion models
learned on that controller's own collected data:
analysis/results/twin_closed_loop.{md,json}.

    quadstep collect --scenario-file models/controller/aliengo_real.yaml --out TWIN_DATA
    quadstep fit --data TWIN_DATA --out TWIN_MODELS
    .venv/bin/python analysis/twin_closed_loop.py --models TWIN_MODELS [--terrains 100]

Table II: scenarios/paper.yaml with the twin's controller block in each scenario,
`quadstep evaluate --attempts 3 --horizons 3 5 7` on both maps. The benchmark: the packaged
distribution with a base scenario that carries the controller block, test seeds 1000 on,
A* on both maps. Everything else is PlannerConfig's defaults; a model set without a foothold
error model plans without the risk price (docs/planner.md).
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")
CONTROLLER_FILE = os.path.join(ROOT, "models", "controller", "aliengo_real.yaml")


def _quadstep(*args):
    subprocess.run([sys.executable, "-m", "quadstep", *args], check=True, cwd=ROOT,
                   stdout=subprocess.DEVNULL)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", required=True, metavar="DIR",
                        help="motion models fitted on the twin's collected data")
    parser.add_argument("--terrains", type=int, default=100)
    parser.add_argument("--first-seed", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--name", default="twin_closed_loop")
    args = parser.parse_args(argv)
    from pydrake.common.yaml import yaml_load

    from planner_defaults import run_candidate
    from quadstep.files import check_output_file, write_json_atomic, write_text_atomic
    outputs = [os.path.join(RESULTS, f"{args.name}.{ext}") for ext in ("json", "md")]
    for path in outputs:
        check_output_file(path, "--name")
    block = json.dumps(yaml_load(filename=CONTROLLER_FILE)["calibrated"]["controller"])
    report = {"controller_file": os.path.relpath(CONTROLLER_FILE, ROOT), "models": args.models}
    lines = ["# Closed loop with the calibrated twin", "",
             f"Made by `.venv/bin/python analysis/twin_closed_loop.py "
             f"{' '.join(argv or sys.argv[1:])}`: the controller of "
             f"{report['controller_file']}, the motion models in `{args.models}` (fitted on "
             "that controller's own `quadstep collect --scenario-file` data), PlannerConfig's "
             "defaults.", ""]
    with tempfile.TemporaryDirectory() as folder:
        with open(os.path.join(ROOT, "scenarios", "paper.yaml")) as f:
            text = re.sub(r"(?m)^(scenario_\d+:)\n",
                          lambda m: f"{m.group(1)}\n  controller: {block}\n", f.read())
        paper = os.path.join(folder, "paper_twin.yaml")
        with open(paper, "w") as f:
            f.write(text)
        lines += ["## Table II", "", "| map | success | failures |", "| --- | --- | --- |"]
        for map_source in ("truth", "camera"):
            out = os.path.join(folder, f"table2_{map_source}.json")
            _quadstep("evaluate", "--scenario-file", paper, "--scenario", "scenario_1",
                      "scenario_2", "scenario_3", "--attempts", "3", "--horizons", "3", "5",
                      "7", "--map", map_source, "--models", args.models, "--workers",
                      str(args.workers), "--json", out)
            with open(out) as f:
                runs = json.load(f)["runs"]
            report[f"table2_{map_source}"] = [{k: r[k] for k in ("scenario", "horizon", "seed",
                                                                  "success", "reason")}
                                              for r in runs]
            failures = "; ".join(f"{r['scenario']} N={r['horizon']} seed {r['seed']}: "
                                 f"{r['reason']}" for r in runs if not r["success"])
            lines.append(f"| {map_source} | {sum(r['success'] for r in runs)}/{len(runs)} | "
                         f"{failures or '-'} |")
        summary = run_candidate("{}", args.terrains, args.first_seed, ["truth", "camera"],
                                args.workers, folder, controller=block, models=args.models,
                                tag="random_terrain")
        report["benchmark"] = summary
        seeds = f"{args.first_seed}-{args.first_seed + args.terrains - 1}"
        lines += ["", f"## Random-terrain benchmark, seeds {seeds}", "",
                  "| map | success | failures |", "| --- | --- | --- |"]
        for row in summary:
            failures = ", ".join(f"{k} {n}" for k, n in row["failures"].items() if n)
            lines.append(f"| {row['map']} | {row['successes']}/{row['runs']} | "
                         f"{failures or '-'} |")
    write_json_atomic(outputs[0], report)
    write_text_atomic(outputs[1], "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
