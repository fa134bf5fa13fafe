"""The trot controller's algorithm, one tick at a time (plain numpy, no Context).

`TrotController.tick(memory, time_s, robot_state, foot_forces, command)` reads the
controller's memory (a flat vector, the ControllerSurrogate's discrete state), the robot's
state (trunk pose and twist, joint angles and rates: proprioception only, no terrain) and
the foot normal forces, and returns the next memory, which holds the outputs: desired joint
angles and rates for the plant's PD actuators and feed-forward joint torques.

One tick:
 1. the command is sanitised (NaN/inf -> stop, flagged; clamped to the range, flagged) and
    passed through the response model (first-order lag + acceleration limit);
 2. the gait scheduler advances (gait.py) from the feet's contact (hysteresis on force);
 3. swing feet follow lift/travel/descend trajectories (swing.py) to Raibert footholds,
    aimed a few cm below the ground estimated from the feet at the last touchdowns;
    joint targets by analytic inverse kinematics;
 4. stance feet get forces (stance.py) that realise the trunk wrench of a PD on height and
    attitude and on an integrated horizontal position reference (an integral on velocity),
    mapped to joint torques by -J^T f; their PD targets only damp towards the joint rates
    that the reference twist implies.
"""

import dataclasses as dc
import math

import numpy as np

from quadstep import aliengo
from quadstep.controller import gait as gait_lib
from quadstep.controller.response import response_step, sanitise_command
from quadstep.controller.stance import distribute_forces
from quadstep.controller.swing import raibert_footholds, swing_trajectory
from quadstep.drake_util import BlockView
from quadstep.interfaces import DIAGONAL_MASKS, wrap_angle, yaw_of_rotation
from quadstep.scenario import ControllerConfig
from quadstep.sensing.high_level_state import rotation_from_quaternion

GRAVITY = 9.81
# A foot counts as firmly down (for lifting the next diagonal) after this long in contact.
FIRM_CONTACT_S = 0.010
# Rough whole-body rotational inertia about the CoM in the stand pose (trunk frame, kg m^2):
# the trunk's plus the legs' masses at their hips.
BODY_INERTIA_B = np.diag([0.35, 0.90, 1.00])


# The controller's memory (its discrete state vector), field by field.
TrotMemory = BlockView("TrotMemory", [
    ("initialised", 1), ("gait_mode", 1), ("gait_diagonal", 1), ("gait_mode_start", 1),
    ("footsteps", 1), ("reference", 3), ("p_ref_xy", 2), ("yaw_ref", 1),
    ("ground_z", 1), ("foot_down", 4), ("liftoff_W", 12), ("touchdown_z", 4),
    ("landed", 4), ("down_since", 4), ("command", 3), ("command_clamped", 1),
    ("command_non_finite", 1), ("q_desired", 12), ("v_desired", 12), ("tau_feedforward", 12),
    ("swing_phase", 1),
])


def default_memory() -> np.ndarray:
    """The memory before the first tick: standing, nothing known yet."""
    memory = TrotMemory.Zero()
    memory.gait_diagonal = -1
    memory.foot_down = 1
    memory.q_desired = aliengo.STAND_JOINT_ANGLES
    return memory[:]


@dc.dataclass
class RobotState:
    """The robot's proprioceptive state, as the controller reads it."""
    p_WB: np.ndarray      # (3,) trunk origin
    R_WB: np.ndarray      # (3, 3)
    w_WB: np.ndarray      # (3,) angular velocity, world frame
    v_WB: np.ndarray      # (3,) trunk origin velocity, world frame
    q_joints: np.ndarray  # (12,) JOINT_NAMES order
    v_joints: np.ndarray  # (12,)


