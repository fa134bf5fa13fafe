"""Closed loop with the calibrated twin, at small scale (issue 17, part 3): the paper's three
scenarios at N = 5 with the paper's action set (forward speeds only: the models below are
learned from forward-only data), ground-truth map, `--attempts` attempts each, one simulation
at a time.

    .venv/bin/python analysis/calibration_closed_loop.py [--attempts 2]

Four sweeps:
- today's surrogate, with models fitted on its own forward-only data;
- the calibrated surrogate (models/controller/aliengo_real.yaml), with models fitted on its own;
- the calibrated surrogate with today's surrogate's models (the first sweep's), and with the
  committed models/motion/surrogate: a planner that learned today's surrogate, walking the twin.
The models are fitted here on each controller's forward-only dataset from
analysis/calibration_report.py (run it first) and forward-only stepwise episodes collected
here (out/calibration/). Writes
analysis/results/calibration_closed_loop.md and .json.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))

from quadstep.files import write_json_atomic, write_text_atomic  # noqa: E402

CACHE = os.path.join(ROOT, "out", "calibration")
RESULTS = os.path.join(ROOT, "analysis", "results")
SCENARIOS = ("scenario_1", "scenario_2", "scenario_3")
PAPER_ACTIONS = "{forward_speed_min_mps: 0.0, lateral_speeds_mps: [], yaw_rates_radps: []}"


def scenario_file(name, controller_block):
    """scenarios/paper.yaml with the paper's action set and `controller_block` (a dict, or
    None for the defaults) in every scenario."""
    with open(os.path.join(ROOT, "scenarios", "paper.yaml")) as f:
        text = f.read()
    extra = f"  planner: {PAPER_ACTIONS}\n"
    if controller_block:
        extra += f"  controller: {json.dumps(controller_block)}\n"
    text = re.sub(r"(?m)^(scenario_\d+):\n", lambda m: f"{m.group(1)}:\n{extra}", text)
    path = os.path.join(CACHE, f"paper_forward_{name}.yaml")
    with open(path, "w") as f:
        f.write(text)
    return path


def closed_loop_models(name, config):
    """Models for the closed loop: fitted on analysis/calibration_report.py's forward-only
    dataset of `config` plus forward-only stepwise episodes (a new command at every touchdown,
    as the receding-horizon planner sends them), in out/calibration/models_NAME_closed_loop."""
    sys.path.insert(0, os.path.join(ROOT, "analysis"))
    import calibration_report as report
    from quadstep.evaluation.collect import MakeProtocol
    from quadstep.motion_models.dataset import FootstepDataset, concatenate_samples, read_dataset
    from quadstep.motion_models.fit_cli import write_model_set
    from quadstep.motion_models.fitting import fit_model_set
    import numpy as np
    stepwise = [e for e in MakeProtocol(repetitions=0, mixed_episodes=0, stepwise_episodes=8)
                if e.kind == "stepwise" and np.all(np.abs(e.commands[:, 1:]) < 1e-9)]
    forward = read_dataset(os.path.join(CACHE, f"data_{name}"))
    extra = report.collect(f"data_{name}_stepwise", config, stepwise, 0.0)
    data = FootstepDataset(concatenate_samples([forward.columns, extra.columns]), forward.meta)
    documents, fit = fit_model_set(data)
    out = os.path.join(CACHE, f"models_{name}_closed_loop")
    write_model_set(out, documents)
    return out, len(data), {k: fit["rmse"][k]["full"] for k in ("cdm", "fdm", "cvm")}


def sweep(label, scenarios, models, attempts, horizon):
    out = os.path.join(CACHE, f"closed_loop_{label}.json")
    command = [sys.executable, "-m", "quadstep", "evaluate", "--scenario-file", scenarios,
               "--scenario", *SCENARIOS, "--horizons", str(horizon), "--attempts",
               str(attempts), "--workers", "1", "--models", models, "--json", out]
    print(" ".join(command[2:]).replace(ROOT + "/", ""), flush=True)
    start = time.perf_counter()
    subprocess.run(command, check=True, cwd=ROOT,
                   env=dict(os.environ, PYTHONPATH=os.path.join(ROOT, "src")))
    with open(out) as f:
        document = json.load(f)
    document["wall_s"] = time.perf_counter() - start
    document["command"] = " ".join(["quadstep"] + command[3:]).replace(ROOT + "/", "")
    return document


def main(argv=None):
    from pydrake.common.yaml import yaml_load
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--attempts", type=int, default=2)
    parser.add_argument("--horizon", type=int, default=5)
    args = parser.parse_args(argv)
    calibrated = yaml_load(filename=os.path.join(ROOT, "models", "controller",
                                                 "aliengo_real.yaml"))["calibrated"]["controller"]
    files = {"default": scenario_file("default", None),
             "calibrated": scenario_file("calibrated", calibrated)}
    from quadstep.scenario import ControllerConfig, LoadScenario
    models = {}
    for name, config in (("default", ControllerConfig()),
                         ("calibrated", LoadScenario(os.path.join(
                             ROOT, "models", "controller", "aliengo_real.yaml"),
                             "calibrated").controller)):
        models[name] = closed_loop_models(name, config)
    sweeps = {
        "today's surrogate, its own models": ("default", files["default"], models["default"][0]),
        "calibrated surrogate, its own models": (
            "calibrated", files["calibrated"], models["calibrated"][0]),
        "calibrated surrogate, today's surrogate's models (above)": (
            "calibrated_with_default_models", files["calibrated"], models["default"][0]),
        "calibrated surrogate, today's committed models/motion/surrogate": (
            "calibrated_committed_models", files["calibrated"],
            os.path.join(ROOT, "models", "motion", "surrogate")),
    }
    results = {"models": {k: {"path": os.path.relpath(v[0], ROOT), "samples": v[1],
                              "held_out_rmse": v[2]} for k, v in models.items()}}
    for title, (label, scenarios, models) in sweeps.items():
        results[title] = sweep(label, scenarios, models, args.attempts, args.horizon)
    write_json_atomic(os.path.join(RESULTS, "calibration_closed_loop.json"), results)
    lines = ["# Closed loop with the calibrated twin (issue 17, part 3, small scale)", "",
             "Produced by `.venv/bin/python analysis/calibration_closed_loop.py --attempts "
             f"{args.attempts}` (after `analysis/calibration_report.py`, which collects the "
             "forward-only datasets and fits the models); numbers in "
             "`analysis/results/calibration_closed_loop.json`. scenarios/paper.yaml with the "
             f"paper's action set (forward speeds 0-1 m/s only), N = {args.horizon}, ground-truth "
             f"map, {args.attempts} attempts (seeds 0..{args.attempts - 1}), one simulation at a "
             "time. The models: fitted on the forward-only dataset of "
             "analysis/calibration_report.py and 6 forward-only stepwise episodes (a new command "
             "at every touchdown, as the planner sends them) of the same controller:", ""]
    for name, m in results["models"].items():
        lines.append(f"- {name}: `{m['path']}`, {m['samples']} footsteps, held-out runs' RMSE "
                     + " / ".join(f"{m['held_out_rmse'][k]:.4f}" for k in ("cdm", "fdm", "cvm")))
    lines += ["",
             "| controller, models | scenario | success | fell | unsafe footholds | footsteps "
             "| MAE CDM / FDM / CVM |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for title, document in results.items():
        if title == "models":
            continue
        for scenario in SCENARIOS:
            runs = [r for r in document["runs"] if r["scenario"] == scenario]
            ok = sum(r["success"] for r in runs)
            mae = [r.get("model_mae") or {} for r in runs]

            def mean(key):
                values = [m[key] for m in mae if m.get(key) is not None]
                return f"{sum(values) / len(values):.3f}" if values else "-"
            lines.append(
                f"| {title} | {scenario} | {ok}/{len(runs)} | {sum(r['fell'] for r in runs)} "
                f"| {sum(r['unsafe_footholds'] for r in runs)} "
                f"| {', '.join(str(r['footsteps']) for r in runs)} "
                f"| {mean('cdm_m')} / {mean('fdm_m')} / {mean('cvm_mps')} |")
    lines += ["", "Commands:", ""] + [f"- `{d['command']}` ({d['wall_s']:.0f} s wall)"
                                      for k, d in results.items() if k != "models"]
    write_text_atomic(os.path.join(RESULTS, "calibration_closed_loop.md"), "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
