"""The world: Aliengo stands on every scenario's start; the diagram exports with its names."""

import numpy as np
import pytest

from quadstep import aliengo
from quadstep.scenario import LoadScenario, LoadScenarioFromString
from quadstep.stand import RunStanding
from quadstep.world import MakeStandingDiagram, StandDesiredState


@pytest.mark.parametrize("name", ["scenario_1", "scenario_2", "scenario_3", "stairs", "flat"])
def test_stands_under_joint_pd(name):
    report = RunStanding(LoadScenario(None, name), name, duration_s=3.0)
    assert abs(report.trunk_height_m - aliengo.STAND_TRUNK_HEIGHT_M) <= 0.02
    assert report.tilt_deg < 2.0
    assert report.max_foot_slide_m <= 0.01


def test_stands_on_a_step_under_the_start():
    scenario = LoadScenarioFromString(
        "s:\n  terrain:\n    features:\n    - !Step {x: -0.5, length: 1.0, height: 0.05}\n", "s")
    report = RunStanding(scenario, "s", duration_s=1.0)
    assert abs(report.trunk_height_m - aliengo.STAND_TRUNK_HEIGHT_M) <= 0.02


def test_world_holds_terrain_and_robot():
    diagram, world = MakeStandingDiagram(LoadScenario(None, "scenario_1"))
    plant = world.plant
    mass = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(world.robot))
    assert mass == pytest.approx(aliengo.TOTAL_MASS_KG, rel=0.01)
    assert plant.num_actuators() == 12
    assert all(plant.get_joint_actuator(i).has_controller()
               for i in plant.GetJointActuatorIndices(world.robot))
    # Floor split by two symmetric gaps: three slabs, plus the pit floor.
    names = [box.name for box in world.terrain.boxes]
    assert sum(n.startswith("floor") for n in names) == 3 and "pit_floor" in names
    assert StandDesiredState(plant, world.robot).shape == (24,)


def test_diagram_export_names_the_systems(tmp_path):
    from quadstep.world_cli import ExportDiagram
    diagram, _ = MakeStandingDiagram(LoadScenario(None, "flat"))
    paths = ExportDiagram(diagram, str(tmp_path), "world")
    dot = open(paths[0]).read()
    for name in ("plant", "scene_graph", "stand_pose"):
        assert f"name={name}" in dot


def test_committed_world_diagram_is_current():
    from quadstep import resource_path
    dot = open(resource_path("diagrams", "world.dot")).read()
    diagram, _ = MakeStandingDiagram(LoadScenario(None, "scenario_1"))
    names = [s.get_name() for s in diagram.GetSystems()]
    for name in names:
        assert f"name={name}" in dot, name


def test_every_joint_has_the_documented_limits():
    _, world = MakeStandingDiagram(LoadScenario(None, "flat"))
    plant = world.plant
    actuator_of = {plant.get_joint_actuator(i).joint().name(): plant.get_joint_actuator(i)
                   for i in plant.GetJointActuatorIndices(world.robot)}
    for k, name in enumerate(aliengo.JOINT_NAMES):
        joint = plant.GetJointByName(name, world.robot)
        assert joint.position_lower_limits()[0] == pytest.approx(aliengo.JOINT_LOWER_LIMITS[k])
        assert joint.position_upper_limits()[0] == pytest.approx(aliengo.JOINT_UPPER_LIMITS[k])
        assert joint.velocity_upper_limits()[0] == pytest.approx(aliengo.JOINT_VELOCITY_LIMITS[k])
        assert actuator_of[name].effort_limit() == pytest.approx(aliengo.JOINT_EFFORT_LIMITS[k])
    # The documented figures themselves (models/aliengo/README.md): abad, thigh (SDK range), calf.
    np.testing.assert_allclose(aliengo.JOINT_LOWER_LIMITS[:3], [-1.2217, -0.524, -2.7751])
    np.testing.assert_allclose(aliengo.JOINT_UPPER_LIMITS[:3], [1.2217, 3.927, -0.6458])
    np.testing.assert_allclose(aliengo.JOINT_EFFORT_LIMITS[:3], [35.278, 35.278, 44.4])
