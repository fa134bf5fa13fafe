"""Footstep planning over velocity commands: the paper's A* (compiled numpy) and its LeafSystem.

    from quadstep.planning import PlannerState, astar_plan
    models = MotionModelSet.load("models/motion/aliengo_real")   # once
    start = PlannerState.from_high_level_state(hls)     # equation (1) at a touchdown
    plan = astar_plan(start, goal_xy, models, foot_costmap, scenario.planner,
                      goal_tolerance_m=scenario.goal_tolerance, d_max_m=scenario.costmap.d_max)
    plan.first_command      # (3,) the command to send now (zero for an empty plan)
    plan.commands (k, 3), plan.com_poses_W (k, 3), plan.footholds_W (k, 2, 2),
    plan.swing_diagonals (k,), plan.com_velocities_B (k, 3), plan.step_costs (k,),
    plan.first_step_cost, plan.cost, plan.expansions, plan.planning_time_ms,
    plan.status in STATUSES ("goal", "horizon", "time_budget", "exhausted", "no_safe_step",
    "no_progress": PlannerSystem's progress check)

`PlannerSystem(models, planner_config, goal_tolerance_m, d_max_m)` (system.py) wraps it in a
Drake LeafSystem: inputs "high_level_state", "foot_costmap" (AbstractValue), "goal" (2),
"touchdown_count" (1: the station's count of touchdowns; it replans when the count rises),
outputs "velocity_command" (3) and "plan" (its state: a Plan, with replan_index and
time_s). It is imported lazily, so that the search itself never imports pydrake.
`quadstep bench planner` (bench.py) times the search alone.
"""

from quadstep.planning.actions import ActionSet, action_set_from_config, make_action_set
from quadstep.planning.astar import STATUSES, Plan, astar_plan
from quadstep.planning.state import DIAGONAL_FEET, PlannerState

__all__ = ["ActionSet", "DIAGONAL_FEET", "Plan", "PlannerState",
           "PlannerSystem", "STATUSES", "action_set_from_config", "astar_plan",
           "make_action_set"]


def __getattr__(name):
    if name == "PlannerSystem":
        from quadstep.planning.system import PlannerSystem
        return PlannerSystem
    raise AttributeError(f"module 'quadstep.planning' has no attribute {name!r}")
