"""`quadstep simulate` and `quadstep evaluate` (contract: docs/cli.md)."""

import os

from quadstep.cli_common import add_scenario_arguments, load_scenario_from_args
from quadstep.files import check_writable, write_json_atomic
from quadstep.errors import UsageError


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
                        help="write a self-contained Meshcat replay")
    parser.add_argument("--json", default=None, metavar="OUT.json", help="write the run's JSON")


def run_simulate(args):
    scenario = load_scenario_from_args(args)
    _check_run_arguments(args)
    if args.seed < 0:
        raise UsageError(f"--seed must be non-negative, got {args.seed}")
    horizon = scenario.planner.horizon if args.horizon is None else args.horizon
    if horizon < 1:
        raise UsageError(f"--horizon must be at least 1, got {horizon}")
    for path in (args.html, args.json):
        if path:
            check_writable(path)
    meshcat = None
    if args.meshcat or args.html:
        from pydrake.geometry import StartMeshcat
        meshcat = StartMeshcat()
    from quadstep.evaluation.runs import RunTraversal
    outcome = RunTraversal(scenario, args.scenario, planner=args.planner, horizon=horizon,
                           map_source=args.map,
                           models=_models_arg(args, scenario.planner.model_variant),
                           blind_speed=args.blind_speed, seed=args.seed, meshcat=meshcat,
                           keep_plans=bool(args.html))
    print(_summary_line(outcome.result))
    if args.json:
        write_json_atomic(args.json, outcome.result)
    visualizer = outcome.traversal.world.visualizer
    if args.html:
        from quadstep.evaluation.replay import WriteReplay
        WriteReplay(meshcat, visualizer, outcome, args.html)
        print(f"wrote {args.html}")
    elif visualizer is not None:
        visualizer.PublishRecording()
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
    parser.add_argument("--workers", type=int, default=None, metavar="K",
                        help="parallel simulations (default: the machine's cores)")
    parser.add_argument("--json", default=None, metavar="OUT.json", help="write runs and summary")


def _evaluate_one(job):
    from quadstep.scenario import LoadScenario
    scenario_file, name, planner, horizon, map_source, models_dir, blind_speed, seed = job
    return run_record(LoadScenario(scenario_file, name), name, planner, horizon, map_source,
                      models_dir, blind_speed, seed)


def run_record(scenario, name, planner, horizon, map_source, models_dir, blind_speed, seed):
    """One traversal's run record (`simulate --json`), for a worker process: a run that
    raises is recorded as failed, with the error as its reason."""
    from quadstep.evaluation.runs import RunTraversal
    models = None
    if planner == "astar":
        from quadstep.motion_models import MotionModelSet, default_model_set_dir
        models = MotionModelSet.load(models_dir or default_model_set_dir(),
                                     scenario.planner.model_variant)
    try:
        return RunTraversal(scenario, name, planner=planner, horizon=horizon, map_source=map_source,
                            models=models, blind_speed=blind_speed, seed=seed).result
    except Exception as e:  # a run that crashes is a failed run, never a lost sweep
        return {"scenario": name, "planner": planner, "horizon": horizon, "seed": seed,
                "map": map_source, "success": False, "reached_goal": False, "fell": False,
                "unsafe_footholds": 0, "footsteps": 0, "replans": 0, "sim_time_s": 0.0,
                "wall_time_s": 0.0, "planning_time_ms": {"median": 0.0, "p95": 0.0, "max": 0.0},
                "cumulative_cost": None,
                "model_mae": {"cdm_m": float("nan"), "fdm_m": float("nan"),
                              "cvm_mps": float("nan")},
                "reason": f"error: {type(e).__name__}: {e}"}


def RunSweep(function, jobs, workers=None):
    """Yields function(job) for every job, in order, computed on a pool of `workers`
    processes (default: one per core; spawned, so no Drake state is shared), with a
    progress bar over completed runs."""
    import multiprocessing

    from tqdm import tqdm

    workers = min(workers or os.cpu_count() or 1, len(jobs))
    with multiprocessing.get_context("spawn").Pool(processes=workers) as pool:
        yield from tqdm(pool.imap(function, jobs), total=len(jobs), desc="runs", unit="run")


def run_evaluate(args):
    from quadstep.evaluation.metrics import summarise_runs
    from quadstep.scenario import LoadScenario
    _check_run_arguments(args)
    variants = set()
    for name in args.scenario:
        # Fail early, with the file and scenario named.
        variants.add(LoadScenario(args.scenario_file, name).planner.model_variant)
    if args.attempts < 1:
        raise UsageError(f"--attempts must be at least 1, got {args.attempts}")
    if any(h < 1 for h in args.horizons):
        raise UsageError(f"--horizons must be at least 1, got {args.horizons}")
    if args.json:
        check_writable(args.json)
    if args.planner == "astar":
        for variant in sorted(variants):
            _models_arg(args, variant)  # fail early on a bad model set
    horizons = args.horizons if args.planner == "astar" else [0]
    jobs = [(args.scenario_file, name, args.planner, horizon, args.map, args.models,
             args.blind_speed, seed)
            for name in args.scenario for horizon in horizons for seed in range(args.attempts)]
    runs = list(RunSweep(_evaluate_one, jobs, args.workers))
    summary = summarise_runs(runs)
    print(format_summary_table(summary))
    if args.json:
        write_json_atomic(args.json, {"runs": runs, "summary": summary})
    return 0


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
