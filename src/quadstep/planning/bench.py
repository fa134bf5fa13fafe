"""`quadstep bench planner`: the planner alone, timed on problems from the paper's scenarios.

A problem is a touchdown state on a straight approach to a scenario's goal (CoM every
`--step` metres from the start to the goal, at each of `--speeds` in steady state, the
feet at the real Aliengo's mean stance, staggered by a quarter stride as at a trot
touchdown, the diagonals alternating) with the ground-truth foot costmap of the map
window that the robot would have there (quadstep.perception: truth_elevation_grid then
build_costmap, the scenario's map and costmap configs). States whose own feet stand on
unsafe or unknown cells are left out (the robot never stands there). Each problem is
planned `--repeats` times; the figures are over all timed calls (wall clock around
`AStarPlanner.plan`, the planner set up once per configuration as PlannerSystem does).

`quadstep bench planner [--horizons 3 5 7] [--json OUT.json]` writes {"problems": ...,
"horizons": {"3": {"median_ms", "p99_ms", "max_ms", "us_per_expansion_median"}, ...}}
(docs/cli.md), with per-scenario figures, statuses, expansions, the widened action set
and the paper's figures.
"""

import argparse
import dataclasses as dc
import math
import time
import typing

import numpy as np

from quadstep.errors import UsageError

# Table II of the paper: planning time (ms) per scenario at horizons 3, 5, 7.
PAPER_MS = {"scenario_1": {3: 0.239, 5: 0.924, 7: 1.75},
            "scenario_2": {3: 0.475, 5: 0.765, 7: 0.975},
            "scenario_3": {3: 0.234, 5: 0.825, 7: 1.20}}
# The real Aliengo's mean feet relative to the base (README of the real logs), FL FR RL RR.
MEAN_FEET_B = np.array([[0.245, 0.129], [0.246, -0.129], [-0.252, 0.131], [-0.251, -0.129]])
STEP_PERIOD_S = 0.3
DEFAULT_LATERAL = [-0.1, 0.1]
DEFAULT_YAW_RATES = [-0.2, 0.2]


@dc.dataclass
class Problem:
    scenario: str
    start: typing.Any      # PlannerState
    goal_xy: np.ndarray
    costmap: typing.Any    # FootCostmap
    goal_tolerance_m: float
    d_max_m: float


def make_problems(scenario_file, names, speeds, step_m) -> typing.List[Problem]:
    """The planning problems of the module docstring."""
    from quadstep.perception import build_costmap, truth_elevation_grid
    from quadstep.planning.state import DIAGONAL_FEET, PlannerState, rotation_2d
    from quadstep.scenario import LoadScenario
    from quadstep.terrain import Terrain3D

    problems = []
    for name in names:
        scenario = LoadScenario(scenario_file, name)
        terrain = Terrain3D.from_scenario(scenario)
        start = np.array([scenario.start.x, scenario.start.y])
        goal = np.array([scenario.goal.x, scenario.goal.y])
        yaw = math.atan2(goal[1] - start[1], goal[0] - start[0])
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        R = rotation_2d(yaw)
        length = float(np.linalg.norm(goal - start))
        offset = getattr(scenario.elevation_map, "forward_offset", 0.0)
        for k, s in enumerate(np.arange(0.0, length - scenario.goal_tolerance, step_m)):
            p = start + s * heading
            grid = truth_elevation_grid(terrain.height_at, p + offset * heading,
                                        scenario.elevation_map)
            costmap = build_costmap(grid, scenario.costmap)
            last_swing = k % 2
            for speed in speeds:
                # At a touchdown the pair that just landed is a quarter stride ahead.
                shift = 0.5 * speed * STEP_PERIOD_S
                feet_B = MEAN_FEET_B.copy()
                swung, stance = DIAGONAL_FEET[last_swing], DIAGONAL_FEET[1 - last_swing]
                feet_B[swung, 0] += shift
                feet_B[stance, 0] -= shift
                feet_W = p + feet_B @ R.T
                q = costmap.query(feet_W)
                if not np.all(q.known & ~q.unsafe):
                    continue
                v = [speed, 0.0, 0.0]
                state = PlannerState(p_com_W=p, yaw=yaw, v_com_B=v, v_com_prev_B=v, v_ref=v,
                                     v_ref_prev=v, feet_W=feet_W,
                                     next_swing_diagonal=1 - last_swing)
                problems.append(Problem(name, state, goal, costmap, scenario.goal_tolerance,
                                        scenario.costmap.d_max))
    return problems


