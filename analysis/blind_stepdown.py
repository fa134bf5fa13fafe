"""The blind controller surrogate on step-downs: issue 14's table of what the black box can do.

    .venv/bin/python analysis/blind_stepdown.py --tag _late_contact   # the committed surrogate
    .venv/bin/python analysis/blind_stepdown.py \
        --controller-set "{force_distribution_bounded: false, late_descent_speed_mps: 0.3}"
                                                  # before late-contact handling (blind_stepdown.md)

Three terrains (the issue's "What the black box can and cannot do"), each on the default
1.2 m walkway with the goal 0.8 m past its last edge:

- `stairs_down`: 4 cm risers 0.30 m apart up to a 12 cm tread and down again (treads at
  4, 8, 12, 8, 4 cm from x = 1.0 to 2.5);
- `platform_7cm`: a 0.6 m platform 7 cm high from x = 1.0;
- `platform_5cm`: the same, 5 cm high.

The blind baseline (`quadstep simulate --planner blind`: a constant forward command that
stops at the goal) walks each at 0.3, 0.5 and 0.8 m/s from two starts, seed 0 (the
scenario's start) and seed 1 (the contract's seeded start perturbation). One simulation at a
time. Writes analysis/results/blind_stepdown<TAG>.md and .json and the scenario file it ran,
analysis/results/blind_stepdown<TAG>.yaml, so that any run can be replayed:

    quadstep simulate --planner blind --blind-speed 0.3 --seed 1 \\
        --scenario-file analysis/results/blind_stepdown.yaml --scenario stairs_down

`--controller-set YAML` overrides ControllerConfig fields (as a scenario's `controller:`
block); the scenario file then carries that block.
"""

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")

SPEEDS_MPS = (0.3, 0.5, 0.8)
SEEDS = (0, 1)
# (name, description, features as scenario-file YAML, goal x (m)).
TERRAINS = (
    ("stairs_down", "4 cm risers 0.30 m apart up to 12 cm and down again (x = 1.0 to 2.5)",
     ["!Step {x: 1.0, length: 0.3, height: 0.04}", "!Step {x: 1.3, length: 0.3, height: 0.08}",
      "!Step {x: 1.6, length: 0.3, height: 0.12}", "!Step {x: 1.9, length: 0.3, height: 0.08}",
      "!Step {x: 2.2, length: 0.3, height: 0.04}"], 3.3),
    ("platform_7cm", "a 0.6 m platform 7 cm high (x = 1.0 to 1.6)",
     ["!Step {x: 1.0, length: 0.6, height: 0.07}"], 2.4),
    ("platform_5cm", "a 0.6 m platform 5 cm high (x = 1.0 to 1.6)",
     ["!Step {x: 1.0, length: 0.6, height: 0.05}"], 2.4),
)
TIME_LIMIT_S = 25.0


def scenario_text(controller_yaml=None) -> str:
    """The three terrains as one scenario file (docs/scenario-format.md)."""
    lines = ["# Blind step-down terrains (analysis/blind_stepdown.py).", ""]
    for name, description, features, goal_x in TERRAINS:
        lines += [f"{name}:", f"  description: {description}",
                  "  start: {x: 0.0, y: 0.0, yaw: 0.0}", f"  goal: {{x: {goal_x}, y: 0.0}}",
                  f"  time_limit: {TIME_LIMIT_S}"]
        if controller_yaml:
            lines.append(f"  controller: {controller_yaml}")
        lines += ["  terrain:", "    features:"] + [f"    - {f}" for f in features]
    return "\n".join(lines) + "\n"


def run_one(scenario, name, speed, seed):
    """One blind run: the contract's record plus the trunk's worst attitude and lowest height."""
    from quadstep.evaluation.metrics import roll_pitch_of
    from quadstep.evaluation.runs import RunTraversal

    outcome = RunTraversal(scenario, name, planner="blind", blind_speed=speed, seed=seed)
    result = dict(outcome.result)
    R = outcome.log.field("R_WB").reshape(-1, 3, 3)
    roll_pitch = np.degrees(np.array([roll_pitch_of(r) for r in R]))
    p = outcome.log.field("p_com_W")
    k = int(np.argmax(np.abs(roll_pitch).max(axis=1)))
    result.update(max_abs_roll_deg=float(np.abs(roll_pitch[:, 0]).max()),
                  max_abs_pitch_deg=float(np.abs(roll_pitch[:, 1]).max()),
                  worst_tilt_x_m=float(p[k, 0]), worst_tilt_time_s=float(outcome.log.times[k]),
                  blind_speed_mps=speed)
    return result


