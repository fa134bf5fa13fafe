"""`quadstep benchmark`: planners and maps on a suite of random terrains (docs/benchmark.md).

The terrains come from a distribution file (evaluation/terrain_suite.py). Every terrain x
map x planner is one run of `quadstep simulate` at seed 0, one task on a Dask cluster
(evaluation/cluster.py): a worker gets the terrain's scenario text, the settings, the model
set's files and the seed, and returns the run's record, so the scenario that ran is exactly the one that `--dump` writes. Then the runs are
counted (success by planner and map, by widest gap and by highest step) and each failed run
is put in one class of the failure taxonomy (`ClassifyFailure`).
"""

import io
import math
import os
import re
import typing

import numpy as np

from quadstep.errors import UsageError
from quadstep.files import (check_output_file, check_output_folder, write_bytes_atomic,
                            write_text_atomic)

# The failure taxonomy: key -> label, in the order the tests are made (ClassifyFailure).
FAILURES = {
    "error": "error",
    "fell": "fell",
    "unsafe_foothold": "unsafe foothold",
    "no_safe_step": "no safe step",
    "dead_end": "dead end / no progress",
    "time_limit": "time limit",
}
# A run that timed out having come less than this much nearer the goal over its last window
# (the run record's `last_window`, 10 s) made no progress (m).
NO_PROGRESS_M = 0.15
# Bin widths of the success-by-feature tables and figures (m).
GAP_BIN_M = 0.03
STEP_BIN_M = 0.01
TAG = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def add_arguments(parser):
    parser.add_argument("--distribution", default=None, metavar="FILE",
                        help="terrain distribution YAML (default: the packaged "
                             "scenarios/random_terrain.yaml)")
    parser.add_argument("--terrains", type=int, default=24, metavar="N",
                        help="number of terrains (default: 24)")
    parser.add_argument("--first-seed", type=int, default=0, metavar="S",
                        help="the terrains' seeds are S, S + 1, ... (default: 0)")
    parser.add_argument("--maps", nargs="+", choices=("truth", "camera"),
                        default=["truth", "camera"], help="the A* planner's maps "
                        "(default: truth camera; the blind baseline has none)")
    parser.add_argument("--planner", nargs="+", choices=("astar", "blind"),
                        default=["astar", "blind"], help="planners (default: astar blind)")
    parser.add_argument("--horizon", type=int, default=None, metavar="N",
                        help="planning horizon in footsteps (default: the scenarios', 5)")
    parser.add_argument("--blind-speed", type=float, default=0.5, metavar="V",
                        help="the blind baseline's forward command in m/s (default: 0.5)")
    parser.add_argument("--models", default=None, metavar="DIR",
                        help="motion-model set for the planner (default: models/motion/surrogate)")
    from quadstep.evaluation.cluster import add_cluster_arguments
    add_cluster_arguments(parser)
    parser.add_argument("--json", default=None, metavar="OUT.json",
                        help="write every run, the terrains and the summary")
    parser.add_argument("--markdown", default=None, metavar="OUT.md",
                        help="write the tables as markdown")
    parser.add_argument("--figures", default=None, metavar="DIR",
                        help="write the figures (PNG) into this folder")
    parser.add_argument("--dump", default=None, metavar="DIR",
                        help="write each terrain as a scenario file DIR/<name>.yaml")
    parser.add_argument("--tag", default=None, metavar="NAME",
                        help="the suite's name: the terrains are <NAME>_<seed> "
                             "(default: the distribution file's name)")