def isotropic_extension(models):
    """A forward-only linear model set given lateral and yaw-rate responses copied from its
    forward ones (v_ref_vy -> dy as v_ref_vx -> dx, yaw rate -> dyaw likewise, for the
    commands and the CoM velocities), the feet terms left as they are. Synthetic: only to
    time the widened action set, whose lateral and yaw commands a forward-only model
    predicts as 0 (then all 9 variants of a forward speed are twins and the search
    expands each of them)."""
    from quadstep.motion_models import MotionModelSet
    weights = np.array(models.polynomial.weights)   # (2 diagonals, 20, 8)
    for group in (0, 3, 6, 9):          # v_com, v_com_prev, v_ref, v_ref_prev (vx, vy, yaw)
        x, y, w = group, group + 1, group + 2
        for out_x, out_y in ((0, 1), (3, 4), (5, 6)):     # CDM dx->dy, FDM, CVM vx->vy
            weights[:, y, out_y] = weights[:, x, out_x]
        weights[:, w, 2] = weights[:, x, 0]                     # CDM dyaw
        weights[:, w, 7] = weights[:, x, 5]                     # CVM yaw rate
    return MotionModelSet.from_linear_form(models.polynomial.bias, weights)


def time_problems(problems, models, config, repeats: int, actions=None) -> dict:
    """Plans every problem once untimed, then `repeats` times timed; timing and outcome
    statistics. Without the untimed pass a process's first plans run up to 1.5 times slower
    (scenario_1's median at N = 3, timed first: 0.154-0.166 ms cold, 0.110 ms warm; 20 untimed
    plans were not enough: 0.111-0.127 ms)."""
    from quadstep.planning.astar import AStarPlanner

    # One planner per scenario's tolerances, set up once, as PlannerSystem does.
    planners = {}
    for problem in problems:
        key = (problem.goal_tolerance_m, problem.d_max_m)
        if key not in planners:
            planners[key] = AStarPlanner(models, config, goal_tolerance_m=key[0],
                                         d_max_m=key[1], actions=actions)
    for problem in problems:
        planners[problem.goal_tolerance_m, problem.d_max_m].plan(problem.start, problem.goal_xy,
                                                                  problem.costmap)
    times_ms, cpu_ms, per_scenario, statuses, expansions, depths = [], [], {}, {}, [], []
    per_expansion_us = []
    for problem in problems:
        for _ in range(repeats):
            c0 = time.thread_time()
            t0 = time.perf_counter()
            plan = planners[problem.goal_tolerance_m, problem.d_max_m].plan(
                problem.start, problem.goal_xy, problem.costmap)
            elapsed_ms = (time.perf_counter() - t0) * 1e3
            cpu_ms.append((time.thread_time() - c0) * 1e3)
            times_ms.append(elapsed_ms)
            per_expansion_us.append(elapsed_ms * 1e3 / max(plan.expansions, 1))
            per_scenario.setdefault(problem.scenario, []).append(elapsed_ms)
        statuses[plan.status] = statuses.get(plan.status, 0) + 1
        expansions.append(plan.expansions)
        depths.append(plan.depth)
    return {**_stats(times_ms),
            "us_per_expansion_median": float(np.median(per_expansion_us)),
            "us_per_expansion_p99": float(np.percentile(per_expansion_us, 99)),
            "cpu_ms": {k.replace("_ms", ""): v for k, v in _stats(cpu_ms).items() if k != "calls"},
            "per_scenario": {name: _stats(t) for name, t in per_scenario.items()},
            "statuses": statuses,
            "expansions": {"median": float(np.median(expansions)),
                           "max": int(np.max(expansions))},
            "over_10ms": int(np.sum(np.asarray(times_ms) > 10.0)),
            "over_10ms_cpu": int(np.sum(np.asarray(cpu_ms) > 10.0)),
            "depth_median": float(np.median(depths))}


