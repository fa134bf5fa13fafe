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
# Steps 0 -> 1 -> 0 m/s near these times, each moved to the full-stance touchdown just
# before it: the planner (like the paper's) changes the command only at touchdowns.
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


def step_schedule_at_touchdowns():
    """STEP_SCHEDULE with each change moved to the last full-stance touchdown before it
    (found by simulating up to it: the run is deterministic, so its past does not change)."""
    from quadstep.controller.track import RunTracking
    schedule = [STEP_SCHEDULE[0]]
    for t_change, command in STEP_SCHEDULE[1:]:
        run = RunTracking(open_ground(), schedule, t_change)
        edges = np.flatnonzero(np.diff(run.touchdown_count) > 0) + 1
        # The edge is logged at the first sample after it; the detector holds its time too.
        schedule.append((float(run.time_s[edges[-1]]), command))
    return schedule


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


def checks(runs):
    """(requirement, measured, pass) rows for issue 3's "What it must show"."""
    by = {s["name"]: s for s in runs}
    rows = []
    sweep = [by[f"vx_{v:.1f}"] for v in SWEEP_SPEEDS if f"vx_{v:.1f}" in by]
    if sweep:
        worst_e = max(abs(s["tracking_error"][0]) for s in sweep)
        worst_lat = max(abs(s["lateral_drift_m"]) for s in sweep)
        worst_head = max(abs(math.degrees(s["heading_drift_rad"])) for s in sweep)
        fell = any(s["fell"] for s in sweep)
        rows.append((f"vx 0.0..1.0 held {sweep[0]['duration_s']:.0f} s: no fall",
                     f"{sum(s['fell'] for s in sweep)} falls in {len(sweep)}", not fell))
        rows.append(("... mean vx error, 2nd half <= 0.05 m/s", f"worst {worst_e:.4f} m/s",
                     worst_e <= 0.05))
        rows.append(("... lateral drift < 0.1 m", f"worst {worst_lat:.3f} m", worst_lat < 0.1))
        rows.append(("... heading drift < 5 deg", f"worst {worst_head:.2f} deg", worst_head < 5))
    omni = [s for s in runs if s["name"].startswith("omni_")]
    if omni:
        lin = max(max(abs(s["tracking_error"][0]), abs(s["tracking_error"][1])) for s in omni)
        ang = max(abs(s["tracking_error"][2]) for s in omni)
        rows.append((f"vy +-0.3, yaw +-0.6 (alone, with vx 0.5; {len(omni)} runs): no fall",
                     f"{sum(s['fell'] for s in omni)} falls", not any(s["fell"] for s in omni)))
        rows.append(("... linear errors <= 0.05 m/s, yaw-rate error <= 0.1 rad/s",
                     f"worst {lin:.4f} m/s, {ang:.4f} rad/s", lin <= 0.05 and ang <= 0.1))
    if "step_0_1_0" in by:
        s = by["step_0_1_0"]
        settle = s.get("settling") or []
        text = "; ".join(
            f"{x['from']:.1f} -> {x['to_command']:.1f} m/s: settled after "
            f"{x['footsteps_to_settle']} footsteps ({x['settling_time_s']:.2f} s); fraction of "
            f"the change at footsteps 1-3: "
            f"{', '.join(f'{v:.2f}' for v in x['fraction_of_change_at_footsteps_1_2_3'])}"
            for x in settle)
        rows.append(("steps 0 -> 1 -> 0 m/s: no fall, settles in more than one step",
                     text or "-", (not s["fell"]) and all(x["footsteps_to_settle"] > 1
                                                         for x in settle)))
    for name, label in (("stairs_0.3", "blind over the stairs' 5 cm risers at 0.3 m/s"),
                        ("scenario_2_step_0.3", "blind over scenario_2's 6 cm step at 0.3 m/s")):
        if name in by:
            s = by[name]
            rows.append((label + ": no fall", f"fell={s['fell']}, max roll/pitch "
                         f"{s['max_abs_roll_pitch_deg']:.1f} deg, x {s['command'][0]:.1f} m/s",
                         not s["fell"]))
    if "long_0.5" in by:
        s = by["long_0.5"]
        e = s.get("full_stance_edges_per_footstep") or {}
        ok = (e.get("min") == e.get("max") == 1 and not s["fell"])
        rows.append((f"exactly one full-stance rising edge per footstep, {s['duration_s']:.0f} s "
                     "at 0.5 m/s", f"{e.get('footsteps')} footsteps, edges per footstep "
                     f"min {e.get('min')} max {e.get('max')}; totals {s['touchdowns']} / "
                     f"{s['full_stance_events']}", ok))
    phases = [s for s in runs if s["name"].startswith("phase_")]
    for speed in sorted({s["command"][0] for s in phases}):
        group = [s for s in phases if s["command"][0] == speed]
        falls = sum(s["fell"] for s in group)
        crossed = [s for s in group if not s["fell"]]
        tilt = max((s["max_abs_roll_pitch_deg"] for s in crossed), default=float("nan"))
        failed = ", ".join(f"{s['name']} (fell at {s['fall_time_s']:.2f} s)"
                           for s in group if s["fell"])
        rows.append((f"(extra) blind over the 6 cm step up and down at {speed:.1f} m/s, "
                     f"{len(group)} start phases: no fall",
                     f"{len(crossed)} of {len(group)} crossed (max roll/pitch {tilt:.1f} deg)"
                     + (f"; fell: {failed}" if failed else ""), falls == 0))
    for name in sorted(n for n in by if n.startswith("rtf_")):
        s = by[name]
        rows.append((f"real-time factor ({name}: 10 s at 0.5 m/s, point contact, SAP)",
                     f"wall {s['realtime_factor']:.2f}, CPU time {s['realtime_factor_cpu']:.2f}",
                     s["realtime_factor"] >= 3))
    return rows