def ClassifyFailure(run: dict) -> typing.Optional[str]:
    """The failure taxonomy's key (FAILURES) of a run record, or None for a success.

    In this order: a run that raised, or whose worker died running it, is an "error"; one that fell "fell"; one with any
    unsafe foothold (reached or not) an "unsafe_foothold". What is left was stopped by the
    planner's progress check or ran out of time. If the planner stopped it, or over its last
    window (10 s) it came less than NO_PROGRESS_M nearer the goal, it made no progress: "no_safe_step" when most of that window's replans found no safe first
    footstep, else "dead_end". A run that was still getting nearer is a "time_limit".
    """
    if run["success"]:
        return None
    if str(run.get("reason", "")).startswith(("error", "crashed")):
        return "error"
    if run["fell"]:
        return "fell"
    if run["unsafe_footholds"] > 0:
        return "unsafe_foothold"
    window = run.get("last_window")
    stopped = str(run.get("reason", "")).startswith("no progress")
    if window is not None and (stopped or window["progress_m"] < NO_PROGRESS_M):
        statuses = window.get("plan_statuses", {})
        replans = sum(statuses.values())
        if replans and 2 * statuses.get("no_safe_step", 0) > replans:
            return "no_safe_step"
        return "dead_end"
    return "time_limit"


def _benchmark_one(job, model_files):
    """A worker's task: a terrain's scenario text, the settings, the model set's files and
    the seed in, the run's record out."""
    from quadstep.evaluation.cli import run_record
    from quadstep.scenario import LoadScenarioFromString
    name, scenario_text, planner, horizon, map_source, _, blind_speed, seed = job
    scenario = LoadScenarioFromString(scenario_text, name)
    return run_record(scenario, name, planner, horizon or scenario.planner.horizon, map_source,
                      model_files, blind_speed, seed)


def _crashed_record(job, reason):
    from quadstep.evaluation.cli import failed_record
    from quadstep.scenario import LoadScenarioFromString
    name, scenario_text, planner, horizon, map_source, _, _, seed = job
    horizon = horizon or LoadScenarioFromString(scenario_text, name).planner.horizon
    return failed_record(name, planner, horizon, map_source, seed, reason)


def _check_arguments(args):
    from quadstep.evaluation.cli import _check_run_arguments
    if args.terrains < 1:
        raise UsageError(f"--terrains must be at least 1, got {args.terrains}")
    if args.first_seed < 0:
        raise UsageError(f"--first-seed must be non-negative, got {args.first_seed}")
    if args.horizon is not None and args.horizon < 1:
        raise UsageError(f"--horizon must be at least 1, got {args.horizon}")
    _check_run_arguments(args)  # --blind-speed, --models
    if args.tag is not None and not TAG.match(args.tag):
        raise UsageError(f"--tag must be letters, digits, '_', '-' or '.', got '{args.tag}'")
    for flag, path in (("--json", args.json), ("--markdown", args.markdown)):
        if path is not None:
            check_output_file(path, flag)
    for flag, folder in (("--figures", args.figures), ("--dump", args.dump)):
        if folder is not None:
            check_output_folder(folder, flag)


