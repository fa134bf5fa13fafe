"""The robot station alone: it builds, its ports are the documented contract, and a fixed
velocity command makes it trot."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from quadstep import station as station_module
from quadstep.interfaces import HighLevelState
from quadstep.scenario import LoadScenarioFromString
from quadstep.station import MakeRobotStation

FLAT = "flat_ground:\n  goal: {x: 3.0, y: 0.0}\n"


def _ports(system, kind):
    count = system.num_input_ports() if kind == "input" else system.num_output_ports()
    port = system.get_input_port if kind == "input" else system.get_output_port
    return [port(i) for i in range(count)]


def test_station_builds_alone_with_the_documented_ports():
    dut = MakeRobotStation(LoadScenarioFromString(FLAT, "flat_ground")).diagram
    assert dut.get_name() == "station"
    assert [p.get_name() for p in _ports(dut, "input")] == list(station_module.INPUT_PORTS)
    assert [p.get_name() for p in _ports(dut, "output")] == list(station_module.OUTPUT_PORTS)
    assert dut.GetInputPort("velocity_command").size() == 3
    assert dut.GetOutputPort("touchdown_count").size() == 1
    assert dut.GetOutputPort("full_stance").size() == 1
    names = [system.get_name() for system in dut.GetSystems()]
    for name in ("plant", "scene_graph", "controller", "foot_forces", "stance_detector",
                 "high_level_state", "trunk_pose"):
        assert name in names

    context = dut.CreateDefaultContext()
    dut.GetInputPort("velocity_command").FixValue(context, np.zeros(3))
    state = dut.GetOutputPort("high_level_state").Eval(context)
    assert isinstance(state, HighLevelState)
    # Standing at the scenario's start (the origin), before any footstep.
    np.testing.assert_allclose(state.p_com_W[:2], [0.0, 0.0], atol=1e-9)
    assert state.last_swing_diagonal == -1
    assert dut.GetOutputPort("touchdown_count").Eval(context)[0] == 0
    assert dut.GetOutputPort("full_stance").Eval(context)[0] == 1
    X_WB = dut.GetOutputPort("trunk_pose").Eval(context)
    assert isinstance(X_WB, RigidTransform)
    np.testing.assert_allclose(X_WB.translation(), state.p_com_W, atol=1e-12)


def test_station_with_the_camera_exports_the_depth_image():
    from pydrake.systems.sensors import ImageDepth32F
    scenario = LoadScenarioFromString(FLAT, "flat_ground")
    try:
        station = MakeRobotStation(scenario, camera=True)
    except Exception as error:  # no EGL on this machine: the camera cannot render
        pytest.skip(str(error))
    dut = station.diagram
    assert [p.get_name() for p in _ports(dut, "output")] == list(
        station_module.OUTPUT_PORTS + station_module.CAMERA_OUTPUT_PORTS)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("velocity_command").FixValue(context, np.zeros(3))
    image = dut.GetOutputPort("depth_image").Eval(context)
    assert isinstance(image, ImageDepth32F)
    assert (image.width(), image.height()) == (scenario.camera.width, scenario.camera.height)
    # It looks down at the floor ahead: most pixels carry a depth within the camera's range.
    depth = np.asarray(image.data).reshape(-1)
    assert np.mean(np.isfinite(depth) & (depth > 0)) > 0.5


def test_a_fixed_velocity_command_makes_the_station_trot():
    dut = MakeRobotStation(LoadScenarioFromString(FLAT, "flat_ground")).diagram
    simulator = Simulator(dut)
    context = simulator.get_mutable_context()
    speed_mps, duration_s = 0.4, 2.0
    dut.GetInputPort("velocity_command").FixValue(context, [speed_mps, 0.0, 0.0])
    touchdowns = dut.GetOutputPort("touchdown_count")
    states = dut.GetOutputPort("high_level_state")
    simulator.Initialize()
    simulator.AdvanceTo(1.0)   # past the start from rest and the response lag
    count_1, p_1 = touchdowns.Eval(context)[0], states.Eval(context).p_com_W.copy()
    simulator.AdvanceTo(1.0 + duration_s)
    count_2, state = touchdowns.Eval(context)[0], states.Eval(context)
    # A trot step takes about a swing plus a full stance (0.32 s): 5-8 footsteps in 2 s.
    assert count_1 >= 1 and 5 <= count_2 - count_1 <= 8
    speed = (state.p_com_W[0] - p_1[0]) / duration_s
    assert speed == pytest.approx(speed_mps, abs=0.05)
    assert abs(state.p_com_W[1]) < 0.1 and abs(state.yaw) < 0.1
    assert state.last_swing_diagonal in (0, 1)
    np.testing.assert_allclose(state.v_ref, [speed_mps, 0.0, 0.0])


def test_the_run_log_rebuilds_the_high_level_state_of_every_sample():
    # The station logs its robot's state in C++ (robot_state_log); the run log turns each
    # sample back into the high-level state that the port gave then, at the touchdowns at
    # once and at every other sample when asked.
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from quadstep.diagram import AddRunLog
    from quadstep.evaluation.logging import RunLog, touchdown_indices

    scenario = LoadScenarioFromString(FLAT, "flat_ground")
    builder = DiagramBuilder()
    station = MakeRobotStation(scenario)
    robot = builder.AddSystem(station.diagram)
    command = builder.AddSystem(ConstantVectorSource([0.4, 0.0, 0.0]))
    builder.Connect(command.get_output_port(), robot.GetInputPort("velocity_command"))
    sinks = AddRunLog(builder, robot, command.get_output_port(), scenario)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    simulator.Initialize()
    states_port = robot.GetOutputPort("high_level_state")
    robot_context = robot.GetMyContextFromRoot(context)
    period = scenario.sensing.sensing_period_s
    seen = {}
    # The port's state when AdvanceTo reaches a sample's instant: the sinks publish then,
    # before that instant's updates.
    for k in range(1, 241):
        simulator.AdvanceTo(k * period)
        seen[k] = states_port.Eval(robot_context)
    log = RunLog.from_sink(sinks, context)
    np.testing.assert_allclose(log.times[1:241], period * np.arange(1, 241), atol=1e-12)
    rows = touchdown_indices(log)
    assert len(rows) >= 2
    for row in list(rows) + [5, 77, 200]:
        state = seen[int(row)]
        for field in ("p_com_W", "yaw", "v_com_B", "feet_rel_B", "R_WB", "last_swing_diagonal"):
            np.testing.assert_array_equal(
                log.at(int(row), field), np.reshape(getattr(state, field), -1), err_msg=field)
    # Asking for a whole field computes every row.
    np.testing.assert_array_equal(log.field("yaw")[200, 0], seen[200].yaw)
    assert np.all(np.isfinite(log.field("R_WB")))
