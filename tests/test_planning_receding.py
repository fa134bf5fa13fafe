"""Receding horizon on the paper's terrains, with a known model standing in for the robot.

The world follows the planner's own synthetic model exactly (per step the CoM moves
0.3 s x the mean of the CoM velocity and the command, the swing feet twice that), the
costmap is the ground truth's (truth_elevation_grid + build_costmap) in a window ahead
of the CoM, and each replan's first footstep is executed. The planner must reach the
goal without one footstep that the terrain's own ground-truth test calls unsafe.
"""

import numpy as np
import pytest

from quadstep.perception import build_costmap, truth_elevation_grid
from quadstep.planning import PlannerState, astar_plan
from quadstep.planning.bench import MEAN_FEET_B
from quadstep.scenario import LoadScenario
from quadstep.terrain import Terrain3D

from test_planning import Config, advance, linear_models


@pytest.mark.parametrize("name", ["scenario_1", "scenario_2", "scenario_3"])
def test_crosses_the_paper_terrains_without_an_unsafe_footstep(name):
    scenario = LoadScenario(None, name)
    terrain = Terrain3D.from_scenario(scenario)
    models = linear_models(momentum=0.5)
    config = Config(horizon=5)
    goal = (scenario.goal.x, scenario.goal.y)
    state = PlannerState.from_feet_rel_B([scenario.start.x, scenario.start.y],
                                         scenario.start.yaw, MEAN_FEET_B)
    footholds = []
    for _ in range(40):
        grid = truth_elevation_grid(terrain.height_at, state.p_com_W + [1.0, 0.0],
                                    scenario.elevation_map)
        plan = astar_plan(state, goal, models, build_costmap(grid, scenario.costmap), config,
                          goal_tolerance_m=scenario.goal_tolerance,
                          d_max_m=scenario.costmap.d_max)
        if plan.status == "goal" and plan.depth == 0:
            break
        assert plan.depth > 0, plan.status
        footholds.append(plan.footholds_W[0])
        state = advance(state, plan)
    assert np.hypot(*(state.p_com_W - goal)) <= scenario.goal_tolerance
    footholds = np.array(footholds).reshape(-1, 2)
    assert not terrain.is_unsafe_foothold(footholds[:, 0], footholds[:, 1]).any()
    # Some footholds really are between the gaps (the walk crossed them).
    gaps = [f for f in scenario.terrain.features if type(f).__name__ == "Gap"]
    assert all(np.any(footholds[:, 0] > gap.x + gap.width) for gap in gaps)
