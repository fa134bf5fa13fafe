"""Our Aliengo model: it loads, weighs what its README says, has the documented names,
limits and actuators, and its numpy kinematics agree with Drake's."""

import numpy as np
import pytest

from quadstep import aliengo

pydrake = pytest.importorskip("pydrake")
from pydrake.multibody.parsing import Parser  # noqa: E402
from pydrake.multibody.plant import MultibodyPlant  # noqa: E402


@pytest.fixture(scope="module")
def plant():
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(aliengo.PACKAGE_XML_PATH)
    parser.AddModels(url=aliengo.MODEL_URL)
    plant.Finalize()
    return plant


def test_names_and_counts(plant):
    robot = plant.GetModelInstanceByName(aliengo.MODEL_NAME)
    for name in aliengo.BODY_NAMES:
        plant.GetBodyByName(name, robot)
    for name in aliengo.FOOT_FRAME_NAMES:
        assert plant.GetFrameByName(name, robot).body().name() == name.replace("foot", "calf")
    assert plant.num_positions() == 19 and plant.num_velocities() == 18
    assert plant.num_actuators() == 12
    actuated = [plant.get_joint_actuator(i).joint().name()
                for i in plant.GetJointActuatorIndices(robot)]
    assert actuated == list(aliengo.JOINT_NAMES)
    joint_names = {plant.get_joint(j).name() for j in plant.GetJointIndices(robot)
                   if plant.get_joint(j).num_velocities() == 1}
    assert joint_names == set(aliengo.JOINT_NAMES)
    assert not joint_names & set(aliengo.BODY_NAMES)


def test_total_mass_matches_readme(plant):
    robot = plant.GetModelInstanceByName(aliengo.MODEL_NAME)
    mass = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(robot))
    assert mass == pytest.approx(23.2, rel=0.01)
    assert mass == pytest.approx(aliengo.TOTAL_MASS_KG, abs=1e-9)


def test_joint_limits_and_effort(plant):
    for k, name in enumerate(aliengo.JOINT_NAMES):
        joint = plant.GetJointByName(name)
        np.testing.assert_allclose(joint.position_lower_limits(), [aliengo.JOINT_LOWER_LIMITS[k]])
        np.testing.assert_allclose(joint.position_upper_limits(), [aliengo.JOINT_UPPER_LIMITS[k]])
        np.testing.assert_allclose(joint.velocity_upper_limits(),
                                   [aliengo.JOINT_VELOCITY_LIMITS[k]])
        actuator = plant.GetJointActuatorByName(name)
        assert actuator.effort_limit() == pytest.approx(aliengo.JOINT_EFFORT_LIMITS[k])
    np.testing.assert_allclose(aliengo.JOINT_EFFORT_LIMITS[:3], [35.278, 35.278, 44.4])


def test_stand_pose_height_and_feet(plant):
    context = plant.CreateDefaultContext()
    for name, angle in zip(aliengo.JOINT_NAMES, aliengo.STAND_JOINT_ANGLES):
        plant.GetJointByName(name).set_angle(context, angle)
    feet_z = [plant.GetFrameByName(f).CalcPoseInWorld(context).translation()[2]
              for f in aliengo.FOOT_FRAME_NAMES]
    # The trunk at the origin: the foot-sphere bottoms are STAND_TRUNK_HEIGHT_M below it.
    np.testing.assert_allclose(np.array(feet_z) - aliengo.FOOT_RADIUS_M,
                               -aliengo.STAND_TRUNK_HEIGHT_M, atol=1e-12)
    assert aliengo.STAND_TRUNK_HEIGHT_M == pytest.approx(0.380, abs=1e-3)


def test_numpy_kinematics_agree_with_drake(plant):
    context = plant.CreateDefaultContext()
    trunk = plant.GetFrameByName("trunk")
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = aliengo.STAND_JOINT_ANGLES + rng.uniform(-0.4, 0.4, 12)
        for name, angle in zip(aliengo.JOINT_NAMES, q):
            plant.GetJointByName(name).set_angle(context, angle)
        expected = np.array([plant.GetFrameByName(f).CalcPose(context, trunk).translation()
                             for f in aliengo.FOOT_FRAME_NAMES])
        p, J = aliengo.leg_kinematics(q)
        np.testing.assert_allclose(p, expected, atol=1e-12)
        np.testing.assert_allclose(aliengo.leg_forward_kinematics(q), expected, atol=1e-12)
        np.testing.assert_allclose(aliengo.leg_inverse_kinematics(expected), q.reshape(4, 3),
                                   atol=1e-9)
        np.testing.assert_allclose(aliengo.leg_inverse_kinematics(expected[[1, 2]], [1, 2]),
                                   q.reshape(4, 3)[[1, 2]], atol=1e-9)
        # Jacobian against finite differences.
        eps = 1e-7
        for j in range(3):
            dq = np.zeros((4, 3))
            dq[:, j] = eps
            numeric = (aliengo.leg_forward_kinematics(q.reshape(4, 3) + dq) - p) / eps
            np.testing.assert_allclose(J[:, :, j], numeric, atol=1e-5)