def report(runs, tag):
    options = f" --time-step {TIME_STEP} --tag {tag}" if tag else ""
    lines = [f"# Controller surrogate: velocity tracking (issue 3){' ' + tag if tag else ''}", "",
             "Written by `.venv/bin/python analysis/tracking.py" + options + "` and then `"
             ".venv/bin/python analysis/tracking.py" + options + " --only phases"
             + ("" if tag else " rtf") + "` (about 10 and 3 minutes on this machine); "
             "every run is in `tracking" + tag + ".json` and the table "
             "`tracking_runs" + tag + ".md`; figures `analysis/figures/tracking" + tag + ".png`, "
             "`tracking_sweep" + tag + ".png`.", "",
             "| requirement | measured | pass |", "| --- | --- | --- |"]
    for requirement, measured, ok in checks(runs):
        lines.append(f"| {requirement} | {measured} | {'yes' if ok else 'NO'} |")
    from quadstep.scenario import Scenario
    scenario = Scenario()
    plant, controller, sensing = scenario.plant, scenario.controller, scenario.sensing
    time_step = TIME_STEP or plant.time_step
    lines += [
        "", "## Set-up", "",
        f"- Plant: discrete MultibodyPlant, time step {time_step * 1000:g} ms, "
        f"{plant.contact_model} contact, {plant.discrete_contact_approximation.upper()}, friction "
        f"{plant.friction}; joint PD in the plant's actuators (kp {plant.joint_kp}, kd "
        f"{plant.joint_kd}) plus the controller's feed-forward torques.",
        f"- Controller surrogate at {1 / controller.control_period_s:g} Hz; stance detector and "
        f"high-level state at {1 / sensing.sensing_period_s:g} Hz. Gait: "
        f"{controller.swing_duration_s} s swings, {controller.full_stance_duration_s} s full "
        f"stance; {controller.swing_clearance_m} m clearance. Response model: lag "
        f"{controller.response_time_constant_s} s, acceleration limit "
        f"{controller.response_acceleration_limit}.",
        "- Open ground unless named: `stairs` is the packaged scenario from its start; "
        "`scenario_2_step` is scenario_2's 6 cm step alone (its gaps removed: a blind robot "
        "steps into them) from x = 1.6 m, up at 2.30 m and down at 2.90 m.",
        "- Means and errors over the second half of each run, in the base frame; drifts are the "
        "final offsets from the integrated reference path (lateral, in its heading) and heading.",
        "- Settling: the per-footstep mean vx (between consecutive full-stance touchdowns) after a "
        "command step, until it stays within 0.05 m/s of the command (the real Aliengo reaches "
        "0.5-0.65 of a change in its first footstep and all of it by the second: "
        "analysis/results/response_model_real.md).",
        "- Edges per footstep: full-stance rising edges between consecutive lift-offs of the "
        "controller's gait (each must be exactly 1).",
        "- Real-time factor: simulated / wall-clock time of `Simulator.AdvanceTo`; the CPU-time "
        "factor divides by this process's CPU time instead, which does not count the time that "
        "other engineers' jobs took the machine's two cores (the load average was 4-5 during "
        "these runs).", ""]
    lines += NOTES
    return "\n".join(lines) + "\n"


