"""MakeRobotStation: the simulated Aliengo as one Diagram behind named ports.

The station is the robot: the MultibodyPlant Aliengo on the scenario's terrain, its scene
graph, the black-box controller surrogate, the foot forces, the stance detector, the
high-level state and (optionally) the depth camera. The planner, the perception and the
log see the robot only through the station's exported ports, so another station with the
same ports (a log replay, a real robot's interface) can take its place.
"""

import dataclasses as dc
import typing

from quadstep.scenario import Scenario

# The station's exported ports (the contract below), in the order they are exported.
INPUT_PORTS = ("velocity_command",)
OUTPUT_PORTS = ("high_level_state", "touchdown_count", "full_stance", "trunk_pose")
CAMERA_OUTPUT_PORTS = ("depth_image",)


@dc.dataclass
class RobotStation:
    """The station's Diagram and the parts a simulated run reads besides its ports."""
    diagram: typing.Any  # the Diagram "station"
    world: typing.Any    # quadstep.world.World: plant, scene graph, terrain, visualizer
    robot: typing.Any    # quadstep.controller.robot.BlindRobot
    camera: typing.Any = None  # the RgbdSensor, or None


def MakeRobotStation(scenario: Scenario, *, camera: bool = False, seed: int = 0,
                     meshcat=None) -> RobotStation:
    """Builds the simulated robot on the scenario's terrain as one Diagram.

    .. pydrake_system::

        name: station
        input_ports:
        - velocity_command
        output_ports:
        - high_level_state
        - touchdown_count
        - full_stance
        - trunk_pose
        - depth_image (with camera)

    The port contract (what a replacement station must provide):

    - ``velocity_command`` (vector, 3): (vx m/s, vy m/s, yaw rate rad/s) in the base
      frame, the command of Aliengo's high-level API. It is read at every control tick
      (``scenario.controller.control_period_s``); a NaN or inf entry is a stop. The
      planners change it only in full stance.
    - ``high_level_state`` (abstract, quadstep.interfaces.HighLevelState): what the
      robot's API reports; see HighLevelState for the fields, frames and units. It is
      the state now (computed from the robot's state at each evaluation), except
      ``v_com_prev_B`` and ``v_ref_prev``, which are latched at the previous touchdown
      (the latch runs at the sensing period, ``scenario.sensing.sensing_period_s``).
      Before the first sample its feet are all zero.
    - ``touchdown_count`` (vector, 1): the number of full-stance touchdowns (all four
      feet down, debounced) since the start: 0 at t = 0, +1 at each footstep. It only
      increases, and changes at the sensing period. Consumers act when it rises
      (quadstep.drake_util.DeclareTouchdownTrigger).
    - ``full_stance`` (vector, 1): 1 while all four feet are down (debounced), else 0;
      changes at the sensing period (the log uses it to tell swing from stance).
    - ``trunk_pose`` (abstract, pydrake.math.RigidTransform): X_WB, the trunk's pose in
      the world (m), continuous in time. The depth camera is fixed to the trunk at
      quadstep.perception.camera.X_TC(scenario.camera), so X_WC = X_WB X_TC.
    - ``depth_image`` (abstract, pydrake.systems.sensors.ImageDepth32F; with camera):
      the depth camera's image (``scenario.camera``: width x height pixels, depth in m
      along the optical axis; inf: too far, 0: too near), rendered when evaluated; the
      map reads it at ``scenario.camera.rate_hz``, with ``trunk_pose`` at the same time.

    Inside, the controller surrogate alone reads the plant's state and forces
    (quadstep.controller.robot.AddBlindRobot); nothing outside the station does. The
    station keeps its own log, as a robot does: the VectorLogSink "robot_state_log" samples
    the robot's state and the last swing diagonal at the sensing period (from t = 0, in
    C++), and the run log reads it after the run (evaluation/logging.py) through the
    "high_level_state" system's state_of_logged.

    Args:
        scenario: terrain and start (the plant), controller, sensing and camera sections.
        camera: add the depth camera and its ``depth_image`` port (it needs EGL).
        seed: the run's seed (measurement noise of the high-level state).
        meshcat: a Meshcat to visualise the scene in, or None.

    Returns:
        A RobotStation; its ``diagram`` is named "station".
    """
    from pydrake.systems.framework import DiagramBuilder

    from quadstep.controller.robot import AddBlindRobot
    from quadstep.perception.systems import AddTrunkSensors
    from quadstep.world import MakeWorld

    builder = DiagramBuilder()
    world = MakeWorld(builder, scenario, meshcat=meshcat)
    robot = AddBlindRobot(builder, world, scenario, seed=seed)
    sensors = AddTrunkSensors(builder, world, scenario, camera=camera)
    _add_robot_state_log(builder, world, robot, scenario)
    builder.ExportInput(robot.velocity_command_input, "velocity_command")
    builder.ExportOutput(robot.high_level_state.GetOutputPort("high_level_state"),
                         "high_level_state")
    builder.ExportOutput(robot.stance_detector.GetOutputPort("touchdown_count"),
                         "touchdown_count")
    builder.ExportOutput(robot.stance_detector.GetOutputPort("full_stance"), "full_stance")
    builder.ExportOutput(sensors["pose"].GetOutputPort("X_WB"), "trunk_pose")
    depth_camera = sensors.get("camera")
    if depth_camera is not None:
        builder.ExportOutput(depth_camera.GetOutputPort("depth_image_32f"), "depth_image")
    diagram = builder.Build()
    diagram.set_name("station")
    return RobotStation(diagram=diagram, world=world, robot=robot, camera=depth_camera)


def _add_robot_state_log(builder, world, robot, scenario: Scenario):
    """The station's own log: [robot state; last swing diagonal] at the sensing period."""
    from pydrake.systems.primitives import Multiplexer, VectorLogSink

    robot_state = world.plant.get_state_output_port(world.robot)
    diagonal = robot.stance_detector.GetOutputPort("last_swing_diagonal")
    mux = builder.AddNamedSystem("robot_state_log_vector",
                                 Multiplexer([robot_state.size(), diagonal.size()]))
    builder.Connect(robot_state, mux.get_input_port(0))
    builder.Connect(diagonal, mux.get_input_port(1))
    sink = builder.AddNamedSystem("robot_state_log", VectorLogSink(
        mux.get_output_port().size(), scenario.sensing.sensing_period_s))
    builder.Connect(mux.get_output_port(), sink.get_input_port())
    return sink