def _load_average():
    """The machine's 1-minute load average (timings depend on it), or None."""
    try:
        import os
        return round(os.getloadavg()[0], 2)
    except (OSError, AttributeError):
        return None


def _stats(times_ms) -> dict:
    t = np.asarray(times_ms, float)
    return {"median_ms": float(np.median(t)), "p99_ms": float(np.percentile(t, 99)),
            "max_ms": float(np.max(t)), "calls": int(len(t))}


def run_bench(*, scenario_file=None, names=("scenario_1", "scenario_2", "scenario_3"),
              horizons=(3, 5, 7), models_dir=None, speeds=(0.0, 0.3, 0.6, 0.9), step_m=0.05,
              repeats=3, widened=True, lateral=DEFAULT_LATERAL, yaw_rates=DEFAULT_YAW_RATES,
              goal_lateral_tolerance_m=None, progress=None) -> dict:
    """The whole benchmark as a JSON-ready dict (see the module docstring)."""
    from quadstep.motion_models import MotionModelSet, default_model_set_dir
    from quadstep.planning.actions import action_set_from_config
    from quadstep.scenario import PlannerConfig

    models_dir = models_dir or default_model_set_dir()
    models = MotionModelSet.load(models_dir)
    wide_models = models
    if widened and set(models.untrained_inputs) & {"v_ref_vy_mps", "v_ref_yaw_rate_radps"}:
        wide_models = isotropic_extension(models)
    problems = make_problems(scenario_file, names, speeds, step_m)
    if not problems:
        raise UsageError("no planning problems: every approach state stands on unsafe cells")
    # Warm-up (first-call costs: imports, memo tables), not timed.
    time_problems(problems[:5], models, PlannerConfig(horizon=3), 1)
    result = {"problems": len(problems), "horizons": {}, "widened": {},
              "models": models_dir,
              "speeds_mps": list(speeds), "step_m": step_m, "repeats": repeats,
              "goal_lateral_tolerance_m": (PlannerConfig().goal_lateral_tolerance_m
                                           if goal_lateral_tolerance_m is None
                                           else goal_lateral_tolerance_m),
              "widened_models": ("isotropic extension of the forward-only models (synthetic)"
                                 if wide_models is not models else "the same models"),
              "load_average": _load_average(),
              "paper_ms": {name: {str(n): ms for n, ms in v.items()}
                           for name, v in PAPER_MS.items() if name in names}}
    for horizon in horizons:
        config = PlannerConfig(horizon=int(horizon))
        if goal_lateral_tolerance_m is not None:
            config.goal_lateral_tolerance_m = float(goal_lateral_tolerance_m)
        result["horizons"][str(horizon)] = time_problems(problems, models, config, repeats)
        if progress:
            progress(f"N={horizon}: {result['horizons'][str(horizon)]['median_ms']:.3f} ms median")
        if widened:
            wide = dc.replace(config, lateral_speeds_mps=list(lateral),
                              yaw_rates_radps=list(yaw_rates), yaw_resolution_rad=0.02)
            result["widened"][str(horizon)] = time_problems(
                problems, wide_models, wide, repeats, actions=action_set_from_config(wide))
            result["widened"][str(horizon)]["actions"] = len(action_set_from_config(wide))
            if progress:
                progress(f"N={horizon} widened: "
                         f"{result['widened'][str(horizon)]['median_ms']:.3f} ms median")
    return result