class StateIndices:
    """Where the trunk's and joints' entries are in the robot's state vector [q; v].

    The default is the layout of our model alone in a plant: q = (qw, qx, qy, qz, x, y, z,
    12 joints), v = (w_WB, v_WB, 12 joint rates), joints in JOINT_NAMES order.
    `from_plant` reads it from a finalised MultibodyPlant.
    """

    def __init__(self, quaternion=(0, 1, 2, 3), position=(4, 5, 6), angular=(19, 20, 21),
                 linear=(22, 23, 24), joint_q=tuple(range(7, 19)), joint_v=tuple(range(25, 37))):
        self.quaternion = np.array(quaternion)
        self.position = np.array(position)
        self.angular = np.array(angular)
        self.linear = np.array(linear)
        self.joint_q = np.array(joint_q)
        self.joint_v = np.array(joint_v)
        self._all = None

    @staticmethod
    def from_plant(plant, robot):
        """The indices into `plant.get_state_output_port(robot)`'s vector."""
        joints = [plant.get_joint(j) for j in plant.GetJointIndices(robot)]
        q_global = sorted(i for j in joints for i in range(j.position_start(),
                                                           j.position_start() + j.num_positions()))
        v_global = sorted(i for j in joints for i in range(j.velocity_start(),
                                                           j.velocity_start() + j.num_velocities()))
        q_local = {g: k for k, g in enumerate(q_global)}
        v_local = {g: len(q_global) + k for k, g in enumerate(v_global)}
        trunk = plant.GetBodyByName("trunk", robot)
        q0 = trunk.floating_positions_start()
        v0 = trunk.floating_velocities_start_in_v()
        return StateIndices(
            quaternion=[q_local[q0 + i] for i in range(4)],
            position=[q_local[q0 + 4 + i] for i in range(3)],
            angular=[v_local[v0 + i] for i in range(3)],
            linear=[v_local[v0 + 3 + i] for i in range(3)],
            joint_q=[q_local[plant.GetJointByName(n, robot).position_start()]
                     for n in aliengo.JOINT_NAMES],
            joint_v=[v_local[plant.GetJointByName(n, robot).velocity_start()]
                     for n in aliengo.JOINT_NAMES])

    def parse(self, x) -> RobotState:
        if self._all is None:
            self._all = np.concatenate([self.quaternion, self.position, self.angular,
                                        self.linear, self.joint_q, self.joint_v])
        y = x[self._all]   # one gather, then views
        return RobotState(p_WB=y[4:7], R_WB=rotation_from_quaternion(y[0:4]),
                          w_WB=y[7:10], v_WB=y[10:13], q_joints=y[13:25], v_joints=y[25:37])


