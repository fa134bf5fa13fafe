"""The controller surrogate's velocity tracking: the measurements of issue 3 and the Fig. 3 figure.

    .venv/bin/python analysis/tracking.py            # everything (about 500 simulated s)
    .venv/bin/python analysis/tracking.py --only step sweep

Writes analysis/results/tracking.json (every run's `quadstep track`-style summary),
analysis/results/tracking_runs.md (the tables) and the figures
analysis/figures/tracking.png (commanded, filtered reference and measured vx over time for
steps 0 -> 1 -> 0 m/s, like the paper's Fig. 3) and analysis/figures/tracking_sweep.png.
Every run uses the default scenario configuration (plant 1 ms, point contact, SAP) on
open ground unless said otherwise.
"""

import argparse
import dataclasses as dc
import json
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
FIGURES = os.path.join(HERE, "figures")

SWEEP_SPEEDS = [round(0.1 * k, 1) for k in range(11)]
OMNI_COMMANDS = [(0.0, 0.3, 0.0), (0.0, -0.3, 0.0), (0.0, 0.0, 0.6), (0.0, 0.0, -0.6),
                 (0.5, 0.3, 0.0), (0.5, -0.3, 0.0), (0.5, 0.0, 0.6), (0.5, 0.0, -0.6)]
STEP_SCHEDULE = [(0.0, (0.0, 0.0, 0.0)), (1.0, (1.0, 0.0, 0.0)), (8.0, (0.0, 0.0, 0.0))]
STEP_DURATION_S = 14.0


def _write_atomic(path, text):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


TIME_STEP = None


def run_case(name, scenario, schedule, duration_s, seed=0):
    from quadstep.controller.track import RunTracking, Summarise
    if TIME_STEP is not None:
        scenario.plant.time_step = TIME_STEP
    run = RunTracking(scenario, schedule, duration_s, seed=seed)
    summary = Summarise(run, schedule[-1][1], duration_s)
    summary["name"] = name
    print(f"{name}: fell={summary['fell']} mean={np.round(summary['mean_velocity'], 3).tolist()} "
          f"err={np.round(summary['tracking_error'], 3).tolist()} "
          f"lat={summary['lateral_drift_m']:.3f} head={math.degrees(summary['heading_drift_rad']):.2f}deg "
          f"steps={summary['touchdowns']}/{summary['full_stance_events']} "
          f"rtf={summary['realtime_factor']:.2f} (cpu {summary['realtime_factor_cpu']:.2f})",
          flush=True)
    return run, summary


def open_ground():
    from quadstep.scenario import OpenGroundScenario
    return OpenGroundScenario()


def blind_scenarios():
    """(name, scenario, speed, duration): the blind step/stair crossings."""
    from quadstep.scenario import LoadScenario
    stairs = LoadScenario(None, "stairs")
    from quadstep.scenario import Step
    step = LoadScenario(None, "scenario_2")
    # scenario_2's 6 cm step alone (its gaps removed: a blind robot steps into them), from
    # 0.7 m before the step: up at x = 2.30 and down again at 2.90.
    step.terrain.features = [f for f in step.terrain.features if isinstance(f, Step)]
    step.start.x = 1.6
    return [("stairs_0.3", stairs, 0.3, 8.0), ("scenario_2_step_0.3", step, 0.3, 6.0)]


