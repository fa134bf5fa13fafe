"""One closed-loop traversal: build the diagram, simulate until success, fall or timeout,
and measure it as the contract's `simulate --json` says."""

import dataclasses as dc
import time
import typing

import numpy as np

from quadstep.errors import UsageError
from quadstep.evaluation import metrics
from quadstep.scenario import Pose2, Scenario

# How often the run checks for a fall and for the goal (simulated seconds).
CHECK_PERIOD_S = 0.01
# The run record's progress fields look at this last stretch of the run (simulated seconds).
PROGRESS_WINDOW_S = 10.0
# Start-pose perturbation of seeds k > 0 (the contract): x, y within +-0.03 m, yaw +-0.03 rad.
START_PERTURBATION = (0.03, 0.03, 0.03)


def PerturbedStart(scenario: Scenario, seed: int) -> Scenario:
    """A copy of the scenario whose start is perturbed by the seed (seed 0: unchanged)."""
    if seed == 0:
        return scenario
    rng = np.random.default_rng(seed)
    dx, dy, dyaw = rng.uniform(-1.0, 1.0, 3) * np.array(START_PERTURBATION)
    start = scenario.start
    return dc.replace(scenario, start=Pose2(x=start.x + dx, y=start.y + dy, yaw=start.yaw + dyaw))


@dc.dataclass
class RunOutcome:
    """A run's contract JSON plus what a replay or an analysis needs."""
    result: dict
    records: list = dc.field(default_factory=list)
    log: typing.Any = None
    plans: list = dc.field(default_factory=list)
    costmaps: list = dc.field(default_factory=list)  # the costmap each plan was made on
    traversal: typing.Any = None