def format_table(result) -> str:
    """A markdown table: ours against the paper per scenario and horizon."""
    lines = ["| action set | N | scenario | median (ms) | p99 (ms) | max (ms) | paper (ms) | "
             "target: half the paper's | statuses |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for label, block in (("paper (11 forward)", result["horizons"]),
                         ("widened", result.get("widened", {}))):
        for horizon, stats in block.items():
            if label == "widened":
                label_n = f"widened ({stats.get('actions', '?')})"
            else:
                label_n = label
            for name, s in stats["per_scenario"].items():
                paper = result["paper_ms"].get(name, {}).get(horizon)
                target = "" if paper is None else (
                    ("met" if s["median_ms"] <= paper / 2 else "missed") + f" ({paper / 2:.3f})")
                lines.append(f"| {label_n} | {horizon} | {name} | {s['median_ms']:.3f} | "
                             f"{s['p99_ms']:.3f} | {s['max_ms']:.3f} | "
                             f"{'' if paper is None else f'{paper:.3f}'} | "
                             f"{target if label == 'paper (11 forward)' else ''} | |")
            statuses = ", ".join(f"{k} {v}" for k, v in sorted(stats["statuses"].items()))
            lines.append(f"| {label_n} | {horizon} | all | {stats['median_ms']:.3f} | "
                         f"{stats['p99_ms']:.3f} | {stats['max_ms']:.3f} | | "
                         f"over 10 ms: {stats['over_10ms']} (CPU time: "
                         f"{stats['over_10ms_cpu']}, CPU max {stats['cpu_ms']['max']:.3f}) | "
                         f"{statuses} |")
    return "\n".join(lines)


def add_arguments(parser):
    targets = parser.add_subparsers(dest="bench_target", metavar="TARGET", required=True)
    p = targets.add_parser("planner", help="time the planner alone on problems from the paper's "
                           "scenarios", description=__doc__.splitlines()[0])
    p.add_argument("--horizons", type=int, nargs="+", default=[3, 5, 7], metavar="N",
                   help="planning horizons in footsteps (default: 3 5 7)")
    p.add_argument("--json", default=None, metavar="OUT.json", help="write the results as JSON")
    p.add_argument("--scenario-file", default=None, metavar="F",
                   help="scenario YAML file (default: the packaged scenarios/paper.yaml)")
    p.add_argument("--scenario", nargs="+", default=["scenario_1", "scenario_2", "scenario_3"],
                   metavar="NAME", help="scenarios to take problems from (default: scenario_1..3)")
    p.add_argument("--models", default=None, metavar="DIR",
                   help="motion model set (default: models/motion/surrogate, the planner's)")
    p.add_argument("--repeats", type=int, default=3, metavar="K",
                   help="timed calls per problem (default: 3)")
    # How the problems are drawn and which action sets are timed: settings of the
    # analysis scripts (analysis/bench_planner.py), accepted but not shown in --help.
    hidden = argparse.SUPPRESS
    p.add_argument("--speeds", type=float, nargs="+", default=[0.0, 0.3, 0.6, 0.9], help=hidden)
    p.add_argument("--step", type=float, default=0.05, help=hidden)
    p.add_argument("--no-widened", action="store_true", help=hidden)
    p.add_argument("--lateral", type=float, nargs="+", default=DEFAULT_LATERAL, help=hidden)
    p.add_argument("--yaw-rates", type=float, nargs="+", default=DEFAULT_YAW_RATES, help=hidden)
    p.add_argument("--goal-lateral-tolerance", type=float, default=None, help=hidden)


def run(args) -> int:
    from quadstep.files import JsonOutput, check_output_file, write_outputs

    if args.bench_target != "planner":
        raise UsageError(f"unknown bench target '{args.bench_target}'")
    if any(n < 1 for n in args.horizons):
        raise UsageError(f"--horizons must be positive, got {args.horizons}")
    if args.repeats < 1 or args.step <= 0:
        raise UsageError("--repeats must be >= 1 and --step > 0")
    if args.json:
        check_output_file(args.json, "--json")
    result = run_bench(scenario_file=args.scenario_file, names=args.scenario,
                       horizons=args.horizons, models_dir=args.models, speeds=args.speeds,
                       step_m=args.step, repeats=args.repeats, widened=not args.no_widened,
                       lateral=args.lateral, yaw_rates=args.yaw_rates,
                       goal_lateral_tolerance_m=args.goal_lateral_tolerance,
                       progress=lambda line: print(line, flush=True))
    print(f"{result['problems']} problems, {result['repeats']} calls each, "
          f"models {result['models']}, "
          f"load average {result['load_average']}")
    print(format_table(result))
    if args.json:
        write_outputs([JsonOutput("--json", args.json, result)])
    return 0