NOTES = [
    "## Notes", "",
    "- The 1 ms and 2 ms plant steps give the same tracking (compare `tracking.md` with "
    "`tracking_dt2ms.md`); 2 ms is about 1.4x faster. The real-time factor target (>= 3) "
    "holds at 1 ms only on a quiet machine (3.5 here; 1.3-2 while the other engineers' jobs "
    "shared the two cores), at 2 ms with margin (4.9).",
    "- Response: the per-footstep mean speed covers about 0.4 of a command step in the first "
    "footstep after it (the command changes at a full-stance touchdown, as the planner sends "
    "it), 0.93-0.97 in the second and 1.01-1.05 in the third, settled after 2-3 footsteps. "
    "The real Aliengo covers 0.49-0.65, 0.95-1.07 and overshoots a few to 15 % at its second "
    "step (analysis/results/response_model_real.md, whose fit gave the response model's "
    "defaults, tau 0.1 s and 3 m/s^2). `command_gain` (default 1) reproduces the real "
    "robot's steady-state under-tracking (about 0.95) when wanted.",
    "- Blind edges: a foot can land on a step's edge; the swing aims below the expected ground, "
    "a swing foot that touched down but slid off no longer counts as down, and the next "
    "diagonal lifts only when all four feet have carried load for 10 ms, which is what lets "
    "all 24 phase/speed cases cross. The planner's unsafe-edge cells exclude such footholds.",
    "- Tilt: up to 5 deg at 1 m/s on flat ground and 10-15 deg on the blind step and stairs "
    "(the trunk's height follows the mean touchdown height of the feet, so it pitches while "
    "two feet are up and two down).", ""]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None,
                        choices=["step", "sweep", "omni", "blind", "long", "rtf", "phases"],
                        help="run only these groups (default: all)")
    parser.add_argument("--sweep-duration", type=float, default=20.0)
    parser.add_argument("--long-duration", type=float, default=60.0)
    parser.add_argument("--time-step", type=float, default=None,
                        help="plant time step for every run (default: the scenario's, 1 ms)")
    parser.add_argument("--tag", default="", help="suffix of the output files, e.g. _dt2ms")
    parser.add_argument("--report-only", action="store_true",
                        help="rewrite the .md files from the JSON without simulating")
    args = parser.parse_args(argv)
    global TIME_STEP
    TIME_STEP = args.time_step
    groups = [] if args.report_only else (args.only or ["step", "sweep", "omni", "blind", "long"])
    os.makedirs(RESULTS, exist_ok=True)
    os.makedirs(FIGURES, exist_ok=True)
    json_path = os.path.join(RESULTS, f"tracking{args.tag}.json")
    previous = {}
    if os.path.exists(json_path):
        with open(json_path) as f:
            previous = {s["name"]: s for s in json.load(f)["runs"]}
    summaries = []
    if "step" in groups:
        run, s = run_case("step_0_1_0", open_ground(), step_schedule_at_touchdowns(),
                          STEP_DURATION_S)
        # Settling: footsteps until the per-footstep mean speed stays within 0.05 m/s.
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
    if "phases" in groups:
        # The 6 cm step (up at 2.30 m, down at 2.90 m) from 8 start offsets, 4 cm apart (the
        # gait meets the edge in 8 phases of a 1 m/s stride), at 0.3, 0.6 and 1.0 m/s.
        for speed, duration in ((0.3, 6.0), (0.6, 3.5), (1.0, 2.6)):
            for k in range(8):
                scenario = blind_scenarios()[1][1]
                scenario.start.x = 1.6 + 0.04 * k
                summaries.append(run_case(f"phase_{speed:.1f}_{k}", scenario,
                                          [(0.0, (speed, 0.0, 0.0))], duration)[1])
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
    order = sorted(merged.values(), key=lambda s: ("step vx_ omni stairs scenario phase long rtf".find(
        s["name"].split("_")[0][:5]), s["name"]))
    _write_atomic(json_path, json.dumps({"runs": order}, indent=1) + "\n")
    _write_atomic(os.path.join(RESULTS, f"tracking_runs{args.tag}.md"), markdown(order))
    _write_atomic(os.path.join(RESULTS, f"tracking{args.tag}.md"), report(order, args.tag))
    if not args.report_only:
        figure_sweep(order, os.path.join(FIGURES, f"tracking_sweep{args.tag}.png"))
    return 0


def settling(run, tolerance=0.05):
    """Per command step: footsteps until the per-footstep mean vx stays within `tolerance`.

    A footstep's mean speed is the mean measured vx between two consecutive full-stance
    touchdowns (as the real-robot analysis measures step-average speed). Also the fraction of
    the change reached by the first three footsteps' means.
    """
    t = run.time_s
    edges = np.flatnonzero(np.diff(run.touchdown_count) > 0) + 1
    step_t = t[edges]
    step_means = np.array([run.velocity_B[a:b, 0].mean() for a, b in zip(edges[:-1], edges[1:])])
    out = []
    changes = np.flatnonzero(np.abs(np.diff(run.command[:, 0])) > 1e-9) + 1
    for c in changes:
        target, before = run.command[c, 0], run.command[c - 1, 0]
        # Footsteps that begin at or after the change, until the next change.
        end_t = t[changes[changes > c][0]] if np.any(changes > c) else t[-1]
        idx = [k for k in range(len(step_means))
               if step_t[k] >= t[c] - 0.011 and step_t[k + 1] <= end_t]
        means = step_means[idx]
        outside = np.flatnonzero(np.abs(means - target) > tolerance)
        settle_steps = int(outside[-1] + 2) if len(outside) else 1
        fractions = [float((m - before) / (target - before)) for m in means[:3]]
        out.append({"at_s": float(t[c]), "from": float(before), "to_command": float(target),
                    "footsteps_to_settle": settle_steps,
                    "settling_time_s": float(step_t[idx[settle_steps - 1] + 1] - t[c])
                    if len(idx) >= settle_steps else None,
                    "fraction_of_change_at_footsteps_1_2_3": fractions,
                    "footstep_mean_vx": [float(m) for m in means[:5]]})
    return out


if __name__ == "__main__":
    sys.exit(main())