def run(args):
    from quadstep.evaluation.cli import ModelSetFiles, RunSweep, SweepStream, WriteSweepJson
    from quadstep.evaluation.cluster import cluster_options
    from quadstep.evaluation.result_stream import job_key
    from quadstep.files import folder_digest
    from quadstep.motion_models import default_model_set_dir
    from quadstep.evaluation.terrain_suite import (LoadTerrainDistribution, TerrainSuite,
                                                   default_distribution_file)
    from quadstep.scenario import DumpScenario
    distribution_file = args.distribution or default_distribution_file()
    distribution = LoadTerrainDistribution(distribution_file)
    # The packaged file is named as the repository names it, wherever the checkout is.
    shown_file = args.distribution or os.path.join("scenarios", "random_terrain.yaml")
    _check_arguments(args)
    cluster = cluster_options(args)
    tag = args.tag or re.sub(r"[^A-Za-z0-9_.-]", "_",
                             os.path.splitext(os.path.basename(distribution_file))[0])
    planners = list(dict.fromkeys(args.planner))
    maps = list(dict.fromkeys(args.maps))
    seeds = list(range(args.first_seed, args.first_seed + args.terrains))
    terrains = TerrainSuite(distribution, seeds, tag,
                            distribution_folder=os.path.dirname(os.path.abspath(distribution_file)))
    if "astar" in planners:
        from quadstep.evaluation.cli import load_models
        for variant in sorted({t.scenario.planner.model_variant for t in terrains}):
            load_models(args.models, variant)  # fail early on a bad model set
    command = _command_line(args, planners, maps)
    texts = {}
    for terrain in terrains:
        texts[terrain.name] = DumpScenario(terrain.scenario, terrain.name, _dump_comment(
            terrain, shown_file))
        if args.dump:
            write_text_atomic(os.path.join(args.dump, f"{terrain.name}.yaml"), texts[terrain.name])
    jobs, seed_of = [], {}
    for terrain in terrains:
        seed_of[terrain.name] = terrain.seed
        for planner in planners:
            for map_source in (maps if planner == "astar" else ["truth"]):
                jobs.append((terrain.name, texts[terrain.name], planner, args.horizon,
                             map_source, args.models, args.blind_speed, 0))
    # The jobs hold the terrains' scenarios; the records also depend on the model set.
    models_dir = args.models or default_model_set_dir()
    stream = SweepStream(args.json, "benchmark", {
        "model set": folder_digest(models_dir) if os.path.isdir(models_dir) else None})
    runs = []
    model_files = ModelSetFiles(args.models) if "astar" in planners else None
    for record in RunSweep(_benchmark_one, jobs, cluster, stream, inputs=lambda job: (model_files,),
                           crashed=_crashed_record):
        failure = ClassifyFailure(record)
        record.update(terrain_seed=seed_of[record["scenario"]],
                      failure=None if failure is None else FAILURES[failure])
        runs.append(record)
    summary = Summarise(runs, [t.summary() for t in terrains])
    header = {"tag": tag, "command": command,
              "distribution": {"file": shown_file,
                               "description": distribution.description},
              "seeds": seeds, "planners": planners, "maps": maps,
              "horizon": args.horizon, "blind_speed_mps": args.blind_speed}
    markdown = FormatMarkdown(header, summary, runs)
    print(markdown)
    if args.json:
        WriteSweepJson(stream, args.json, {**header, "failure_taxonomy": list(FAILURES.values()),
                                           "terrains": [t.summary() for t in terrains],
                                           "runs": runs, "summary": summary},
                       [job_key(job) for job in jobs])
    if args.markdown:
        write_text_atomic(args.markdown, markdown + "\n")
    if args.figures:
        WriteFigures(summary, args.figures, title=f"{tag}: {len(seeds)} terrains")
    return 0


def _command_line(args, planners, maps) -> str:
    parts = ["quadstep benchmark"]
    if args.distribution:
        parts.append(f"--distribution {args.distribution}")
    parts += [f"--terrains {args.terrains}", f"--first-seed {args.first_seed}",
              f"--planner {' '.join(planners)}"]
    if "astar" in planners:
        parts.append(f"--maps {' '.join(maps)}")
        if args.horizon is not None:
            parts.append(f"--horizon {args.horizon}")
        if args.models:
            parts.append(f"--models {args.models}")
    if "blind" in planners:
        parts.append(f"--blind-speed {args.blind_speed:g}")
    if args.tag:
        parts.append(f"--tag {args.tag}")
    return " ".join(parts)


def _dump_comment(terrain, distribution_file) -> str:
    return (f"Terrain seed {terrain.seed} of {distribution_file} (quadstep benchmark).\n"
            f"Replay: quadstep simulate --scenario-file {terrain.name}.yaml "
            f"--scenario {terrain.name} [--map camera | --planner blind]")


def _group_label(planner: str, map_source: str, horizon) -> str:
    if planner == "blind":
        return "blind"
    return f"A* N={horizon}, {map_source} map"


def _bin_of(value, width) -> typing.Optional[typing.Tuple[float, float]]:
    if value is None:
        return None
    low = math.floor(round(value / width, 9)) * width
    return (round(low, 6), round(low + width, 6))


FEATURE_KINDS = ("gap", "platform", "stairs")


