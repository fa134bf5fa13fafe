"""The calibrated controller surrogate against the real Aliengo: statistics, cross-prediction, figures.

    .venv/bin/python analysis/calibration_report.py [--controller models/controller/aliengo_real.yaml]

Reads the calibrated controller that `quadstep calibrate --data data/aliengo_real/train --out
models/controller/aliengo_real.yaml` wrote, then:

1. collects, with today's default controller and with the calibrated one, the same
   forward-only protocol as the robot's logs (every forward speed 0.1-1.0 m/s held for
   --steady-hold s, and one repetition of `quadstep collect`'s forward-speed transitions), on
   open ground, one simulation at a time (kept in out/calibration/, reused when present);
2. scores the real robot's models (models/motion/aliengo_real) on each, fits models on each
   (held-out runs) and scores those on the real test day (data/aliengo_real/test): the issue's
   cross-prediction both ways, before and after;
3. compares each footstep statistic (controller/calibration.py) of the robot (both days) and
   of the two surrogates; draws the step response, the foot placement, the gain and the sway.

Writes analysis/results/calibration.md and .json, figures in analysis/figures/calibration/.
"""

import argparse
import dataclasses as dc
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))

from quadstep.controller import calibration as cal  # noqa: E402
from quadstep.files import write_json_atomic, write_text_atomic  # noqa: E402
from quadstep.motion_models.dataset import read_dataset, write_dataset  # noqa: E402
from quadstep.scenario import ControllerConfig, LoadScenario, Scenario  # noqa: E402

RESULTS = os.path.join(ROOT, "analysis", "results")
FIGURES = os.path.join(ROOT, "analysis", "figures", "calibration")
CACHE = os.path.join(ROOT, "out", "calibration")
GOAL = {"cdm": 0.019, "fdm": 0.030, "cvm": 0.10}


def protocol(steady_hold_s, seed=0):
    """The forward-only episodes: steady speeds and one repetition of the transitions."""
    from quadstep.evaluation.collect import MakeProtocol
    episodes = MakeProtocol(repetitions=1, mixed_episodes=0, seed=seed,
                            steady_hold_s=steady_hold_s, stepwise_episodes=0)
    return [e for e in episodes if np.all(np.abs(e.commands[:, 1:]) < 1e-9)]


def collect(name, config, episodes, steady_hold_s):
    """The dataset of `episodes` run with `config` (cached in out/calibration/NAME)."""
    from quadstep.evaluation.collect import RunEpisode
    from quadstep.motion_models.dataset import concatenate_samples
    from quadstep.motion_models.touchdowns import drop_mismatched_diagonals
    path = os.path.join(CACHE, name)
    recorded = {"config": dc.asdict(config), "episodes": [e.episode_id for e in episodes],
                "steady_hold_s": steady_hold_s}
    if os.path.isfile(os.path.join(path, "meta.json")):
        data = read_dataset(path)
        if data.meta.get("source", {}).get("recorded") == json.loads(json.dumps(recorded)):
            print(f"{name}: reusing {path} ({len(data)} samples)")
            return data
    parts, falls, wall = [], [], time.perf_counter()
    scenario = Scenario(controller=config)
    for i, episode in enumerate(episodes):
        samples, info = RunEpisode(episode, scenario)
        parts.append(samples)
        if info["fell"]:
            falls.append(episode.episode_id)
        print(f"{name}: {i + 1}/{len(episodes)} {episode.episode_id} {info['samples']} samples "
              f"({time.perf_counter() - wall:.0f} s)", flush=True)
    samples, _ = drop_mismatched_diagonals(concatenate_samples(parts))
    meta = {"source": {"kind": "analysis/calibration_report.py", "recorded": recorded,
                       "terrain": "open ground", "falls": falls},
            "controller": {"id": "quadstep-surrogate", "config": dc.asdict(config)}}
    write_dataset(path, samples, meta)
    return read_dataset(path)


def scores(models_dir, data, variant="full"):
    from quadstep.motion_models.model_set import MotionModelSet
    from quadstep.motion_models.score import score
    result = score(MotionModelSet.load(models_dir, variant), data)
    return {"n": result["n"], **result["rmse"]}


def fit_and_write(name, data):
    """Models fitted on `data` (held-out runs), written to out/calibration/models_NAME."""
    from quadstep.motion_models.fit_cli import write_model_set
    from quadstep.motion_models.fitting import fit_model_set
    documents, report = fit_model_set(data)
    out = os.path.join(CACHE, f"models_{name}")
    write_model_set(out, documents)
    return out, {k: report["rmse"][k]["full"] for k in ("cdm", "fdm", "cvm")}


def forward_subset(data):
    return data.subset(cal.forward_only(data))