def RunTraversal(scenario: Scenario, name: str, *, planner: str = "astar",
                 horizon: typing.Optional[int] = None, map_source: str = "truth", models=None, blind_speed: float = 0.5, seed: int = 0,
                 meshcat=None, keep_plans: bool = False,
                 progress: typing.Optional[typing.Callable[[float], None]] = None) -> RunOutcome:
    """Simulates one traversal and measures it.

    The run ends when the CoM is within the goal tolerance of the goal (reached), when
    the robot falls (trunk under 0.15 m above the terrain, or roll/pitch beyond 45
    degrees), or at the scenario's time limit. The A* planner plans `horizon` footsteps
    ahead (default: the scenario's planner.horizon). `progress`, when given, is called
    with the simulated time as the run advances.
    """
    from pydrake.systems.analysis import Simulator

    from quadstep.diagram import MakeTraversalDiagram
    from quadstep.evaluation.logging import (RunLog, replan_expansions, replan_statistics,
                                             replan_status_counts,
                                             touchdown_footholds_W, touchdown_records)
    from quadstep.motion_models.touchdowns import samples_from_touchdowns

    if horizon is None:
        horizon = scenario.planner.horizon
    run_scenario = PerturbedStart(scenario, seed)
    traversal = MakeTraversalDiagram(run_scenario, planner=planner, horizon=horizon,
                                     map_source=map_source, models=models,
                                     blind_speed=blind_speed, seed=seed, meshcat=meshcat)
    plant, robot_model = traversal.world.plant, traversal.world.robot
    terrain = traversal.world.terrain
    simulator = Simulator(traversal.diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(context)
    planner_context = traversal.planner.GetMyContextFromRoot(context)
    plan_port = traversal.planner.GetOutputPort("plan") if planner == "astar" else None
    trunk = plant.GetBodyByName("trunk", robot_model)
    goal = np.array([scenario.goal.x, scenario.goal.y])
    plans, costmaps, last_replan = [], [], 0
    costmap_context = (traversal.costmap_builder.GetMyContextFromRoot(context)
                       if traversal.costmap_builder is not None else None)
    if traversal.world.visualizer is not None:
        traversal.world.visualizer.StartRecording()
    simulator.Initialize()
    wall_start = time.perf_counter()
    reason, reached, fell = "time limit", False, False
    t = 0.0
    while t < scenario.time_limit - 1e-9:
        t = min(scenario.time_limit, t + CHECK_PERIOD_S)
        simulator.AdvanceTo(t)
        if progress is not None:
            progress(t)
        X_WB = trunk.EvalPoseInWorld(plant_context)
        p = X_WB.translation()
        plan = plan_port.Eval(planner_context) if plan_port is not None else None
        if keep_plans and plan is not None:
            if plan.replan_index > last_replan:
                plans.append(plan)
                last_replan = plan.replan_index
                costmaps.append(traversal.costmap_builder.GetOutputPort("foot_costmap").Eval(
                    costmap_context) if costmap_context is not None else None)
        why = metrics.fall_reason(p, X_WB.rotation().matrix(), terrain)
        if why is not None:
            reason, fell = f"fell: {why}", True
            break
        if np.linalg.norm(p[:2] - goal) <= scenario.goal_tolerance:
            reason, reached = "reached the goal", True
            break
        if plan is not None and plan.status == "no_progress":
            reason = (f"no progress: {scenario.planner.no_progress_distance_m:g} m nearer the "
                      f"goal in {scenario.planner.no_progress_timeout_s:g} s; the planner stopped")
            break
    wall_s = time.perf_counter() - wall_start
    if traversal.world.visualizer is not None:
        # The caller publishes it (evaluation/replay.py adds the overlays first).
        traversal.world.visualizer.StopRecording()

    log = RunLog.from_sink(traversal.log_sink, context)
    records = touchdown_records(log)
    footholds = touchdown_footholds_W(records)
    unsafe = metrics.count_unsafe_footholds(footholds.reshape(-1, 2), terrain)
    samples, _ = samples_from_touchdowns(records, run_id=f"{name}/seed{seed}")
    model_set = traversal.models
    if model_set is None:
        # The blind baseline: score the planner's default models on what it did.
        from quadstep.motion_models import MotionModelSet, default_model_set_dir
        try:
            model_set = MotionModelSet.load(default_model_set_dir())
        except UsageError:
            model_set = None
    if planner == "astar":
        planning_times, first_costs = replan_statistics(log)
        cumulative_cost = float(np.sum(first_costs))
        replans = int(len(planning_times))
    else:
        planning_times, cumulative_cost, replans = [], None, 0
    searches = ({"expansions": metrics.expansion_stats(replan_expansions(log)),
                 "plan_statuses": replan_status_counts(log)} if planner == "astar"
                else {"expansions": metrics.expansion_stats([]), "plan_statuses": {}})
    final_distance, progress = metrics.progress_over_last(
        log.times, log.field("p_com_W"), goal, PROGRESS_WINDOW_S)
    window_start = float(context.get_time()) - PROGRESS_WINDOW_S
    if unsafe and not fell:
        reason = f"{reason}; {unsafe} unsafe footholds"
    result = {
        "scenario": name, "planner": planner, "horizon": int(horizon) if planner == "astar" else 0,
        "seed": int(seed), "map": map_source if planner == "astar" else "none",
        "success": bool(reached and not fell and unsafe == 0),
        "reached_goal": bool(reached), "fell": bool(fell), "unsafe_footholds": int(unsafe),
        "footsteps": int(len(records)), "replans": replans,
        "sim_time_s": float(context.get_time()), "wall_time_s": float(wall_s),
        "planning_time_ms": metrics.planning_time_stats(planning_times),
        **searches,
        "cumulative_cost": cumulative_cost,
        "model_mae": metrics.model_mae(model_set, samples),
        "reason": reason,
        "realtime_factor": float(context.get_time() / wall_s) if wall_s > 0 else None,
        "final_com_W": [float(v) for v in p],
        "final_distance_to_goal_m": final_distance,
        # The run's last PROGRESS_WINDOW_S: did it still get anywhere? (the benchmark's
        # failure taxonomy, evaluation/benchmark.py)
        "last_window": {
            "duration_s": PROGRESS_WINDOW_S,
            "progress_m": progress,
            "footsteps": int(sum(r.time_s >= window_start for r in records)),
            "plan_statuses": (replan_status_counts(log, window_start)
                              if planner == "astar" else {}),
        },
    }
    return RunOutcome(result=result, records=records, log=log, plans=plans, costmaps=costmaps,
                      traversal=traversal)