def Summarise(runs: typing.List[dict], terrains: typing.List[dict]) -> dict:
    """Success by planner and map, with the failure taxonomy and the failed seeds; success
    by the terrain's widest gap and highest step (bins of GAP_BIN_M, STEP_BIN_M); and on the
    terrains with and without each feature kind."""
    by_name = {t["name"]: t for t in terrains}
    groups = {}
    for r in runs:
        groups.setdefault((r["planner"], r["map"], r["horizon"]), []).append(r)
    rows, gap_rows, step_rows, kind_rows = [], [], [], []
    for (planner, map_source, horizon), group in groups.items():
        label = _group_label(planner, map_source, horizon)
        failures = {name: 0 for name in FAILURES.values()}
        for r in group:
            if r["failure"] is not None:
                failures[r["failure"]] += 1
        successes = sum(r["success"] for r in group)
        rows.append({"label": label, "planner": planner, "map": map_source, "horizon": horizon,
                     "runs": len(group), "successes": successes,
                     "success_rate": successes / len(group), "failures": failures,
                     "failed_seeds": [r["terrain_seed"] for r in group if not r["success"]]})
        for key, width, out in (("widest_gap_m", GAP_BIN_M, gap_rows),
                                ("highest_step_m", STEP_BIN_M, step_rows)):
            bins = {}
            for r in group:
                b = _bin_of(by_name[r["scenario"]][key], width)
                if b is not None:
                    bins.setdefault(b, []).append(r["success"])
            for b in sorted(bins):
                out.append({"label": label, "planner": planner, "map": map_source,
                            "bin_m": list(b), "terrains": len(bins[b]),
                            "successes": int(sum(bins[b]))})
        for kind in FEATURE_KINDS:
            has = [kind in {f["kind"] for f in by_name[r["scenario"]]["features"]} for r in group]
            row = {"label": label, "planner": planner, "map": map_source, "kind": kind}
            for key, wanted in (("with", True), ("without", False)):
                chosen = [r["success"] for r, h in zip(group, has) if h == wanted]
                row[key] = {"terrains": len(chosen), "successes": int(sum(chosen))}
            kind_rows.append(row)
    return {"by_planner_map": rows, "by_widest_gap": gap_rows, "by_highest_step": step_rows,
            "by_feature_kind": kind_rows}


def _seed_list(seeds) -> str:
    """Seeds as ranges: 0-3, 7, 9-10."""
    seeds = sorted(seeds)
    parts, i = [], 0
    while i < len(seeds):
        j = i
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        parts.append(str(seeds[i]) if i == j else f"{seeds[i]}-{seeds[j]}")
        i = j + 1
    return ", ".join(parts) or "-"


def _binned_table(rows, title, unit_scale=100.0, unit="cm") -> typing.List[str]:
    labels = list(dict.fromkeys(r["label"] for r in rows))
    bins = sorted({tuple(r["bin_m"]) for r in rows})
    if not bins:
        return []
    cell = {(r["label"], tuple(r["bin_m"])): r for r in rows}
    lines = ["", title, "", f"| {unit} | " + " | ".join(labels) + " |",
             "| --- |" + " --- |" * len(labels)]
    for b in bins:
        entries = []
        for label in labels:
            r = cell.get((label, b))
            entries.append("-" if r is None else f"{r['successes']}/{r['terrains']}")
        lines.append(f"| {unit_scale * b[0]:g}-{unit_scale * b[1]:g} | " + " | ".join(entries)
                     + " |")
    return lines


def _kind_table(rows) -> typing.List[str]:
    """Success on the terrains with and without each feature kind, per planner and map."""
    labels = list(dict.fromkeys(r["label"] for r in rows))
    if not labels:
        return []
    cell = {(r["label"], r["kind"]): r for r in rows}
    lines = ["", "Success on the terrains with / without each kind of feature:", "",
             "| feature | " + " | ".join(labels) + " |", "| --- |" + " --- |" * len(labels)]
    for kind in FEATURE_KINDS:
        entries = [" / ".join(f"{r[k]['successes']}/{r[k]['terrains']}" for k in ("with", "without"))
                   for r in (cell[label, kind] for label in labels)]
        lines.append(f"| {kind} | " + " | ".join(entries) + " |")
    return lines