def feet_by_speed(data):
    """{speed: (mean x offset of the four feet, of the landing pair, front |y|, rear |y|)}
    at the touchdowns of held steps."""
    n = len(data)
    feet = data.feet_rel_B.reshape(n, 4, 2)
    pair, landed = cal._landed(data)
    held = cal.held_forward(data)
    speeds = np.round(data.v_ref_prev[:, 0], 3)
    out = {}
    for v in np.unique(speeds[held]):
        m = held & (speeds == v)
        if m.sum() < cal.MIN_SAMPLES or v > 1.01:
            continue
        x = (feet[m, :, 0] - cal._NOMINAL_B[None, :, 0]).mean()
        landing = (landed[m, :, 0] - cal._NOMINAL_B[pair[m]][..., 0]).mean()
        y = np.abs(feet[m, :, 1])
        out[float(v)] = (float(x), float(landing), float(y[:, cal._FRONT].mean()),
                         float(y[:, ~cal._FRONT].mean()))
    return out


def response_curves(data):
    """Mean step speed fraction at steps -1..2 around a change of at least 0.3 m/s, up and down."""
    changes = cal.command_changes(data)
    gain = cal.gain_function(cal.steady_gain_by_speed(data))
    size = gain(changes.command) * changes.command - changes.speed_before
    out = {}
    for name, m in (("up", size > 0.3), ("down", size < -0.3)):
        frac = (changes.speed[m] - changes.speed_before[m, None]) / size[m, None]
        out[name] = {"n": int(m.sum()), "fraction": [0.0] + frac.mean(0).tolist()}
    return out


def figures(sets, paths):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(FIGURES, exist_ok=True)
    style = {"robot 2023-02-05": dict(color="k", marker="o"),
             "robot 2023-01-31": dict(color="0.5", marker="s"),
             "surrogate, default": dict(color="tab:red", marker="^"),
             "surrogate, calibrated": dict(color="tab:blue", marker="v")}
    # Step response.
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    for name, data in sets.items():
        curves = response_curves(data)
        for ax, direction in zip(axes, ("up", "down")):
            c = curves[direction]
            ax.plot([-1, 0, 1, 2], c["fraction"], label=f"{name} (n={c['n']})", **style[name])
    for ax, direction in zip(axes, ("speed up", "slow down")):
        ax.set_title(f"{direction} (change >= 0.3 m/s)")
        ax.set_xlabel("footstep after the command change")
        ax.axhline(1.0, color="0.8", lw=0.8)
        ax.set_xticks([-1, 0, 1, 2])
    axes[0].set_ylabel("fraction of the change (step-average speed)")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(paths["step_response"], dpi=120)
    plt.close(fig)
    # Foot placement.
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.6))
    for name, data in sets.items():
        feet = feet_by_speed(data)
        v = sorted(feet)
        for k, ax in enumerate(axes):
            ax.plot(v, [feet[s][k] for s in v], label=name, **style[name])
    for ax, title in zip(axes, ("four feet: mean x - nominal (m)",
                                "landing pair: x - nominal (m)", "front feet |y| (m)",
                                "rear feet |y| (m)")):
        ax.set_title(title)
        ax.set_xlabel("forward command (m/s)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(paths["foot_placement"], dpi=120)
    plt.close(fig)
    # Gain and sway.
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for name, data in sets.items():
        g = cal.steady_gain_by_speed(data)
        v = [s for s in sorted(g) if s <= 1.01]
        axes[0].plot(v, [g[s]["gain"] for s in v], label=name, **style[name])
        sw = cal.sway(data)
        v = [s for s in sorted(sw) if s <= 1.01]
        axes[1].plot(v, [abs(sw[s]["vy_alternation_mps"]) for s in v], label=name, **style[name])
    axes[0].set_title("steady gain (step speed / command)")
    axes[1].set_title("lateral sway: |vy at touchdown| alternation (m/s)")
    for ax in axes:
        ax.set_xlabel("forward command (m/s)")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(paths["gain_sway"], dpi=120)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default=os.path.join(ROOT, "models", "controller",
                                                             "aliengo_real.yaml"))
    parser.add_argument("--steady-hold", type=float, default=8.0)
    parser.add_argument("--collect-only", action="store_true")
    args = parser.parse_args(argv)
    calibrated = LoadScenario(args.controller, "calibrated").controller
    episodes = protocol(args.steady_hold)
    wall = time.perf_counter()
    sim = {"default": collect("data_default", ControllerConfig(), episodes, args.steady_hold),
           "calibrated": collect("data_calibrated", calibrated, episodes, args.steady_hold)}
    collect_wall = time.perf_counter() - wall
    if args.collect_only:
        return 0
    train = read_dataset(os.path.join(ROOT, "data", "aliengo_real", "train"))
    test = read_dataset(os.path.join(ROOT, "data", "aliengo_real", "test"))
    real_models = os.path.join(ROOT, "models", "motion", "aliengo_real")
    result = {"controller_file": os.path.relpath(args.controller, ROOT),
              "protocol": {"episodes": [e.episode_id for e in episodes],
                           "steady_hold_s": args.steady_hold},
              "samples": {k: len(v) for k, v in sim.items()}, "collect_wall_s": collect_wall,
              "real_models_on": {"real test day": scores(real_models, test),
                                 "real training day": scores(real_models, train)},
              "surrogate_models_on_real_test": {}, "surrogate_models_own_test": {}}
    for name, data in sim.items():
        result["real_models_on"][f"surrogate, {name}"] = scores(real_models, data)
        models, own = fit_and_write(name, data)
        result["surrogate_models_own_test"][name] = own
        result["surrogate_models_on_real_test"][name] = scores(models, test)
        # Without the feet inputs: the surrogate's feet follow its speed and phase so closely
        # that their fitted coefficients are large, and a few mm of difference in where the
        # robot's feet are shifts every prediction.
        result["surrogate_models_on_real_test"][f"{name}, no_feet variant"] = scores(
            models, test, "no_feet")
        result.setdefault("real_models_no_feet_on", {})[f"surrogate, {name}"] = scores(
            real_models, data, "no_feet")
    # The committed surrogate models (full protocol, today's controller), for reference.
    committed = os.path.join(ROOT, "models", "motion", "surrogate")
    result["surrogate_models_on_real_test"]["committed models/motion/surrogate"] = \
        scores(committed, test)
    result["real_models_on"]["committed data/surrogate (all commands)"] = scores(
        real_models, read_dataset(os.path.join(ROOT, "data", "surrogate")))
    sets = {"robot 2023-02-05": train, "robot 2023-01-31": test,
            "surrogate, default": sim["default"], "surrogate, calibrated": sim["calibrated"]}
    result["statistics"] = {name: cal.statistics(data) for name, data in sets.items()}
    # Foot placement at the calibration runs' speeds, as the calibration compares it.
    for name, data in sets.items():
        result["statistics"][name]["foot_placement"] = cal.foot_placement(data, cal.VERIFY_SPEEDS)
    paths = {k: os.path.join(FIGURES, f"{k}.png")
             for k in ("step_response", "foot_placement", "gain_sway")}
    figures(sets, paths)
    result["config"] = {"before": cal._fitted_fields(ControllerConfig()),
                        "after": cal._fitted_fields(calibrated)}
    write_json_atomic(os.path.join(RESULTS, "calibration.json"), result)
    write_text_atomic(os.path.join(RESULTS, "calibration.md"), markdown(result, paths))
    print(open(os.path.join(RESULTS, "calibration.md")).read())
    return 0


