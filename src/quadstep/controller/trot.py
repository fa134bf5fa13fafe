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
        # Performance: the memory is read and written through plain slices (_M) rather than
        # the TrotMemory view, and scalar work is done on Python floats; every arithmetic
        # operation is the one the numpy version did, in the same order, so the outputs are
        # bit for bit the same (tests/test_controller_tick.py pins them).
        c = self.config
        dt = self.dt
        out = np.array(memory, dtype=float)
        state = self.indices.parse(robot_state)
        p_WB, R_WB, w_WB, v_WB = state.p_WB, state.R_WB, state.w_WB, state.v_WB
        forces = np.asarray(foot_forces, dtype=float)

        # Feet (proprioception: forward kinematics).
        p_BF, J = aliengo.leg_kinematics(state.q_joints)
        p_WF = p_WB + p_BF @ R_WB.T
        yaw = float(yaw_of_rotation(R_WB))

        if out[_INITIALISED] == 0:
            out[_INITIALISED] = 1
            out[_M["p_ref_xy"]] = p_WB[:2]
            out[_YAW_REF] = yaw
            out[_M["touchdown_z"]] = p_WF[:, 2]
            out[_GROUND_Z] = np.mean(p_WF[:, 2]) - aliengo.FOOT_RADIUS_M
            out[_M["liftoff_W"]] = p_WF.ravel()
            out[_GAIT_MODE_START] = time_s
            out[_M["down_since"]] = time_s - FIRM_CONTACT_S

        # 1. Command path.
        used, clamped, non_finite = sanitise_command(command, self.lower, self.upper)
        out[_M["command"]] = used
        out[_COMMAND_CLAMPED] = float(clamped)
        out[_COMMAND_NON_FINITE] = float(non_finite)
        previous_reference = out[_M["reference"]].copy()
        reference = response_step(previous_reference, used * self.gain, dt,
                                  c.response_time_constant_s, self.accel, c.response_model)
        out[_M["reference"]] = reference
        # The reference's acceleration, fed forward to the trunk (base frame, vx and vy).
        accel_ref_B = (reference - previous_reference) / dt * c.acceleration_feedforward

        # 2. Contact (hysteresis) and gait.
        down = out[_M["foot_down"]] > 0.5
        now_down = (forces >= c.touchdown_force_n) | (down & (forces > self.liftoff_force))
        down_since = np.where(now_down & ~down, time_s, out[_M["down_since"]])
        out[_M["down_since"]] = down_since
        down = now_down
        out[_M["foot_down"]] = down
        # Down for a while (not a bounce off an edge): what lets the next diagonal lift.
        firmly_down = down & (time_s - down_since >= FIRM_CONTACT_S - 1e-9)
        before = gait_lib.GaitState(int(out[_GAIT_MODE]), int(out[_GAIT_DIAGONAL]),
                                    float(out[_GAIT_MODE_START]), int(out[_FOOTSTEPS]))
        landed = out[_M["landed"]] > 0.5
        if before.mode == gait_lib.SWING:
            s_now = gait_lib.swing_phase(before, time_s, self.timing)
            landed = landed | (down & (s_now > 0.5) & DIAGONAL_MASKS[before.diagonal])
        # A swing foot that touched down counts as down for ending its swing, but the next
        # diagonal lifts only once all four feet carry load now (a foot that touched a riser
        # and slid off must get back to the ground first).
        feet_down = (down | landed) if before.mode == gait_lib.SWING else firmly_down
        after = gait_lib.gait_step(before, time_s, feet_down, self.timing)
        if after.mode != before.mode:
            legs = DIAGONAL_MASKS[after.diagonal]
            if after.mode == gait_lib.SWING:
                out[_M["liftoff_W"]].reshape(4, 3)[legs] = p_WF[legs]
            else:
                touchdown_z = out[_M["touchdown_z"]]
                touchdown_z[legs] = p_WF[legs, 2]
                out[_GROUND_Z] = np.mean(touchdown_z) - aliengo.FOOT_RADIUS_M
            landed = _NO_LEGS
        out[_GAIT_MODE] = after.mode
        out[_GAIT_DIAGONAL] = after.diagonal
        out[_GAIT_MODE_START] = after.mode_start_s
        out[_FOOTSTEPS] = after.footsteps
        out[_M["landed"]] = landed
        swinging = gait_lib.swing_legs(after) & ~landed
        s = gait_lib.swing_phase(after, time_s + 0.5 * dt, self.timing)
        out[_SWING_PHASE] = s

        # Reference twist and the integrated position reference (integral on velocity).
        # (The clips in scalar math; the rotation stays a numpy product, whose summation
        # order scalar code would not reproduce.)
        ref_x, ref_y, ref_yaw_rate = reference.tolist()
        R_yaw = _rotz(yaw)
        v_ref_x, v_ref_y, _ = (R_yaw @ np.array([ref_x, ref_y, 0.0])).tolist()
        px, py, pz = p_WB.tolist()
        vx, vy, vz = v_WB.tolist()
        limit = c.position_error_limit_m
        p_ref_x, p_ref_y = out[_M["p_ref_xy"]].tolist()
        p_ref_x = px + min(max((p_ref_x + v_ref_x * dt) - px, -limit), limit)
        p_ref_y = py + min(max((p_ref_y + v_ref_y * dt) - py, -limit), limit)
        out[_P_REF_X] = p_ref_x
        out[_P_REF_Y] = p_ref_y
        yaw_ref = float(out[_YAW_REF]) + ref_yaw_rate * dt
        yaw_ref = yaw + min(max(_wrap(yaw_ref - yaw), -0.3), 0.3)
        out[_YAW_REF] = yaw_ref
        ground_z = float(out[_GROUND_Z])

        q_des = state.q_joints.reshape(4, 3).copy()
        v_des = np.zeros((4, 3))
        tau = np.zeros((4, 3))

        # 3. Swing feet.
        if swinging.any():
            legs = np.flatnonzero(swinging)
            time_to_touchdown = max(0.0, (1.0 - s) * c.swing_duration_s)
            footholds = raibert_footholds(
                (px, py), yaw, (vx, vy), (v_ref_x, v_ref_y), ref_yaw_rate, self.nominal_B_xy[legs],
                time_to_touchdown, self.timing.stance_duration_s, c.raibert_gain_s)
            # Keep footholds reachable: within 0.18 m of the nominal foothold at touchdown.
            target = np.empty((len(legs), 3))
            target[:, :2] = footholds
            target[:, 2] = ground_z + aliengo.FOOT_RADIUS_M - c.swing_target_below_ground_m
            liftoff = out[_M["liftoff_W"]].reshape(4, 3)[legs]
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
        a[:2] = (c.position_kp * (np.array([p_ref_x - px, p_ref_y - py]))
                 + c.velocity_kd * (np.array([v_ref_x - vx, v_ref_y - vy]))
                 + (R_yaw[:2, :2] @ accel_ref_B[:2]))
        a[2] = c.height_kp * (ground_z + c.stand_height - pz) - c.height_kd * vz
        force = self.mass * (a + _GRAVITY_W)
        R_err = _rotz(yaw_ref) @ R_WB.T
        e_W = 0.5 * np.array([R_err[2, 1] - R_err[1, 2], R_err[0, 2] - R_err[2, 0],
                              R_err[1, 0] - R_err[0, 1]])
        alpha = c.orientation_kp * e_W + c.orientation_kd * (np.array([0.0, 0.0, ref_yaw_rate])
                                                             - w_WB)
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
        q_des[stance] += 0.5 * dt * v_joints[stance]

        q_flat = np.minimum(np.maximum(q_des.ravel(), aliengo.JOINT_LOWER_LIMITS),
                            aliengo.JOINT_UPPER_LIMITS)
        v_flat = np.minimum(np.maximum(v_des.ravel(), _NEGATIVE_VELOCITY_LIMITS),
                            aliengo.JOINT_VELOCITY_LIMITS)
        tau_flat = tau.ravel()
        if not np.isfinite(q_flat.sum() + v_flat.sum() + tau_flat.sum()):
            # A broken state (never from a finite one): hold the stand pose, no torque.
            q_flat, v_flat, tau_flat = aliengo.STAND_JOINT_ANGLES.copy(), np.zeros(12), np.zeros(12)
        out[_M["q_desired"]] = q_flat
        out[_M["v_desired"]] = v_flat
        out[_M["tau_feedforward"]] = tau_flat
        return out


# The memory's fields as slices and scalar indices (the tick's fast access).
_M = TrotMemory.slices
_INITIALISED, _GAIT_MODE, _GAIT_DIAGONAL, _GAIT_MODE_START, _FOOTSTEPS, _YAW_REF, _GROUND_Z, \
    _COMMAND_CLAMPED, _COMMAND_NON_FINITE, _SWING_PHASE = (
        _M[name].start for name in (
            "initialised", "gait_mode", "gait_diagonal", "gait_mode_start", "footsteps",
            "yaw_ref", "ground_z", "command_clamped", "command_non_finite", "swing_phase"))
_P_REF_X, _P_REF_Y = _M["p_ref_xy"].start, _M["p_ref_xy"].start + 1
_NO_LEGS = np.zeros(4, dtype=bool)
_NO_LEGS.setflags(write=False)
_GRAVITY_W = np.array([0.0, 0.0, GRAVITY])
_NEGATIVE_VELOCITY_LIMITS = -aliengo.JOINT_VELOCITY_LIMITS


def _wrap(angle: float) -> float:
    """quadstep.interfaces.wrap_angle of a Python float (the same operations)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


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
