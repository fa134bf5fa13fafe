"""Wires the blind robot into a world: foot forces, the controller surrogate, the stance
detector and the high-level state. Other diagrams (the traversal) reuse this."""

import dataclasses as dc
import typing

from quadstep.scenario import Scenario


@dc.dataclass
class BlindRobot:
    """The systems AddBlindRobot added, and the port to drive it."""
    controller: typing.Any        # ControllerSurrogate
    foot_forces: typing.Any       # FootContactForces
    stance_detector: typing.Any   # StanceDetector
    high_level_state: typing.Any  # HighLevelStateSystem
    command: typing.Any           # PassThrough: connect the velocity command to its input

    @property
    def velocity_command_input(self):
        """The one input to connect: (vx, vy, yaw_rate), base frame."""
        return self.command.get_input_port()


def AddBlindRobot(builder, world, scenario: Scenario, seed: int = 0) -> BlindRobot:
    """Adds and connects the robot's controller and sensing to a MakeWorld world.

    Args:
        builder: the DiagramBuilder holding `world`.
        world: what quadstep.world.MakeWorld returned (plant, robot).
        scenario: its `controller` and `sensing` sections configure the systems.
        seed: the run's seed (measurement noise).
    """
    from pydrake.systems.primitives import PassThrough

    from quadstep.controller.surrogate import ControllerSurrogate
    from quadstep.controller.trot import StateIndices
    from quadstep.sensing.foot_forces import FootContactForces
    from quadstep.sensing.high_level_state import HighLevelStateSystem
    from quadstep.sensing.stance_detector import StanceDetector

    plant, robot = world.plant, world.robot
    indices = StateIndices.from_plant(plant, robot)
    command = builder.AddNamedSystem("velocity_command", PassThrough(3))
    forces = builder.AddNamedSystem("foot_forces", FootContactForces(plant, robot))
    controller = builder.AddNamedSystem("controller", ControllerSurrogate(scenario.controller,
                                                                          indices))
    detector = builder.AddNamedSystem("stance_detector", StanceDetector(scenario.sensing))
    state = builder.AddNamedSystem("high_level_state",
                                   HighLevelStateSystem(indices, scenario.sensing, seed))
    robot_state = plant.get_state_output_port(robot)
    builder.Connect(plant.get_contact_results_output_port(), forces.get_input_port())
    builder.Connect(command.get_output_port(), controller.GetInputPort("velocity_command"))
    builder.Connect(robot_state, controller.GetInputPort("robot_state"))
    builder.Connect(forces.get_output_port(), controller.GetInputPort("foot_forces"))
    builder.Connect(controller.GetOutputPort("desired_state"),
                    plant.get_desired_state_input_port(robot))
    builder.Connect(controller.GetOutputPort("feedforward_torque"),
                    plant.get_actuation_input_port(robot))
    builder.Connect(forces.get_output_port(), detector.GetInputPort("foot_forces"))
    builder.Connect(robot_state, state.GetInputPort("robot_state"))
    builder.Connect(forces.get_output_port(), state.GetInputPort("foot_forces"))
    builder.Connect(command.get_output_port(), state.GetInputPort("velocity_command"))
    builder.Connect(detector.GetOutputPort("touchdown_count"), state.GetInputPort("touchdown_count"))
    builder.Connect(detector.GetOutputPort("last_swing_diagonal"),
                    state.GetInputPort("last_swing_diagonal"))
    return BlindRobot(controller=controller, foot_forces=forces, stance_detector=detector,
                      high_level_state=state, command=command)