def _fmt(v, digits=4):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x, 3) if isinstance(x, float) else str(x) for x in v) + "]"
    return str(v)


def markdown(r, paths):
    rel = lambda p: os.path.relpath(p, RESULTS)  # noqa: E731
    lines = ["# The controller surrogate calibrated to the real Aliengo (issue 17, part 2)", "",
             "Produced by `.venv/bin/python analysis/calibration_report.py` (numbers: "
             "`analysis/results/calibration.json`), from the controller that "
             "`quadstep calibrate --data data/aliengo_real/train --out "
             "models/controller/aliengo_real.yaml` wrote (its report: "
             "`models/controller/aliengo_real.json`). Fitted on the 2023-02-05 logs only; "
             "2023-01-31 is held out.", "",
             f"Surrogate data: the robot logs' forward-only protocol ({len(r['protocol']['episodes'])} "
             f"episodes: each forward speed 0.1-1.0 m/s held {r['protocol']['steady_hold_s']:g} s, and one "
             "repetition of `collect`'s forward-speed transitions), on open ground, with today's default "
             f"controller and with the calibrated one ({r['samples']['default']} and "
             f"{r['samples']['calibrated']} footsteps).", "",
             "## Parameters before and after", "",
             "| parameter | before (default) | after (calibrated) |", "| --- | --- | --- |"]
    for name, before in r["config"]["before"].items():
        after = r["config"]["after"][name]
        lines.append(f"| `{name}` | {_fmt(before)} | {_fmt(after)} |")
    lines += ["", "## Cross-prediction (one-step RMSE: CDM m, FDM m, CVM m/s)", "",
              "Real robot's models (`models/motion/aliengo_real`) scoring:", "",
              "| data | n | CDM | FDM | CVM |", "| --- | ---: | ---: | ---: | ---: |"]
    for name, s in r["real_models_on"].items():
        lines.append(f"| {name} | {s['n']} | {s['cdm']:.4f} | {s['fdm']:.4f} | {s['cvm']:.4f} |")
    lines.append(f"| goal (1.5x the real test day) | | {GOAL['cdm']} | {GOAL['fdm']} | {GOAL['cvm']} |")
    for name, s in r.get("real_models_no_feet_on", {}).items():
        lines.append(f"| {name}, the real models' no_feet variant | {s['n']} | {s['cdm']:.4f} | "
                     f"{s['fdm']:.4f} | {s['cvm']:.4f} |")
    real = r["real_models_on"]["real test day"]
    lines += ["", "Models fitted on the surrogate's data scoring the real test day (2023-01-31):", "",
              "| models | CDM | FDM | CVM | their own held-out runs: CDM / FDM / CVM |",
              "| --- | ---: | ---: | ---: | --- |"]
    for name, s in r["surrogate_models_on_real_test"].items():
        own = r["surrogate_models_own_test"].get(name.replace(", no_feet variant", ""))
        if name.endswith("no_feet variant"):
            own = None
        own_text = " / ".join(f"{own[k]:.4f}" for k in ("cdm", "fdm", "cvm")) if own else "-"
        label = (name if name.startswith("committed") else
                 f"fitted on the {name.split(',')[0]} surrogate's data" + (
                     " (no_feet variant)" if name.endswith("no_feet variant") else ""))
        lines.append(f"| {label} | {s['cdm']:.4f} | {s['fdm']:.4f} | {s['cvm']:.4f} | {own_text} |")
    lines.append(f"| goal (1.5x the real models' {real['cdm']:.4f} / {real['fdm']:.4f} / "
                 f"{real['cvm']:.4f}) | {1.5 * real['cdm']:.4f} | {1.5 * real['fdm']:.4f} | "
                 f"{1.5 * real['cvm']:.4f} | |")
    st = r["statistics"]
    names = list(st)
    lines += ["", "## Footstep statistics (controller/calibration.py)", "",
              "| statistic | " + " | ".join(names) + " |", "| --- |" + " ---: |" * len(names)]

    def row(label, get, digits=3):
        cells = []
        for n in names:
            try:
                cells.append(_fmt(get(st[n]), digits))
            except (KeyError, TypeError):
                cells.append("-")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    row("step period (s)", lambda s: s["step_period_s"])
    for v in ("0.1", "0.3", "0.5", "0.8", "1"):
        row(f"steady gain at {v} m/s", lambda s, v=v: s["gain_by_speed"][v]["gain"])
    row("response: fitted tau (s)", lambda s: s["response"]["time_constant_s"], 2)
    row("response: fitted a_max (m/s^2)", lambda s: s["response"]["acceleration_limit"], 2)
    for k in range(3):
        row(f"response: fraction of the change at step {k}",
            lambda s, k=k: s["response"]["fraction_of_change_by_step"][k])
    fp = [("x_offset_m", "four feet's mean x offset from nominal, at 0 (m)"),
          ("feedforward_s", "four feet's mean x offset per m/s (s)"),
          ("stance_length_m", "stance length offset (front - rear)/2 (m)"),
          ("landing_x_offset_m", "landing pair's x offset, at 0 (m)"),
          ("landing_x_per_speed_s", "landing pair's x offset per m/s (s)"),
          ("raibert_gain_s", "landing x per m/s of velocity error (s)"),
          ("front_width_m", "front |y| at 0 (m)"), ("front_width_per_speed_s", "front |y| per m/s (s)"),
          ("rear_width_m", "rear |y| at 0 (m)"), ("rear_width_per_speed_s", "rear |y| per m/s (s)")]
    for key, label in fp:
        row(label, lambda s, key=key: s["foot_placement"][key], 4)
    for v in ("0.3", "0.6", "1"):
        row(f"sway: vy alternation at {v} m/s (m/s)", lambda s, v=v: s["sway"][v]["vy_alternation_mps"])
        row(f"sway: yaw-rate alternation at {v} m/s (rad/s)",
            lambda s, v=v: s["sway"][v]["yaw_rate_alternation_radps"])
        row(f"vx at touchdown, scatter at {v} m/s (m/s)",
            lambda s, v=v: s["sway"][v]["vx_touchdown_std_mps"])
    lines += ["", "## Figures", "",
              f"![step response]({rel(paths['step_response'])})", "",
              f"![foot placement]({rel(paths['foot_placement'])})", "",
              f"![gain and sway]({rel(paths['gain_sway'])})", ""]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