def figure_step(run, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    t = run.time_s
    ax.plot(t, run.velocity_B[:, 0], color="tab:blue", lw=1.0, label="measured $v_x$ (base)")
    ax.plot(t, run.reference[:, 0], color="tab:orange", lw=1.6, label="reference (response model)")
    ax.step(t, run.command[:, 0], where="post", color="k", lw=1.2, ls="--", label="command")
    steps = np.flatnonzero(np.diff(run.touchdown_count) > 0) + 1
    ax.plot(t[steps], np.full(len(steps), -0.12), "|", color="tab:gray", ms=6,
            label="full-stance touchdowns")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("$v_x$ (m/s)")
    ax.set_ylim(-0.2, 1.3)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title("Controller surrogate: forward velocity tracking (steps 0 -> 1 -> 0 m/s)")
    fig.tight_layout()
    fig.savefig(path + ".tmp.png", dpi=130)
    os.replace(path + ".tmp.png", path)
    plt.close(fig)


def figure_sweep(summaries, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sweep = [s for s in summaries if s["name"].startswith("vx_")]
    if not sweep:
        return
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.0))
    cmd = [s["command"][0] for s in sweep]
    axes[0].plot([0, 1], [0, 1], "k--", lw=0.8)
    axes[0].plot(cmd, [s["mean_velocity"][0] for s in sweep], "o", color="tab:blue")
    axes[0].set_xlabel("commanded $v_x$ (m/s)")
    axes[0].set_ylabel("mean measured $v_x$, 2nd half (m/s)")
    axes[0].grid(alpha=0.3)
    axes[1].plot(cmd, [abs(s["tracking_error"][0]) for s in sweep], "o-", label="|mean $v_x$ error| (m/s)")
    axes[1].plot(cmd, [abs(s["lateral_drift_m"]) for s in sweep], "s-", label="|lateral drift| (m)")
    axes[1].plot(cmd, [abs(math.radians(1) and math.degrees(s["heading_drift_rad"])) / 100 for s in sweep],
                 "^-", label="|heading drift| (deg / 100)")
    axes[1].axhline(0.05, color="r", lw=0.8, ls=":")
    axes[1].set_xlabel("commanded $v_x$ (m/s)")
    axes[1].legend(fontsize=7)
    axes[1].grid(alpha=0.3)
    fig.suptitle("20 s holds on open ground", fontsize=9)
    fig.tight_layout()
    fig.savefig(path + ".tmp.png", dpi=130)
    os.replace(path + ".tmp.png", path)
    plt.close(fig)


