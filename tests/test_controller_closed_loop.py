"""A 3 s closed-loop smoke test: the surrogate trots forward on open ground within bounds."""

import numpy as np
import pytest

from quadstep import aliengo

pytest.importorskip("pydrake")


@pytest.fixture(scope="module")
def trot_run():
    from quadstep.controller.track import RunTracking, Summarise
    from quadstep.scenario import OpenGroundScenario
    run = RunTracking(OpenGroundScenario(), [(0.0, (0.5, 0.0, 0.0))], 3.0)
    return run, Summarise(run, (0.5, 0.0, 0.0), 3.0)


def test_trots_forward_between_expected_bounds(trot_run):
    run, summary = trot_run
    assert not summary["fell"]
    # The response model ramps the reference from 0 to 0.5 m/s in about 0.3 s.
    x_final = run.p_WB[-1, 0]
    assert 1.2 < x_final < 1.55
    assert abs(run.p_WB[-1, 1]) < 0.05
    assert np.all(np.abs(run.height_above_terrain_m - aliengo.STAND_TRUNK_HEIGHT_M) < 0.03)
    assert np.max(np.abs(np.degrees(run.rpy[:, :2]))) < 6.0
    late = run.time_s > 2.0
    assert abs(run.velocity_B[late, 0].mean() - 0.5) < 0.05
    # Trotting: about 3 footsteps per second, each one full-stance edge.
    assert 7 <= summary["touchdowns"] <= 10
    assert abs(summary["full_stance_events"] - summary["touchdowns"]) <= 1
    edges = summary["full_stance_edges_per_footstep"]
    assert edges["footsteps"] >= 6 and edges["min"] == edges["max"] == 1
    # The reference lags the command (the response model: at most 3 m/s^2).
    k = np.searchsorted(run.time_s, 0.1)
    assert 0.0 < run.reference[k, 0] <= 3.0 * 0.105


def test_foot_forces_carry_the_weight_while_standing():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from quadstep.controller.robot import AddBlindRobot
    from quadstep.scenario import OpenGroundScenario
    from quadstep.world import MakeWorld

    scenario = OpenGroundScenario()
    scenario.controller.full_stance_duration_s = 10.0   # stand still, all four feet down
    builder = DiagramBuilder()
    world = MakeWorld(builder, scenario)
    robot = AddBlindRobot(builder, world, scenario)
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(3)))
    builder.Connect(zero.get_output_port(), robot.velocity_command_input)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.3)
    context = simulator.get_context()
    forces = robot.foot_forces.get_output_port().Eval(
        robot.foot_forces.GetMyContextFromRoot(context))
    np.testing.assert_allclose(forces.sum(), aliengo.TOTAL_MASS_KG * 9.81, rtol=0.05)
    np.testing.assert_allclose(forces, forces.mean(), rtol=0.25)
    detector = robot.stance_detector
    assert detector.GetOutputPort("full_stance").Eval(detector.GetMyContextFromRoot(context))[0] == 1
    assert detector.GetOutputPort("touchdown_count").Eval(
        detector.GetMyContextFromRoot(context))[0] == 0


@pytest.mark.slow
def test_bounded_force_distribution_steps_off_a_7cm_platform_blind():
    # analysis/blind_stepdown.py's platform_7cm at 0.3 m/s from the nominal start: with the
    # forces solved and then clipped the robot falls at 5.75 s, 0.13 m past the edge
    # (analysis/results/blind_stepdown.md); with them bounded it walks on.
    import dataclasses as dc
    import sys

    from quadstep.evaluation.runs import RunTraversal
    from quadstep.scenario import LoadScenarioFromString
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parents[1] / "analysis"))
    from blind_stepdown import scenario_text

    scenario = LoadScenarioFromString(scenario_text("{force_distribution_bounded: true}"),
                                      "platform_7cm")
    scenario = dc.replace(scenario, time_limit=6.5)
    result = RunTraversal(scenario, "platform_7cm", planner="blind", blind_speed=0.3).result
    assert not result["fell"], result["reason"]
    assert result["final_com_W"][0] > 1.8   # past the step down at x = 1.6
