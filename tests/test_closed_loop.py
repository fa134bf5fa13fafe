"""Short closed-loop smoke tests of the whole diagram (a few simulated seconds each)."""

import numpy as np
from numpy.testing import assert_allclose

from quadstep.evaluation.collect import Episode, RunEpisode
from quadstep.evaluation.runs import PerturbedStart, RunTraversal
from quadstep.scenario import LoadScenario


def test_blind_walks_to_a_near_goal_on_flat():
    scenario = LoadScenario(None, "flat")
    scenario.goal.x = 1.0
    scenario.time_limit = 6.0
    outcome = RunTraversal(scenario, "flat", planner="blind", seed=0)
    result = outcome.result
    assert result["reached_goal"] and result["success"] and not result["fell"]
    assert result["unsafe_footholds"] == 0
    # 0.95 m at 0.5 m/s, about 0.15 m per footstep: 6-7 footsteps (2 s), allowing for
    # the start from rest and the response lag.
    assert 5 <= result["footsteps"] <= 10
    assert 1.8 < result["sim_time_s"] < 3.5


def test_seed_perturbs_the_start_reproducibly():
    scenario = LoadScenario(None, "scenario_1")
    assert PerturbedStart(scenario, 0).start == scenario.start
    a, b = PerturbedStart(scenario, 2).start, PerturbedStart(scenario, 2).start
    assert a == b and a != scenario.start
    assert abs(a.x) <= 0.03 and abs(a.y) <= 0.03 and abs(a.yaw) <= 0.03


def test_a_collection_episode_yields_samples_with_one_command_per_step():
    episode = Episode("test", "transitions", np.array([[0.3, 0, 0], [0.6, 0, 0]]),
                      np.array([0.7, 0.7]), seed=1)
    samples, info = RunEpisode(episode)
    assert not info["fell"]
    n = len(samples["time_s"])
    assert n >= 3
    assert info["dropped"]["command_changed_mid_swing"] == 0
    assert set(np.round(samples["v_ref_vx_mps"], 3)) <= {0.3, 0.6, 0.0}
    # The CoM moves forward in every step, less than a 0.6 m/s step could carry it.
    assert np.all(samples["com_dx_m"] > 0) and np.all(samples["com_dx_m"] < 0.3)
    # With the standing start's samples: one more, the footstep from the first touchdown,
    # with the standing robot's previous velocity; the others the same.
    more, more_info = RunEpisode(episode, standing_start=True)
    assert len(more["time_s"]) == n + 1 and more_info["dropped"]["no_history"] == 1
    assert more["time_s"][0] < samples["time_s"][0] and more["v_com_prev_vx_mps"][0] == 0.0
    assert_allclose(more["com_dx_m"][1:], samples["com_dx_m"])


def test_committed_traversal_diagram_names_every_system():
    from quadstep import resource_path
    from quadstep.diagram import MakeTraversalDiagram
    traversal = MakeTraversalDiagram(LoadScenario(None, "scenario_1"), map_source="truth")
    dot = open(resource_path("diagrams", "traversal.dot")).read()
    names = [system.get_name() for system in traversal.diagram.GetSystems()]
    # The robot is one box, the station (tests/test_station.py looks inside it).
    for name in ("station", "planner", "costmap_builder", "truth_elevation_mapper", "log"):
        assert name in names
    for name in names:
        assert f"name={name}" in dot, name


def test_astar_crosses_a_gap_without_an_unsafe_foothold():
    from quadstep.scenario import LoadScenarioFromString
    scenario = LoadScenarioFromString(
        "gap:\n  goal: {x: 1.4, y: 0.0}\n  time_limit: 8.0\n  terrain:\n    features:\n"
        "    - !Gap {x: 0.70, width: 0.12}\n", "gap")
    outcome = RunTraversal(scenario, "gap", planner="astar", horizon=5, map_source="truth",
                           keep_plans=True)
    result = outcome.result
    assert result["success"], result["reason"]
    assert result["unsafe_footholds"] == 0 and result["replans"] >= result["footsteps"]
    assert result["planning_time_ms"]["max"] < 50.0
    # The record's search statistics are the logged plans' own.
    assert sum(result["plan_statuses"].values()) == result["replans"]
    expansions = [plan.expansions for plan in outcome.plans]
    assert result["expansions"]["max"] == max(expansions) > 0
    assert result["expansions"]["median"] == np.median(expansions)


def test_yaw_rates_or_lateral_steps_bring_a_misaligned_start_to_the_goal_disc():
    # Started 0.05 rad off the goal's bearing, 2 m away: forward speeds alone drift 0.1 m
    # sideways and end outside the 5 cm goal disc; with yaw rates the heading term turns
    # the robot towards the goal.
    from quadstep.scenario import LoadScenarioFromString
    text = ("misaligned:\n  start: {x: 0.0, y: 0.0, yaw: 0.05}\n  goal: {x: 2.0, y: 0.0}\n"
            "  time_limit: 6.0\n  planner: %s\n")

    def run(block):
        scenario = LoadScenarioFromString(text % block, "misaligned")
        return RunTraversal(scenario, "misaligned", planner="astar", horizon=5,
                            map_source="truth").result
    paper = "forward_speed_min_mps: 0.0, lateral_speeds_mps: []"
    steering = run("{%s, yaw_rates_radps: [-0.1, 0.1]}" % paper)
    assert steering["success"], steering["reason"]
    forward = run("{%s}" % paper)
    assert not forward["reached_goal"]
    assert abs(forward["final_com_W"][1]) > 0.05
    # The defaults' lateral steps near rest bring it in sideways instead.
    defaults = run("{}")
    assert defaults["success"], defaults["reason"]


def test_an_unreachable_goal_ends_the_run_with_no_progress():
    # A 40 cm gap across the walkway: no action crosses it. The planner walks up to it,
    # finds no safe step, stops, and its progress check ends the run early with the reason.
    from quadstep.scenario import Gap
    scenario = LoadScenario(None, "flat")
    scenario.terrain.features = [Gap(x=0.6, width=0.40)]
    scenario.goal.x = 1.6
    scenario.time_limit = 10.0
    scenario.planner.no_progress_timeout_s = 3.0
    result = RunTraversal(scenario, "flat", planner="astar", seed=0).result
    assert result["reason"].startswith("no progress"), result["reason"]
    assert not result["fell"] and result["unsafe_footholds"] == 0
    assert result["sim_time_s"] < 8.0
    # Without the check the robot stands before the gap until the time limit.
    scenario.planner.no_progress_timeout_s = 0.0
    result = RunTraversal(scenario, "flat", planner="astar", seed=0).result
    assert result["reason"].startswith("time limit") and result["sim_time_s"] >= 10.0 - 1e-6
