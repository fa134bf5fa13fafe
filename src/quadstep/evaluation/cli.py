"""`quadstep simulate` and `quadstep evaluate` (contract: docs/cli.md), and `RunSweep`, the
sweep loop that `evaluate` and `quadstep benchmark` share."""

import functools
import os
import signal

from quadstep.cli_common import add_scenario_arguments, load_scenario_from_args
from quadstep.errors import Interrupted, UsageError
from quadstep.evaluation.result_stream import ResultStream, job_key, partial_path
from quadstep.files import (JsonOutput, Output, check_output_file, file_digest, folder_digest,
                            write_outputs, write_text_atomic)


def _add_run_arguments(parser):
    parser.add_argument("--planner", choices=("astar", "blind"), default="astar",
                        help="the A* planner or the blind baseline (default: astar)")
    parser.add_argument("--map", choices=("truth", "camera"), default="truth",
                        help="the planner's map: ground truth or the depth camera (default: truth)")
    parser.add_argument("--blind-speed", type=float, default=0.5, metavar="V",
                        help="the blind baseline's forward command in m/s (default: 0.5)")
    parser.add_argument("--models", default=None, metavar="DIR",
                        help="motion-model set for the planner (default: models/motion/surrogate)")


def _check_run_arguments(args):
    if not 0.0 < args.blind_speed <= 1.0:
        raise UsageError(f"--blind-speed must be in (0, 1] m/s, got {args.blind_speed}")
    if args.models is not None and not os.path.isdir(args.models):
        raise UsageError(f"--models {args.models}: no such model-set folder")


def _models_arg(args, variant: str = "full"):
    if args.planner != "astar":
        return None
    return load_models(args.models, variant)


def load_models(models_dir, variant: str = "full"):
    """The model set in `models_dir` (default: models/motion/surrogate), or a UsageError."""
    from quadstep.motion_models import MotionModelSet, default_model_set_dir
    path = models_dir or default_model_set_dir()
    try:
        return MotionModelSet.load(path, variant)
    except UsageError:
        raise
    except Exception as e:
        raise UsageError(f"--models {path}: cannot load a model set: {e}") from None


def _summary_line(result):
    mae = result["model_mae"]
    planning = result["planning_time_ms"]
    cost = result["cumulative_cost"]
    return (f"{result['scenario']} {result['planner']}"
            f"{' N=' + str(result['horizon']) if result['planner'] == 'astar' else ''}"
            f" seed {result['seed']}: {'SUCCESS' if result['success'] else 'FAILURE'} "
            f"({result['reason']}); {result['footsteps']} footsteps, {result['replans']} replans, "
            f"{result['sim_time_s']:.1f} s simulated in {result['wall_time_s']:.1f} s; planning "
            f"median {planning['median']:.2f} ms, max {planning['max']:.2f} ms; cumulative cost "
            f"{'-' if cost is None else f'{cost:.1f}'}; model MAE CDM {mae['cdm_m']:.4f} m, "
            f"FDM {mae['fdm_m']:.4f} m, CVM {mae['cvm_mps']:.4f} m/s")


def add_simulate_arguments(parser):
    add_scenario_arguments(parser)
    _add_run_arguments(parser)
    parser.add_argument("--horizon", type=int, default=None, metavar="N",
                        help="planning horizon in footsteps (default: the scenario's, 5)")
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="seed: start perturbation and noise (default: 0, none)")
    parser.add_argument("--meshcat", action="store_true",
                        help="visualise live in Meshcat (prints its local address)")
    parser.add_argument("--html", default=None, metavar="OUT.html",
                        help="write a self-contained Meshcat replay (default: none)")
    parser.add_argument("--json", default=None, metavar="OUT.json",
                        help="write the run's JSON (default: none)")