def markdown(summaries):
    lines = ["| run | command | fell | mean velocity (2nd half) | error | lateral drift (m) | "
             "heading drift (deg) | max roll/pitch (deg) | footsteps / full-stance edges | RTF (wall / cpu) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for s in summaries:
        lines.append(
            f"| {s['name']} | {tuple(round(v, 2) for v in s['command'])} | {s['fell']} | "
            f"{', '.join(f'{v:+.3f}' for v in s['mean_velocity'])} | "
            f"{', '.join(f'{v:+.3f}' for v in s['tracking_error'])} | {s['lateral_drift_m']:+.3f} | "
            f"{math.degrees(s['heading_drift_rad']):+.2f} | {s['max_abs_roll_pitch_deg']:.1f} | "
            f"{s['touchdowns']} / {s['full_stance_events']} | "
            f"{s['realtime_factor']:.2f} / {s['realtime_factor_cpu']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None,
                        choices=["step", "sweep", "omni", "blind", "long", "rtf"],
                        help="run only these groups (default: all)")
    parser.add_argument("--sweep-duration", type=float, default=20.0)
    parser.add_argument("--long-duration", type=float, default=60.0)
    parser.add_argument("--time-step", type=float, default=None,
                        help="plant time step for every run (default: the scenario's, 1 ms)")
    parser.add_argument("--tag", default="", help="suffix of the output files, e.g. _dt2ms")
    args = parser.parse_args(argv)
    global TIME_STEP
    TIME_STEP = args.time_step
    groups = args.only or ["step", "sweep", "omni", "blind", "long"]
    os.makedirs(RESULTS, exist_ok=True)
    os.makedirs(FIGURES, exist_ok=True)
    json_path = os.path.join(RESULTS, f"tracking{args.tag}.json")
    previous = {}
    if os.path.exists(json_path):
        with open(json_path) as f:
            previous = {s["name"]: s for s in json.load(f)["runs"]}
    summaries = []
    if "step" in groups:
        run, s = run_case("step_0_1_0", open_ground(), STEP_SCHEDULE, STEP_DURATION_S)
        # Settling: time from each command step until |vx - command| stays within 0.05 m/s
        # (velocity averaged over one gait cycle, 0.64 s), and the footsteps in between.
        s["settling"] = settling(run)
        summaries.append(s)
        figure_step(run, os.path.join(FIGURES, f"tracking{args.tag}.png"))
    if "sweep" in groups:
        for vx in SWEEP_SPEEDS:
            summaries.append(run_case(f"vx_{vx:.1f}", open_ground(), [(0.0, (vx, 0.0, 0.0))],
                                      args.sweep_duration)[1])
    if "omni" in groups:
        for command in OMNI_COMMANDS:
            name = "omni_" + "_".join(f"{v:+.1f}" for v in command)
            summaries.append(run_case(name, open_ground(), [(0.0, command)], args.sweep_duration)[1])
    if "blind" in groups:
        for name, scenario, speed, duration in blind_scenarios():
            summaries.append(run_case(name, scenario, [(0.0, (speed, 0.0, 0.0))], duration)[1])
    if "rtf" in groups:
        # Real-time factor at the default 1 ms plant step and at 2 ms (point contact, SAP).
        for dt in (0.001, 0.002):
            scenario = open_ground()
            scenario.plant.time_step = dt
            summaries.append(run_case(f"rtf_dt{dt * 1000:.0f}ms_0.5", scenario,
                                      [(0.0, (0.5, 0.0, 0.0))], 10.0)[1])
    if "long" in groups:
        summaries.append(run_case("long_0.5", open_ground(), [(0.0, (0.5, 0.0, 0.0))],
                                  args.long_duration)[1])
    merged = dict(previous)
    merged.update({s["name"]: s for s in summaries})
    order = sorted(merged.values(), key=lambda s: ("step vx_ omni stairs scenario long rtf".find(
        s["name"].split("_")[0][:5]), s["name"]))
    _write_atomic(json_path, json.dumps({"runs": order}, indent=1) + "\n")
    _write_atomic(os.path.join(RESULTS, f"tracking_runs{args.tag}.md"), markdown(order))
    figure_sweep(order, os.path.join(FIGURES, f"tracking_sweep{args.tag}.png"))
    return 0


def settling(run, tolerance=0.05, window_s=0.64):
    t = run.time_s
    dt = t[1] - t[0]
    k = max(1, int(round(window_s / dt)))
    kernel = np.ones(k) / k
    # Trailing mean over one gait cycle (a centred one would anticipate the step).
    vx = np.convolve(run.velocity_B[:, 0], kernel, mode="full")[:len(t)]
    out = []
    changes = np.flatnonzero(np.abs(np.diff(run.command[:, 0])) > 1e-9) + 1
    bounds = list(changes) + [len(t)]
    for a, b in zip(changes, bounds[1:]):
        target = run.command[a, 0]
        inside = np.abs(vx[a:b] - target) <= tolerance
        # The first time after which it stays inside.
        outside = np.flatnonzero(~inside)
        first = a + (outside[-1] + 1 if len(outside) else 0)
        settle_s = float(t[min(first, len(t) - 1)] - t[a])
        steps = int(run.touchdown_count[min(first, len(t) - 1)] - run.touchdown_count[a])
        ref_inside = np.flatnonzero(np.abs(run.reference[a:b, 0] - target) > tolerance)
        ref_s = float(t[a + ref_inside[-1] + 1] - t[a]) if len(ref_inside) else 0.0
        out.append({"from_t_s": float(t[a]), "to_command": float(target),
                    "settling_time_s": settle_s, "footsteps_to_settle": steps,
                    "reference_settling_time_s": ref_s})
    return out


if __name__ == "__main__":
    sys.exit(main())
