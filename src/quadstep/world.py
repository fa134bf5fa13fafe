"""The simulated world: a MultibodyPlant Aliengo on a scenario's terrain.

`MakeWorld(builder, scenario)` adds a discrete MultibodyPlant (point contact,
SAP by default; the time step is `scenario.plant.time_step`) and its
SceneGraph, registers the terrain boxes of `quadstep.terrain` as collision and
visual geometry, loads our Aliengo model with PD gains on its joint actuators,
and sets the default state to the stand pose at the scenario's start.
"""

import dataclasses as dc
import typing

import numpy as np

from quadstep import aliengo
from quadstep.scenario import Scenario
from quadstep.terrain import Terrain3D

# Visual colours (RGBA) by the kind of terrain box.
_TERRAIN_COLOURS = {
    "floor": (0.55, 0.55, 0.55, 1.0),
    "ground": (0.55, 0.55, 0.55, 1.0),
    "pit": (0.20, 0.15, 0.15, 1.0),
    "step": (0.35, 0.45, 0.65, 1.0),
    "box": (0.65, 0.45, 0.30, 1.0),
}


@dc.dataclass
class World:
    """What MakeWorld added to the builder."""
    plant: typing.Any  # MultibodyPlant
    scene_graph: typing.Any  # SceneGraph
    robot: typing.Any  # ModelInstanceIndex of Aliengo
    terrain: Terrain3D
    visualizer: typing.Any = None  # MeshcatVisualizer or None


def _colour_of(box_name: str):
    return _TERRAIN_COLOURS[box_name.split("_")[0]]


def AddTerrain(plant, terrain: Terrain3D, friction: float) -> None:
    """Registers every terrain box on the plant's world body (collision and visual)."""
    from pydrake.geometry import Box as BoxShape
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import CoulombFriction

    surface = CoulombFriction(static_friction=friction, dynamic_friction=friction)
    for box in terrain.boxes:
        X_WG = RigidTransform(box.center)
        shape = BoxShape(*box.size)
        plant.RegisterCollisionGeometry(plant.world_body(), X_WG, shape, box.name, surface)
        plant.RegisterVisualGeometry(plant.world_body(), X_WG, shape, box.name,
                                     np.array(_colour_of(box.name)))


def StandPose(plant, scenario: Scenario, terrain: typing.Optional[Terrain3D] = None):
    """(X_WB of the trunk, the 12 joint angles) of the stand pose at the scenario's start.

    The trunk sits at the model's nominal stand height above the ground under the start
    (the walkway floor, or a step if the start is on one).
    """
    from pydrake.math import RigidTransform, RollPitchYaw

    terrain = terrain or Terrain3D.from_scenario(scenario)
    start = scenario.start
    ground_z = float(terrain.height_at(start.x, start.y))
    if not np.isfinite(ground_z):
        ground_z = 0.0
    X_WB = RigidTransform(RollPitchYaw(0.0, 0.0, start.yaw),
                          [start.x, start.y, ground_z + aliengo.STAND_TRUNK_HEIGHT_M])
    return X_WB, np.asarray(aliengo.STAND_JOINT_ANGLES, dtype=float)


def MakeWorld(builder, scenario: Scenario, meshcat=None) -> World:
    """Adds the plant, scene graph, terrain and Aliengo (and a Meshcat visualizer) to `builder`.

    Args:
        builder: a DiagramBuilder.
        scenario: the Scenario; its `plant` section configures the MultibodyPlant.
        meshcat: a Meshcat instance to visualise in, or None.

    Returns:
        A World. The plant's actuators carry PD gains (scenario.plant.joint_kp/kd),
        so its `desired_state` input for the robot must be connected; its actuation
        input adds feed-forward torques (the sum is clamped to the effort limits).
    """
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.multibody.tree import JointActuatorIndex, PdControllerGains

    config = scenario.plant
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=config.time_step,
            contact_model=config.contact_model,
            discrete_contact_approximation=config.discrete_contact_approximation),
        builder)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    terrain = Terrain3D.from_scenario(scenario)
    AddTerrain(plant, terrain, config.friction)

    parser = Parser(plant)
    parser.package_map().AddPackageXml(aliengo.PACKAGE_XML_PATH)
    (robot,) = parser.AddModels(aliengo.MODEL_PATH)
    # GetJointActuatorIndices(model) answers only after Finalize(): walk all actuators.
    for i in range(plant.num_actuators()):
        actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(i))
        if actuator.model_instance() != robot:
            continue
        actuator.set_controller_gains(PdControllerGains(p=config.joint_kp, d=config.joint_kd))
    plant.Finalize()

    X_WB, joint_angles = StandPose(plant, scenario, terrain)
    plant.SetDefaultFloatingBaseBodyPose(plant.GetBodyByName("trunk", robot), X_WB)
    for name, angle in zip(aliengo.JOINT_NAMES, joint_angles):
        plant.GetJointByName(name, robot).set_default_angle(float(angle))

    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams())
        visualizer.set_name("meshcat_visualizer")
    return World(plant=plant, scene_graph=scene_graph, robot=robot, terrain=terrain,
                 visualizer=visualizer)


def StandDesiredState(plant, robot) -> np.ndarray:
    """The robot's desired state (q, v) for the plant's PD actuators: the stand pose, at rest.

    The order is the one of `plant.get_desired_state_input_port(robot)`: the actuated
    joints' positions then velocities, in actuator order.
    """
    angles = dict(zip(aliengo.JOINT_NAMES, aliengo.STAND_JOINT_ANGLES))
    q = []
    for actuator_index in plant.GetJointActuatorIndices(robot):
        q.append(angles[plant.get_joint_actuator(actuator_index).joint().name()])
    q = np.asarray(q, dtype=float)
    return np.concatenate([q, np.zeros_like(q)])


def MakeStandingDiagram(scenario: Scenario, meshcat=None):
    """The world with the robot held in its stand pose by the plant's joint PD.

    Returns:
        (diagram, world).
    """
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    builder = DiagramBuilder()
    world = MakeWorld(builder, scenario, meshcat=meshcat)
    stand = builder.AddSystem(ConstantVectorSource(StandDesiredState(world.plant, world.robot)))
    stand.set_name("stand_pose")
    builder.Connect(stand.get_output_port(), world.plant.get_desired_state_input_port(world.robot))
    diagram = builder.Build()
    diagram.set_name("world")
    return diagram, world