def run_simulate(args):
    for flag, path in (("--json", args.json), ("--html", args.html)):
        if path is not None:
            check_output_file(path, flag)
    scenario = load_scenario_from_args(args)
    _check_run_arguments(args)
    if args.seed < 0:
        raise UsageError(f"--seed must be non-negative, got {args.seed}")
    horizon = scenario.planner.horizon if args.horizon is None else args.horizon
    if horizon < 1:
        raise UsageError(f"--horizon must be at least 1, got {horizon}")
    models = _models_arg(args, scenario.planner.model_variant)
    meshcat = None
    if args.meshcat or args.html:
        from quadstep.cli_common import StartMeshcatFor
        meshcat = StartMeshcatFor(live=args.meshcat)
    from quadstep.cli_common import SimulationProgress
    from quadstep.evaluation.runs import RunTraversal
    with SimulationProgress(scenario.time_limit) as progress:
        outcome = RunTraversal(scenario, args.scenario, planner=args.planner, horizon=horizon,
                               map_source=args.map, models=models,
                               blind_speed=args.blind_speed, seed=args.seed, meshcat=meshcat,
                               keep_plans=bool(args.html), progress=progress.update_to)
    print(_summary_line(outcome.result))
    visualizer = outcome.traversal.world.visualizer
    outputs = []
    if args.json:
        outputs.append(JsonOutput("--json", args.json, outcome.result))
    if args.html:
        from quadstep.evaluation.replay import AddReplayOverlays
        AddReplayOverlays(meshcat, visualizer, outcome)
        outputs.append(Output("--html", args.html,
                              lambda path: write_text_atomic(path, meshcat.StaticHtml())))
    elif visualizer is not None:
        visualizer.PublishRecording()
    write_outputs(outputs)
    if args.html:
        print(f"wrote {args.html}")
    return 0 if outcome.result["success"] else 1


def add_evaluate_arguments(parser):
    parser.add_argument("--scenario-file", default=None, metavar="F",
                        help="scenario YAML file (default: the packaged scenarios/paper.yaml)")
    parser.add_argument("--scenario", nargs="+", default=["scenario_1", "scenario_2", "scenario_3"],
                        metavar="NAME", help="scenarios (default: scenario_1 scenario_2 scenario_3)")
    parser.add_argument("--horizons", nargs="+", type=int, default=[3, 5, 7], metavar="N",
                        help="planning horizons (default: 3 5 7)")
    parser.add_argument("--attempts", type=int, default=3, metavar="K",
                        help="attempts per scenario and horizon; attempt k uses seed k (default: 3)")
    _add_run_arguments(parser)
    from quadstep.evaluation.cluster import add_cluster_arguments
    add_cluster_arguments(parser)
    parser.add_argument("--json", default=None, metavar="OUT.json",
                        help="write runs and summary; finished runs stream to "
                             "OUT.partial.jsonl, and a rerun resumes from it (default: none)")


def _evaluate_one(job, scenario_text, model_files):
    """A worker's task: one scenario's text, the settings, the model set's files and the
    seed in, the run's record out."""
    from quadstep.scenario import LoadScenarioFromString
    _, name, planner, horizon, map_source, _, blind_speed, seed = job
    return run_record(LoadScenarioFromString(scenario_text, name), name, planner, horizon,
                      map_source, model_files, blind_speed, seed)


def ModelSetFiles(models_dir) -> dict:
    """A model set as plain values, for a task: the folder's digest and its files' text
    (`models_dir` None: the default model set)."""
    from quadstep.files import folder_digest
    from quadstep.motion_models import default_model_set_dir
    folder = models_dir or default_model_set_dir()
    files = {}
    for name in sorted(os.listdir(folder)):
        path = os.path.join(folder, name)
        if not name.startswith(".") and os.path.isfile(path):
            with open(path) as f:
                files[name] = f.read()
    return {"digest": folder_digest(folder), "files": files}


@functools.lru_cache(maxsize=8)
def _model_set(digest, files, variant):
    import tempfile

    from quadstep.motion_models import MotionModelSet
    with tempfile.TemporaryDirectory(prefix="quadstep-models-") as folder:
        for name, text in files:
            with open(os.path.join(folder, name), "w") as f:
                f.write(text)
        return MotionModelSet.load(folder, variant)


def LoadModelSetFiles(model_files: dict, variant: str = "full"):
    """The MotionModelSet of `ModelSetFiles`' value (loaded once per process and variant)."""
    return _model_set(model_files["digest"], tuple(sorted(model_files["files"].items())),
                      variant)


