"""Footstep planning over velocity commands: the paper's A* (plain numpy) and its LeafSystem.

    from quadstep.planning import astar_plan, PlannerState, linearize
    plan = astar_plan(PlannerState.from_high_level_state(hls), goal_xy, linearize(models),
                      costmap, scenario.planner, goal_tolerance_m=scenario.goal_tolerance,
                      d_max_m=scenario.costmap.d_max)
    plan.first_command   # the command to send now

`PlannerSystem` (system.py) wraps it in a Drake LeafSystem; it is imported lazily so that
the search itself never imports pydrake.
"""

from quadstep.planning.actions import ActionSet, action_set_from_config, make_action_set
from quadstep.planning.astar import (STATUSES, AffineMotionModels, Plan, astar_plan, linearize)
from quadstep.planning.state import DIAGONAL_FEET, PlannerState

__all__ = ["ActionSet", "AffineMotionModels", "DIAGONAL_FEET", "Plan", "PlannerState",
           "PlannerSystem", "STATUSES", "action_set_from_config", "astar_plan", "linearize",
           "make_action_set"]


def __getattr__(name):
    if name == "PlannerSystem":
        from quadstep.planning.system import PlannerSystem
        return PlannerSystem
    raise AttributeError(f"module 'quadstep.planning' has no attribute {name!r}")
