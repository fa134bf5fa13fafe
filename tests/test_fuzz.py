"""The fuzz benchmark's small profile (analysis/fuzz_planner.py): Hypothesis draws planning
problems and scenario documents, and every property must hold for each.

The profile is `quadstep-ci` (fuzz_planner.PROFILE_CI examples per property, no example
database, so that runs do not depend on each other); `--hypothesis-seed` picks the draw.
"""

import os
import sys

from hypothesis import HealthCheck, given, settings

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                "analysis"))
import fuzz_planner  # noqa: E402

settings.register_profile(
    "quadstep-ci", max_examples=fuzz_planner.PROFILE_CI, deadline=None, database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.filter_too_much])


@settings.get_profile("quadstep-ci")
@given(fuzz_planner.planning_cases())
def test_the_planner_core_keeps_its_promises_on_random_problems(case):
    outcome = fuzz_planner.run_case(case)
    assert outcome["broken"] == [], outcome


@settings.get_profile("quadstep-ci")
@given(fuzz_planner.scenario_documents())
def test_the_scenario_loader_loads_a_valid_scenario_or_refuses_in_one_line(text):
    outcome = fuzz_planner.load_document(text)
    assert outcome["broken"] == [], outcome


def test_the_properties_catch_an_unsafe_first_command_and_a_late_plan():
    # The checks themselves: a first step moved off its cells, or off the models'
    # prediction, a non-zero stop, or a plan past its budget, is reported.
    import dataclasses as dc

    import numpy as np
    from quadstep.planning.astar import AStarPlanner
    from quadstep.planning.plan import Plan

    start = fuzz_planner.PlannerState.from_feet_rel_B(
        [0.0, 0.0], 0.0, fuzz_planner.NOMINAL_FEET, v_com_B=[0.3, 0, 0],
        v_com_prev_B=[0.3, 0, 0], v_ref=[0.3, 0, 0], v_ref_prev=[0.3, 0, 0])
    case = fuzz_planner.PlanningCase(
        start=start, goal=(2.0, 0.0), config=fuzz_planner.PlannerConfig(),
        costmap=fuzz_planner.CostmapCase("flat", (200, 100), 0.02, (-1.0, -1.0), 0),
        models=("full", 0, 0.0), terrain_correction=False, goal_tolerance_m=0.05,
        d_max_m=0.12)
    models, _ = fuzz_planner.perturbed_models(*case.models)
    costmap = fuzz_planner.make_costmap(case.costmap)
    plan = AStarPlanner(models, case.config, goal_tolerance_m=case.goal_tolerance_m,
                        d_max_m=case.d_max_m).plan(case.start, case.goal, costmap)
    assert plan.depth > 0 and fuzz_planner.plan_problems(plan, case, models, costmap, 0.0) == []
    footholds = np.array(plan.footholds_W)
    footholds[0] += 1000.0
    moved = dc.replace(plan, footholds_W=footholds)
    broken = fuzz_planner.plan_problems(moved, case, models, costmap, 0.0)
    assert any("unsafe or unknown" in b for b in broken)
    assert any("not the models'" in b for b in broken)
    stop = dc.replace(Plan.empty("no_safe_step"), commands=np.ones((0, 3)))
    assert fuzz_planner.plan_problems(stop, case, models, costmap, 0.0) == []
    late = fuzz_planner.plan_problems(plan, case, models, costmap,
                                      case.config.time_budget_s + 2 * fuzz_planner.SLACK_S)
    assert any(b.startswith("planning took") for b in late)
