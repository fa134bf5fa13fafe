"""The blind surrogate walks down stairs and off a platform, as real blind trot controllers do.

Behaviours of real controllers make this possible, and each test here fails without one:
late-contact handling (a swing foot that finds no ground at its planned touchdown keeps
reaching down, ControllerConfig.late_descent_speed_mps), a force distribution that bounds
the normal forces inside the solve (ControllerConfig.force_distribution_bounded) rather than
clipping them afterwards, and one that keeps the forces in the friction cone inside the solve
too (ControllerConfig.force_distribution_friction_cone). Terrains: analysis/blind_stepdown.py's
(its table is analysis/results/blind_stepdown*.md) and a long-topped flight like the random
terrains' (tuning seed 7's second).
"""

import pytest

from quadstep.scenario import LoadScenarioFromString

pytest.importorskip("pydrake")

STAIRS = """
stairs_down:
  start: {x: 0.0, y: 0.0, yaw: 0.0}
  goal: {x: 3.3, y: 0.0}
  time_limit: 12.0
  terrain:
    features:
    - !Step {x: 1.0, length: 0.3, height: 0.04}
    - !Step {x: 1.3, length: 0.3, height: 0.08}
    - !Step {x: 1.6, length: 0.3, height: 0.12}
    - !Step {x: 1.9, length: 0.3, height: 0.08}
    - !Step {x: 2.2, length: 0.3, height: 0.04}
platform_7cm:
  start: {x: 0.0, y: 0.0, yaw: 0.0}
  goal: {x: 2.4, y: 0.0}
  time_limit: 12.0
  terrain:
    features:
    - !Step {x: 1.0, length: 0.6, height: 0.07}
stairs_long_top:
  start: {x: 0.0, y: 0.0, yaw: 0.0}
  goal: {x: 3.8, y: 0.0}
  time_limit: 4.0
  terrain:
    features:
    - !Step {x: 1.0, length: 0.3, height: 0.04}
    - !Step {x: 1.3, length: 0.3, height: 0.08}
    - !Step {x: 1.6, length: 0.546, height: 0.12}
    - !Step {x: 2.146, length: 0.3, height: 0.08}
    - !Step {x: 2.446, length: 0.3, height: 0.04}
"""


def _blind(name, speed, **controller):
    from quadstep.evaluation.runs import RunTraversal
    scenario = LoadScenarioFromString(STAIRS, name)
    for key, value in controller.items():
        setattr(scenario.controller, key, value)
    return RunTraversal(scenario, name, planner="blind", blind_speed=speed, seed=0).result


@pytest.mark.slow
@pytest.mark.parametrize("name, speed", [("stairs_down", 0.3), ("stairs_down", 0.5),
                                         ("stairs_down", 0.8), ("platform_7cm", 0.3)])
def test_blind_stairs_and_step_down_reach_the_goal(name, speed):
    result = _blind(name, speed)
    assert not result["fell"], result["termination"]
    assert result["reached_goal"], result["termination"]


@pytest.mark.slow
@pytest.mark.parametrize("without", [{"late_descent_speed_mps": 0.3},
                                     {"force_distribution_bounded": False}])
def test_without_either_behaviour_the_stairs_down_fall(without):
    # At 0.5 m/s both starts fell before either behaviour (blind_stepdown.md), with the
    # forces clipped into the friction cone (the cone in the solve walks down without late
    # contact handling too).
    result = _blind("stairs_down", 0.5, force_distribution_friction_cone=False, **without)
    assert result["fell"] or not result["reached_goal"]


@pytest.mark.slow
@pytest.mark.parametrize("cone", [False, True])
def test_friction_cone_in_the_solve_walks_down_a_long_topped_flight_at_1_mps(cone):
    # Blind at 1 m/s the stride spans two treads on the way down: a swing foot lands late two
    # risers down with its partner already down, three feet carry the trunk with the centre of
    # mass beside their triangle, and forces clipped into the cone roll it over (both starts
    # fell at x = 2.46 m); solved inside the cone, neither falls.
    result = _blind("stairs_long_top", 1.0, force_distribution_friction_cone=cone)
    assert result["fell"] != cone, result["reason"]
    if cone:
        assert result["final_com_W"][0] > 3.0, result["reason"]