def ValidateControllerConfig(config: ControllerConfig):
    """Every problem with the controller's configuration, each naming its field."""
    problems = []
    for name in ("control_period_s", "swing_duration_s", "response_time_constant_s",
                 "stand_height", "swing_clearance_m", "friction_coefficient"):
        value = getattr(config, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            problems.append(f"field 'controller.{name}' must be a positive number, got {value}")
    for name in ("full_stance_duration_s", "max_swing_extension_s", "late_descent_speed_mps",
                 "min_normal_force_n", "touchdown_force_n"):
        value = getattr(config, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            problems.append(f"field 'controller.{name}' must be a number >= 0, got {value}")
    for name in ("response_acceleration_limit", "command_gain", "command_lower", "command_upper"):
        value = getattr(config, name)
        if len(value) != 3 or not all(math.isfinite(v) for v in value):
            problems.append(f"field 'controller.{name}' must be three numbers, got {value}")
    if not problems:
        if any(a <= 0 for a in config.response_acceleration_limit):
            problems.append("field 'controller.response_acceleration_limit' must be positive, "
                            f"got {config.response_acceleration_limit}")
        if any(lo > hi for lo, hi in zip(config.command_lower, config.command_upper)):
            problems.append(f"field 'controller.command_lower' {config.command_lower} exceeds "
                            f"'controller.command_upper' {config.command_upper}")
        if config.control_period_s > config.swing_duration_s / 4:
            problems.append(f"field 'controller.control_period_s' ({config.control_period_s}) "
                            "must be at most a quarter of the swing")
    return problems


def _rotz(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class TrotController:
    """The surrogate's algorithm; all that changes between ticks is in `memory`.

    Args:
        config: the scenario's ControllerConfig.
        indices: where to find the trunk and joints in the robot state vector.
    """

    def __init__(self, config: ControllerConfig, indices: StateIndices = None):
        problems = ValidateControllerConfig(config)
        if problems:
            from quadstep.errors import UsageError
            raise UsageError(problems[0])
        self.config = config
        self.indices = indices or StateIndices()
        self.timing = gait_lib.GaitTiming(config.swing_duration_s, config.full_stance_duration_s,
                                          config.max_swing_extension_s)
        self.dt = config.control_period_s
        self.lower = np.asarray(config.command_lower, dtype=float)
        self.upper = np.asarray(config.command_upper, dtype=float)
        self.accel = np.asarray(config.response_acceleration_limit, dtype=float)
        self.gain = np.asarray(config.command_gain, dtype=float)
        self.mass = aliengo.TOTAL_MASS_KG
        self.nominal_B_xy = aliengo.STAND_FEET_B[:, :2].copy()
        self.liftoff_force = min(5.0, 0.5 * config.touchdown_force_n)

    def tick(self, memory, time_s, robot_state, foot_forces, command) -> np.ndarray:
        """The memory after one tick at `time_s` (a new array)."""
        c = self.config
        out = np.array(memory, dtype=float)
        m = TrotMemory(out)
        state = self.indices.parse(robot_state)
        p_WB, R_WB, w_WB, v_WB = state.p_WB, state.R_WB, state.w_WB, state.v_WB
        forces = np.asarray(foot_forces, dtype=float)

        # Feet (proprioception: forward kinematics).
        p_BF, J = aliengo.leg_kinematics(state.q_joints)
        p_WF = p_WB + p_BF @ R_WB.T
        yaw = float(yaw_of_rotation(R_WB))

        if m.initialised == 0:
            m.initialised = 1
            m.p_ref_xy = p_WB[:2]
            m.yaw_ref = yaw
            m.touchdown_z = p_WF[:, 2]
            m.ground_z = np.mean(p_WF[:, 2]) - aliengo.FOOT_RADIUS_M
            m.liftoff_W = p_WF.ravel()
            m.gait_mode_start = time_s
            m.down_since = time_s - FIRM_CONTACT_S

        # 1. Command path.
        used, clamped, non_finite = sanitise_command(command, self.lower, self.upper)
        m.command = used
        m.command_clamped = float(clamped)
        m.command_non_finite = float(non_finite)
        previous_reference = m.reference.copy()
        reference = response_step(previous_reference, used * self.gain, self.dt,
                                  c.response_time_constant_s, self.accel, c.response_model)
        m.reference = reference
        # The reference's acceleration, fed forward to the trunk (base frame, vx and vy).
        accel_ref_B = (reference - previous_reference) / self.dt * c.acceleration_feedforward

        # 2. Contact (hysteresis) and gait.
        down = m.foot_down > 0.5
        now_down = (forces >= c.touchdown_force_n) | (down & (forces > self.liftoff_force))
        down_since = np.where(now_down & ~down, time_s, m.down_since)
        m.down_since = down_since
        down = now_down
        m.foot_down = down
        # Down for a while (not a bounce off an edge): what lets the next diagonal lift.
        firmly_down = down & (time_s - down_since >= FIRM_CONTACT_S - 1e-9)
        before = gait_lib.GaitState(int(m.gait_mode), int(m.gait_diagonal),
                                    float(m.gait_mode_start), int(m.footsteps))
        landed = m.landed > 0.5
        if before.mode == gait_lib.SWING:
            s_now = gait_lib.swing_phase(before, time_s, self.timing)
            landed = landed | (down & (s_now > 0.5) & DIAGONAL_MASKS[before.diagonal])
        # A swing foot that touched down counts as down for ending its swing, but the next
        # diagonal lifts only once all four feet carry load now (a foot that touched a riser
        # and slid off must get back to the ground first).
        feet_down = (down | landed) if before.mode == gait_lib.SWING else firmly_down
        after = gait_lib.gait_step(before, time_s, feet_down, self.timing)
        if after.mode != before.mode:
            if after.mode == gait_lib.SWING:
                legs = DIAGONAL_MASKS[after.diagonal]
                liftoff = m.liftoff_W.reshape(4, 3)
                liftoff[legs] = p_WF[legs]
                m.liftoff_W = liftoff.ravel()
                landed = np.zeros(4, dtype=bool)
            else:
                legs = DIAGONAL_MASKS[after.diagonal]
                touchdown_z = m.touchdown_z.copy()
                touchdown_z[legs] = p_WF[legs, 2]
                m.touchdown_z = touchdown_z
                m.ground_z = np.mean(touchdown_z) - aliengo.FOOT_RADIUS_M
                landed = np.zeros(4, dtype=bool)
        m.gait_mode = after.mode
        m.gait_diagonal = after.diagonal
        m.gait_mode_start = after.mode_start_s
        m.footsteps = after.footsteps
        m.landed = landed
        swinging = gait_lib.swing_legs(after) & ~landed
        s = gait_lib.swing_phase(after, time_s + 0.5 * self.dt, self.timing)
        m.swing_phase = s

        # Reference twist and the integrated position reference (integral on velocity).
        R_yaw = _rotz(yaw)
        v_ref_W = R_yaw @ np.array([reference[0], reference[1], 0.0])
        w_ref_W = np.array([0.0, 0.0, reference[2]])
        p_ref = m.p_ref_xy + v_ref_W[:2] * self.dt
        p_ref = p_WB[:2] + np.minimum(np.maximum(p_ref - p_WB[:2], -c.position_error_limit_m),
                                      c.position_error_limit_m)
        m.p_ref_xy = p_ref
        yaw_ref = float(m.yaw_ref) + reference[2] * self.dt
        yaw_ref = yaw + min(max(float(wrap_angle(yaw_ref - yaw)), -0.3), 0.3)
        m.yaw_ref = yaw_ref
        ground_z = float(m.ground_z)

        q_des = state.q_joints.reshape(4, 3).copy()
        v_des = np.zeros((4, 3))
        tau = np.zeros((4, 3))

        # 3. Swing feet.
        if swinging.any():
            legs = np.flatnonzero(swinging)
            time_to_touchdown = max(0.0, (1.0 - s) * c.swing_duration_s)
            footholds = raibert_footholds(
                p_WB[:2], yaw, v_WB[:2], v_ref_W[:2], reference[2], self.nominal_B_xy[legs],
                time_to_touchdown, self.timing.stance_duration_s, c.raibert_gain_s)
            # Keep footholds reachable: within 0.18 m of the nominal foothold at touchdown.
            target = np.empty((len(legs), 3))
            target[:, :2] = footholds
            target[:, 2] = ground_z + aliengo.FOOT_RADIUS_M - c.swing_target_below_ground_m
            liftoff = m.liftoff_W.reshape(4, 3)[legs]
            p_sw, v_sw = swing_trajectory(s, c.swing_duration_s, liftoff, target,
                                          c.swing_clearance_m, c.late_descent_speed_mps)
            p_des_B = (p_sw - p_WB) @ R_WB
            w_B = R_WB.T @ w_WB
            v_des_B = (v_sw - v_WB) @ R_WB - _cross(w_B, p_des_B)
            q_des[legs] = aliengo.leg_inverse_kinematics(p_des_B, legs)
            v_des[legs] = _solve_legs(J[legs], v_des_B)

        # 4. Stance feet: trunk wrench -> foot forces -> joint torques.
        stance = ~swinging
        a = np.empty(3)
        a[:2] = (c.position_kp * (p_ref - p_WB[:2]) + c.velocity_kd * (v_ref_W[:2] - v_WB[:2])
                 + (R_yaw[:2, :2] @ accel_ref_B[:2]))
        a[2] = c.height_kp * (ground_z + c.stand_height - p_WB[2]) - c.height_kd * v_WB[2]
        force = self.mass * (a + np.array([0.0, 0.0, GRAVITY]))
        R_err = _rotz(yaw_ref) @ R_WB.T
        e_W = 0.5 * np.array([R_err[2, 1] - R_err[1, 2], R_err[0, 2] - R_err[2, 0],
                              R_err[1, 0] - R_err[0, 1]])
        alpha = c.orientation_kp * e_W + c.orientation_kd * (w_ref_W - w_WB)
        moment = R_WB @ (BODY_INERTIA_B @ (R_WB.T @ alpha))
        wrench = np.concatenate([force, moment])
        f_W = distribute_forces(p_WF - p_WB, stance, wrench, c.rotational_weight,
                                c.force_regularisation, c.friction_coefficient,
                                c.min_normal_force_n, c.force_distribution_bounded)
        f_B = f_W @ R_WB                       # (4, 3) forces in the trunk frame
        # tau = -J^T f on the stance legs; their PD targets follow the measured motion (the
        # force distribution does the work; the PD only damps within a control period).
        tau[stance] = -(f_B[stance][:, None, :] @ J[stance])[:, 0, :]
        v_joints = state.v_joints.reshape(4, 3)
        v_des[stance] = v_joints[stance]
        q_des[stance] += 0.5 * self.dt * v_joints[stance]

        q_flat = np.minimum(np.maximum(q_des.ravel(), aliengo.JOINT_LOWER_LIMITS),
                            aliengo.JOINT_UPPER_LIMITS)
        v_flat = np.minimum(np.maximum(v_des.ravel(), -aliengo.JOINT_VELOCITY_LIMITS),
                            aliengo.JOINT_VELOCITY_LIMITS)
        tau_flat = tau.ravel()
        if not np.isfinite(q_flat.sum() + v_flat.sum() + tau_flat.sum()):
            # A broken state (never from a finite one): hold the stand pose, no torque.
            q_flat, v_flat, tau_flat = aliengo.STAND_JOINT_ANGLES.copy(), np.zeros(12), np.zeros(12)
        m.q_desired = q_flat
        m.v_desired = v_flat
        m.tau_feedforward = tau_flat
        return out


def _cross(a, b):
    """a x b for a (3,) and rows b (n, 3)."""
    out = np.empty_like(b)
    out[:, 0] = a[1] * b[:, 2] - a[2] * b[:, 1]
    out[:, 1] = a[2] * b[:, 0] - a[0] * b[:, 2]
    out[:, 2] = a[0] * b[:, 1] - a[1] * b[:, 0]
    return out


def _solve_legs(J, v):
    """Joint rates (n, 3) with J q_dot = v per leg (damped if a knee is straight)."""
    try:
        return np.linalg.solve(J, v[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        JT = np.transpose(J, (0, 2, 1))
        A = J @ JT
        A[:, [0, 1, 2], [0, 1, 2]] += 1e-6
        return (JT @ np.linalg.solve(A, v[:, :, None]))[:, :, 0]