def cell(runs):
    """One table cell: how the two starts ended."""
    n = len(runs)
    fell = [r for r in runs if r["fell"]]
    reached = [r for r in runs if r["reached_goal"] and not r["fell"]]
    parts = []
    if fell:
        tilt = max(max(r["max_abs_roll_deg"], r["max_abs_pitch_deg"]) for r in fell)
        where = ", ".join(f"x {r['worst_tilt_x_m']:.2f}" for r in fell)
        roll = max(r["max_abs_roll_deg"] for r in fell)
        pitch = max(r["max_abs_pitch_deg"] for r in fell)
        parts.append(f"**falls {len(fell)}/{n}** (roll {roll:.0f}°, pitch {pitch:.0f}°; {where})")
        del tilt
    if reached:
        unsafe = [r["unsafe_footholds"] for r in reached]
        text = f"{len(reached)}/{n} reach the goal"
        if any(unsafe):
            text += f" ({'+'.join(str(u) for u in unsafe)} unsafe footholds)"
        parts.append(text)
    other = n - len(fell) - len(reached)
    if other:
        parts.append(f"{other}/{n} time limit")
    return "; ".join(parts)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller-set", default=None, metavar="YAML",
                        help="ControllerConfig fields to override, as in a scenario's "
                             "controller: block, e.g. \"{late_descent_speed_mps: 0.3}\"")
    parser.add_argument("--tag", default="", help="suffix of the output files")
    parser.add_argument("--speeds", type=float, nargs="+", default=list(SPEEDS_MPS))
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    parser.add_argument("--terrains", nargs="+", default=[t[0] for t in TERRAINS])
    args = parser.parse_args(argv)

    from quadstep.scenario import LoadScenarioFromString, ValidateScenario

    text = scenario_text(args.controller_set)
    out = os.path.join(RESULTS, f"blind_stepdown{args.tag}")
    os.makedirs(RESULTS, exist_ok=True)
    with open(out + ".yaml", "w") as f:
        f.write(text)
    command = "analysis/blind_stepdown.py" + (f" --tag {args.tag}" if args.tag else "") + (
        f" --controller-set \"{args.controller_set}\"" if args.controller_set else "")
    runs, started = [], time.perf_counter()
    for name in args.terrains:
        scenario = LoadScenarioFromString(text, name)
        problems = ValidateScenario(scenario)
        if problems:
            parser.error(problems[0])
        for speed in args.speeds:
            for seed in args.seeds:
                result = run_one(scenario, name, speed, seed)
                runs.append(result)
                print(f"{name} {speed} m/s seed {seed}: {result['reason']}; max roll "
                      f"{result['max_abs_roll_deg']:.0f}, pitch {result['max_abs_pitch_deg']:.0f} "
                      f"deg at x {result['worst_tilt_x_m']:.2f} (t {result['worst_tilt_time_s']:.2f} "
                      f"s); {result['sim_time_s']:.1f} s sim in {result['wall_time_s']:.0f} s",
                      flush=True)
    wall = time.perf_counter() - started

    lines = ["# The blind controller surrogate on step-downs", "",
             f"Made by `.venv/bin/python {command}` ({wall:.0f} s, one run at a time). "
             "Each run is `quadstep simulate --planner blind --blind-speed V --seed S "
             f"--scenario-file analysis/results/blind_stepdown{args.tag}.yaml --scenario NAME` "
             "(the blind baseline: a constant forward command, stopped at the goal, 0.8 m past "
             "the terrain's last edge); seed 0 is the scenario's start, seed 1 the contract's "
             "perturbed start. Controller: " + (f"`{args.controller_set}`"
                                                if args.controller_set else
                                                "the committed ControllerConfig defaults") + ".",
             "", "A cell counts the two starts: falls (the worst roll and pitch over the falling "
             "runs, and where along x the trunk was most tilted), reached the goal (with the "
             "unsafe footholds of each run that did), or the time limit.", "",
             "| terrain | " + " | ".join(f"{v} m/s" for v in args.speeds) + " |",
             "| --- |" + " --- |" * len(args.speeds)]
    for name, description, _, _ in TERRAINS:
        if name not in args.terrains:
            continue
        row = [cell([r for r in runs if r["scenario"] == name and r["blind_speed_mps"] == v])
               for v in args.speeds]
        lines.append(f"| `{name}`: {description} | " + " | ".join(row) + " |")
    lines += ["", "Every run:", "", "| terrain | speed (m/s) | seed | outcome | max roll (°) | "
              "max pitch (°) | most tilted at x (m), t (s) | sim time (s) |",
              "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in runs:
        lines.append(f"| {r['scenario']} | {r['blind_speed_mps']} | {r['seed']} | {r['reason']} | "
                     f"{r['max_abs_roll_deg']:.1f} | {r['max_abs_pitch_deg']:.1f} | "
                     f"{r['worst_tilt_x_m']:.2f}, {r['worst_tilt_time_s']:.2f} | "
                     f"{r['sim_time_s']:.1f} |")
    with open(out + ".md", "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(out + ".json", "w") as f:
        json.dump({"command": command, "controller_set": args.controller_set, "runs": runs},
                  f, indent=1)
    print(f"wrote {out}.md, .json and .yaml")
    return 0


if __name__ == "__main__":
    sys.exit(main())