def run_record(scenario, name, planner, horizon, map_source, model_files, blind_speed, seed):
    """One traversal's run record (`simulate --json`), for a worker process: a run that
    raises is recorded as failed, with the error as its reason.

    Args:
        model_files: the planner's model set (`ModelSetFiles`; the A* planner only).
    """
    from quadstep.evaluation.runs import RunTraversal
    models = None
    if planner == "astar":
        models = LoadModelSetFiles(model_files, scenario.planner.model_variant)
    try:
        return RunTraversal(scenario, name, planner=planner, horizon=horizon, map_source=map_source,
                            models=models, blind_speed=blind_speed, seed=seed).result
    except Exception as e:  # a run that crashes is a failed run, never a lost sweep
        return failed_record(name, planner, horizon, map_source, seed,
                             f"error: {type(e).__name__}: {e}")


def failed_record(name, planner, horizon, map_source, seed, reason) -> dict:
    """The record of a run that ended without a result: it raised ("error: ..."), or its
    worker died running it ("crashed: ...")."""
    from quadstep.evaluation.metrics import expansion_stats, planning_time_stats
    return {"scenario": name, "planner": planner, "horizon": horizon, "seed": seed,
            "map": map_source, "success": False, "reached_goal": False, "fell": False,
            "unsafe_footholds": 0, "footsteps": 0, "replans": 0, "sim_time_s": 0.0,
            "wall_time_s": 0.0, "planning_time_ms": planning_time_stats([]),
            "expansions": expansion_stats([]), "plan_statuses": {},
            "cumulative_cost": None,
            "model_mae": {"cdm_m": float("nan"), "fdm_m": float("nan"), "cvm_mps": float("nan")},
            "reason": reason}


def RunSweep(function, jobs, cluster=None, stream: ResultStream = None, inputs=None,
             crashed=None):
    """Yields a record for every job, in order, each computed by one task on a Dask cluster
    (evaluation/cluster.py), with a progress bar over completed runs.

    Args:
        function: a module-level function; job j's task is function(j, *inputs(j)).
        jobs: the jobs (tuples of plain values): each one's identity in the stream.
        cluster: where the tasks run (a ClusterOptions; default: the embedded cluster).
        stream: where each finished record goes as soon as it is finished; the jobs that
            it already holds (an interrupted earlier run) are not run again, except the
            crashed ones.
        inputs: the further plain values that a job's task needs (default: none).
        crashed: crashed(job, reason) is the record of a task that never finished (its
            worker died too often running it).

    Raises:
        Interrupted: on Ctrl-C or SIGTERM, after the embedded cluster's workers are ended;
            its note says where the finished runs are kept.
    """
    from tqdm import tqdm

    from quadstep.evaluation.cluster import (ClusterOptions, Crashed, RunTasks, SweepClient,
                                             is_crashed)

    keys = [job_key(job) for job in jobs]
    results = {}
    if stream is not None:
        done = {key: record for key, record in stream.read().items() if not is_crashed(record)}
        results = {i: done[key] for i, key in enumerate(keys) if key in done}
        if results:
            print(f"resuming from {stream.path}: {len(results)} of {len(jobs)} runs already "
                  f"done, {len(jobs) - len(results)} to run", flush=True)
    todo = [(i, (job,) + tuple(inputs(job) if inputs else ()))
            for i, job in enumerate(jobs) if i not in results]
    next_index = 0
    try:
        if todo:
            with SweepClient(cluster or ClusterOptions(), len(todo)) as client, \
                    tqdm(total=len(jobs), initial=len(results), desc="runs", unit="run") as bar:
                if stream is not None:
                    stream.open()   # only once the cluster answers: nothing written before
                for index, record in RunTasks(client, function, todo):
                    if isinstance(record, Crashed):
                        record = crashed(jobs[index], record.reason)
                    if stream is not None:
                        stream.add(keys[index], record)
                    results[index] = record
                    bar.update()
                    while next_index in results:
                        yield results[next_index]
                        next_index += 1
    except KeyboardInterrupt as e:
        note = None if stream is None else (
            f"{len(stream)} finished run{'' if len(stream) == 1 else 's'} kept in "
            f"{stream.path}; rerun the same command to resume")
        raise Interrupted(getattr(e, "signum", signal.SIGINT), note) from None
    finally:
        if stream is not None:
            stream.close()
    while next_index < len(jobs):
        yield results[next_index]
        next_index += 1