def FormatMarkdown(header: dict, summary: dict, runs: typing.List[dict]) -> str:
    seeds = header["seeds"]
    lines = [f"# Random-terrain benchmark: {header['tag']}", "",
             f"`{header['command']}`: {len(seeds)} terrain{'s' if len(seeds) > 1 else ''} of "
             f"`{header['distribution']['file']}`"
             f" ({header['distribution']['description'] or 'no description'}), terrain seeds "
             f"{_seed_list(seeds)}, one run each at seed 0.", "",
             "| planner | success | " + " | ".join(FAILURES.values()) + " | failed seeds |",
             "| --- | --- |" + " --- |" * len(FAILURES) + " --- |"]
    for row in summary["by_planner_map"]:
        counts = " | ".join(str(row["failures"][name]) for name in FAILURES.values())
        lines.append(f"| {row['label']} | {row['successes']}/{row['runs']} "
                     f"({100 * row['success_rate']:.0f} %) | {counts} | "
                     f"{_seed_list(row['failed_seeds'])} |")
    lines += _binned_table(summary["by_widest_gap"],
                           "Success by the terrain's widest gap (terrains with a gap):")
    lines += _binned_table(summary["by_highest_step"],
                           "Success by the terrain's highest step, a platform's height or a "
                           "stair's riser (terrains with one):")
    lines += _kind_table(summary.get("by_feature_kind", []))
    failed = [r for r in runs if not r["success"]]
    if failed:
        lines += ["", "Failed runs:", ""]
        lines += [_failed_line(r) for r in failed]
    return "\n".join(lines)


def _failed_line(run: dict) -> str:
    where = (f"; the CoM ended at x = {run['final_com_W'][0]:.2f} m"
             if "final_com_W" in run else "")
    return (f"- {run['scenario']} ({_group_label(run['planner'], run['map'], run['horizon'])}): "
            f"**{run['failure']}**: {run['reason']}{where}")


def _save_figure(figure, path):
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=120)
    write_bytes_atomic(path, buffer.getvalue())


def WriteFigures(summary: dict, folder: str, title: str = "") -> typing.List[str]:
    """success_vs_gap_width.png, success_vs_step_height.png and failure_taxonomy.png in
    `folder`; returns their paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    paths = []
    for key, name, xlabel in (
            ("by_widest_gap", "success_vs_gap_width.png", "widest gap of the terrain (cm)"),
            ("by_highest_step", "success_vs_step_height.png",
             "highest step of the terrain (cm)")):
        figure, axes = plt.subplots(figsize=(6, 4))
        rows = summary[key]
        for label in dict.fromkeys(r["label"] for r in rows):
            mine = [r for r in rows if r["label"] == label]
            x = [50 * (r["bin_m"][0] + r["bin_m"][1]) for r in mine]
            y = [100 * r["successes"] / r["terrains"] for r in mine]
            axes.plot(x, y, marker="o", label=label)
            for xi, yi, r in zip(x, y, mine):
                axes.annotate(f"{r['successes']}/{r['terrains']}", (xi, yi), fontsize=7,
                              textcoords="offset points", xytext=(3, 4))
        axes.set(xlabel=xlabel + ", binned", ylabel="success (%)", ylim=(-5, 105), title=title)
        if rows:
            axes.legend(fontsize=8)
        axes.grid(alpha=0.3)
        figure.tight_layout()
        paths.append(os.path.join(folder, name))
        _save_figure(figure, paths[-1])
        plt.close(figure)
    figure, axes = plt.subplots(figsize=(7, 4))
    rows = summary["by_planner_map"]
    names = list(FAILURES.values())
    width = 0.8 / max(1, len(rows))
    for i, row in enumerate(rows):
        x = np.arange(len(names)) + (i - (len(rows) - 1) / 2) * width
        axes.bar(x, [row["failures"][n] for n in names], width,
                 label=f"{row['label']} ({row['runs'] - row['successes']} of {row['runs']} failed)")
    axes.set_xticks(np.arange(len(names)), names, rotation=20, fontsize=8)
    axes.set(ylabel="failed runs", title=f"failure taxonomy: {title}")
    axes.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    axes.legend(fontsize=8)
    figure.tight_layout()
    paths.append(os.path.join(folder, "failure_taxonomy.png"))
    _save_figure(figure, paths[-1])
    plt.close(figure)
    return paths