def SweepStream(json_path, command: str, context: dict):
    """The ResultStream of a sweep whose output is `json_path` (None: no stream), after
    checking that it can be written (exit 2 before any run)."""
    if json_path is None:
        return None
    path = partial_path(json_path)
    check_output_file(path, f"--json {json_path}: its partial results")
    return ResultStream(path, command, context)


def WriteSweepJson(stream, json_path, document, keys) -> None:
    """Writes a sweep's `--json` atomically (or says where the runs can still be found),
    then removes its stream."""
    write_outputs([JsonOutput("--json", json_path, document,
                              note=f"every run is also in {stream.path}")])
    if not stream.finish(keys):
        print(f"note: {stream.path} also holds runs of other sweeps; kept")


def run_evaluate(args):
    from quadstep.evaluation.cluster import cluster_options
    from quadstep.evaluation.metrics import summarise_runs
    from quadstep.motion_models import default_model_set_dir
    from quadstep.scenario import DumpScenario, LoadScenario, default_scenario_file
    if args.json is not None:
        check_output_file(args.json, "--json")
    _check_run_arguments(args)
    scenarios = {}
    for name in args.scenario:
        # Fail early, with the file and scenario named.
        scenarios[name] = LoadScenario(args.scenario_file, name)
    if args.attempts < 1:
        raise UsageError(f"--attempts must be at least 1, got {args.attempts}")
    if any(h < 1 for h in args.horizons):
        raise UsageError(f"--horizons must be at least 1, got {args.horizons}")
    cluster = cluster_options(args)
    if args.planner == "astar":
        for variant in sorted({s.planner.model_variant for s in scenarios.values()}):
            _models_arg(args, variant)  # fail early on a bad model set
    horizons = args.horizons if args.planner == "astar" else [0]
    jobs = [(args.scenario_file, name, args.planner, horizon, args.map, args.models,
             args.blind_speed, seed)
            for name in args.scenario for horizon in horizons for seed in range(args.attempts)]
    # A task gets its scenario as text and the model set as its files' contents, so that
    # it runs the same on any worker.
    texts = {name: DumpScenario(scenario, name) for name, scenario in scenarios.items()}
    model_files = ModelSetFiles(args.models) if args.planner == "astar" else None
    # Besides the jobs, the records depend on the scenario file's and the model set's
    # contents (the blind baseline's records score the default model set too).
    models_dir = args.models or default_model_set_dir()
    stream = SweepStream(args.json, "evaluate", {
        "scenario file": file_digest(args.scenario_file or default_scenario_file()),
        "model set": folder_digest(models_dir) if os.path.isdir(models_dir) else None})
    runs = list(RunSweep(_evaluate_one, jobs, cluster, stream,
                         inputs=lambda job: (texts[job[1]], model_files),
                         crashed=_crashed_evaluate_record))
    summary = summarise_runs(runs)
    print(format_summary_table(summary))
    if args.json:
        WriteSweepJson(stream, args.json, {"runs": runs, "summary": summary},
                       [job_key(job) for job in jobs])
    return 0


def _crashed_evaluate_record(job, reason):
    _, name, planner, horizon, map_source, _, _, seed = job
    return failed_record(name, planner, horizon, map_source, seed, reason)


def format_summary_table(summary) -> str:
    lines = ["| scenario | planner | N | attempts | success | planning median (ms) | "
             "cumulative cost | MAE CDM (m) | MAE FDM (m) | MAE CVM (m/s) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for row in summary:
        mae = row["model_mae"]
        cost = row["cumulative_cost_mean"]
        lines.append(
            f"| {row['scenario']} | {row['planner']} | {row['horizon'] or '-'} | {row['attempts']} | "
            f"{100 * row['success_rate']:.0f} % | {row['planning_time_ms_median']:.3f} | "
            f"{'-' if cost is None else f'{cost:.1f}'} | {mae['cdm_m']:.4f} | "
            f"{mae['fdm_m']:.4f} | {mae['cvm_mps']:.4f} |")
    return "\n".join(lines)
