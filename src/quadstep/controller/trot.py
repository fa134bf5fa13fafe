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

Steps 2 to 4 are numba-compiled functions on arrays (`_gait_and_swing`,
`_stance_and_outputs`, and the kernels of gait.py, swing.py and stance.py), cached on disk
like the planner's search: the tick runs 200 times a simulated second, and in numpy it cost
about 0.45 ms (analysis/results/closed_loop_speed.md).
"""

import dataclasses as dc
import math

import numpy as np

from quadstep import aliengo
from quadstep.controller import gait as gait_lib
from quadstep.controller.response import response_step, sanitise_command
from quadstep.controller.gait import jit
from quadstep.controller.stance import distribute_forces_kernel
from quadstep.controller.swing import (_maximum, _py_max, _py_min, raibert_footholds_kernel,
                                       swing_trajectory_kernel)
from quadstep.drake_util import BlockView
from quadstep.interfaces import yaw_of_rotation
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
        # The forward gain by speed (a factor on gain[0]) and the nominal footholds' offsets:
        # None when not configured, so the tick does exactly what it did before they existed.
        self._gain_table = None
        if len(config.forward_gain_speeds_mps):
            self._gain_table = (np.asarray(config.forward_gain_speeds_mps, dtype=float),
                                np.asarray(config.forward_gain_values, dtype=float))
        self._foothold_offsets = None
        if (any(config.foothold_offset_m) or any(config.foothold_offset_per_speed_s)
                or config.stance_length_offset_m):
            self._foothold_offsets = (np.asarray(config.foothold_offset_m, dtype=float),
                                      np.asarray(config.foothold_offset_per_speed_s, dtype=float),
                                      float(config.stance_length_offset_m))
        self.mass = aliengo.TOTAL_MASS_KG
        self.nominal_B_xy = aliengo.STAND_FEET_B[:, :2].copy()
        self.liftoff_force = min(5.0, 0.5 * config.touchdown_force_n)
        # The compiled parts' configuration, as tuples of numbers.
        c = config
        self._swing_parameters = (
            float(c.touchdown_force_n), float(self.liftoff_force), float(c.swing_duration_s),
            float(c.full_stance_duration_s), float(c.max_swing_extension_s), float(self.dt),
            float(c.position_error_limit_m), float(c.raibert_gain_s),
            # (The footholds lead the hips by half this times the reference velocity.)
            float(self.timing.stance_duration_s if c.raibert_feedforward_s is None
                  else 2.0 * c.raibert_feedforward_s),
            float(c.swing_target_below_ground_m),
            float(c.swing_clearance_m), float(c.late_descent_speed_mps),
            2.0)   # an exponent that must reach the compiled code at run time (swing._min_jerk)
        self._stance_parameters = (
            float(c.position_kp), float(c.velocity_kd), float(c.height_kp), float(c.height_kd),
            float(c.stand_height), float(self.mass), float(c.orientation_kp),
            float(c.orientation_kd), float(c.rotational_weight), float(c.force_regularisation),
            float(c.friction_coefficient), float(c.min_normal_force_n),
            bool(c.force_distribution_bounded), float(self.dt),
            bool(c.force_distribution_friction_cone))

    def tick(self, memory, time_s, robot_state, foot_forces, command) -> np.ndarray:
        """The memory after one tick at `time_s` (a new array)."""
        # Performance: steps 2-4 are compiled (numba, cached on disk), the rest is numpy
        # on plain slices of the memory. Every arithmetic operation is the one the plain
        # numpy tick did, in the same order, and the matrix products and solves go to the
        # same BLAS/LAPACK routines, so the outputs are bit for bit the same
        # (tests/test_controller_tick.py pins them).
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
        gain = self.gain
        if self._gain_table is not None:
            gain = gain.copy()
            gain[0] *= float(np.interp(abs(used[0]), *self._gain_table))
        reference = response_step(previous_reference, used * gain, dt,
                                  c.response_time_constant_s, self.accel, c.response_model)
        out[_M["reference"]] = reference
        # The reference's acceleration, fed forward to the trunk (base frame, vx and vy).
        accel_ref_B = (reference - previous_reference) / dt * c.acceleration_feedforward

        # 2-3. Contact, gait, the reference's integration and the swing feet's targets
        # (compiled); the swing legs' inverse kinematics; 4. the stance forces (compiled).
        R_yaw = _rotz(yaw)
        legs, p_des_B, v_des_B, swinging = _gait_and_swing(
            out, float(time_s), forces, p_WF, p_WB, R_WB, w_WB, v_WB, yaw, reference, R_yaw,
            self._nominal_footholds(reference), self._swing_parameters)
        q_swing = (aliengo.leg_inverse_kinematics(p_des_B, legs) if len(legs)
                   else np.zeros((0, 3)))
        _stance_and_outputs(out, state.q_joints, state.v_joints, J, legs, q_swing, v_des_B,
                            swinging, p_WB, R_WB, w_WB, v_WB, p_WF, R_yaw,
                            _rotz(float(out[_YAW_REF])), accel_ref_B, reference,
                            self._stance_parameters)
        return out

    def _nominal_footholds(self, reference) -> np.ndarray:
        if self._foothold_offsets is None:
            return _NOMINAL_B_XY
        return nominal_footholds_B(*self._foothold_offsets, float(reference[0]))


def nominal_footholds_B(offset_m, per_speed_s, stance_length_m, forward_speed_mps) -> np.ndarray:
    """The nominal footholds (4, 2) in the trunk frame, moved by ControllerConfig's
    `foothold_offset_m` + `foothold_offset_per_speed_s` * |forward speed|: [along x, front
    feet outward, rear feet outward], and apart along x by `stance_length_offset_m`."""
    shift = np.asarray(offset_m, dtype=float) + np.asarray(per_speed_s, dtype=float) * abs(
        forward_speed_mps)
    nominal = _NOMINAL_B_XY.copy()
    nominal[:, 0] += shift[0] + stance_length_m * aliengo.FRONT_HIND
    nominal[:, 1] += np.where(aliengo.FRONT_HIND > 0, shift[1], shift[2]) * aliengo.MIRROR
    return nominal


# The memory's fields as slices and scalar indices (the tick's fast access).
_M = TrotMemory.slices
_INITIALISED, _GAIT_MODE, _GAIT_DIAGONAL, _GAIT_MODE_START, _FOOTSTEPS, _YAW_REF, _GROUND_Z, \
    _COMMAND_CLAMPED, _COMMAND_NON_FINITE, _SWING_PHASE = (
        _M[name].start for name in (
            "initialised", "gait_mode", "gait_diagonal", "gait_mode_start", "footsteps",
            "yaw_ref", "ground_z", "command_clamped", "command_non_finite", "swing_phase"))
_P_REF, _FOOT_DOWN, _DOWN_SINCE, _LANDED, _LIFTOFF_W, _TOUCHDOWN_Z, _Q_DESIRED, _V_DESIRED, \
    _TAU = (_M[name].start for name in (
        "p_ref_xy", "foot_down", "down_since", "landed", "liftoff_W", "touchdown_z",
        "q_desired", "v_desired", "tau_feedforward"))
# Constants the compiled code reads (numba freezes global arrays).
_NOMINAL_B_XY = np.ascontiguousarray(aliengo.STAND_FEET_B[:, :2])
_JOINT_LOWER = np.asarray(aliengo.JOINT_LOWER_LIMITS, dtype=float)
_JOINT_UPPER = np.asarray(aliengo.JOINT_UPPER_LIMITS, dtype=float)
_JOINT_VELOCITY = np.asarray(aliengo.JOINT_VELOCITY_LIMITS, dtype=float)
_STAND_ANGLES = np.asarray(aliengo.STAND_JOINT_ANGLES, dtype=float)
_GRAVITY_W = np.array([0.0, 0.0, GRAVITY])


@jit
def _gait_and_swing(out, time_s, forces, p_WF, p_WB, R_WB, w_WB, v_WB, yaw, reference, R_yaw,
                    nominal_B_xy, parameters):
    """Steps 2 and 3 of the tick on `out` (the new memory, updated in place): contact
    hysteresis, the gait, the reference twist's integration and the swing feet's targets
    (Raibert footholds about `nominal_B_xy` (4, 2), trunk frame).
    Returns (swing legs (k,), their targets p_des_B (k, 3) and v_des_B (k, 3) in the trunk
    frame, swinging (4,) bools)."""
    (touchdown_force_n, liftoff_force, swing_duration_s, full_stance_duration_s,
     max_swing_extension_s, dt, position_error_limit_m, raibert_gain_s, stance_duration_s,
     swing_target_below_ground_m, swing_clearance_m, late_descent_speed_mps, two) = parameters
    # 2. Contact (hysteresis) and gait.
    down = np.empty(4, dtype=np.bool_)
    firmly_down = np.empty(4, dtype=np.bool_)
    for leg in range(4):
        was_down = out[_FOOT_DOWN + leg] > 0.5
        now_down = (forces[leg] >= touchdown_force_n) or (was_down and forces[leg] > liftoff_force)
        if now_down and not was_down:
            out[_DOWN_SINCE + leg] = time_s
        out[_FOOT_DOWN + leg] = 1.0 if now_down else 0.0
        down[leg] = now_down
        # Down for a while (not a bounce off an edge): what lets the next diagonal lift.
        firmly_down[leg] = now_down and (time_s - out[_DOWN_SINCE + leg] >= FIRM_CONTACT_S - 1e-9)
    mode, diagonal = int(out[_GAIT_MODE]), int(out[_GAIT_DIAGONAL])
    mode_start, footsteps = out[_GAIT_MODE_START], int(out[_FOOTSTEPS])
    landed = np.empty(4, dtype=np.bool_)
    for leg in range(4):
        landed[leg] = out[_LANDED + leg] > 0.5
    if mode == gait_lib.SWING:
        s_now = gait_lib.swing_phase_kernel(mode, mode_start, time_s, swing_duration_s)
        for leg in range(4):
            landed[leg] = landed[leg] or (down[leg] and s_now > 0.5
                                          and gait_lib.DIAGONAL_MASK_ARRAY[diagonal, leg])
    # A swing foot that touched down counts as down for ending its swing, but the next
    # diagonal lifts only once all four feet carry load now (a foot that touched a riser
    # and slid off must get back to the ground first).
    feet_down = (down | landed) if mode == gait_lib.SWING else firmly_down
    new_mode, new_diagonal, new_start, new_footsteps = gait_lib.gait_step_kernel(
        mode, diagonal, mode_start, footsteps, time_s, feet_down, swing_duration_s,
        full_stance_duration_s, max_swing_extension_s)
    if new_mode != mode:
        for leg in range(4):
            if gait_lib.DIAGONAL_MASK_ARRAY[new_diagonal, leg]:
                if new_mode == gait_lib.SWING:
                    for k in range(3):
                        out[_LIFTOFF_W + 3 * leg + k] = p_WF[leg, k]
                else:
                    out[_TOUCHDOWN_Z + leg] = p_WF[leg, 2]
        if new_mode != gait_lib.SWING:
            out[_GROUND_Z] = np.mean(out[_TOUCHDOWN_Z:_TOUCHDOWN_Z + 4]) - aliengo.FOOT_RADIUS_M
        landed[:] = False
    out[_GAIT_MODE] = new_mode
    out[_GAIT_DIAGONAL] = new_diagonal
    out[_GAIT_MODE_START] = new_start
    out[_FOOTSTEPS] = new_footsteps
    swinging = np.zeros(4, dtype=np.bool_)
    for leg in range(4):
        out[_LANDED + leg] = 1.0 if landed[leg] else 0.0
        if new_mode == gait_lib.SWING:
            swinging[leg] = gait_lib.DIAGONAL_MASK_ARRAY[new_diagonal, leg] and not landed[leg]
    s = gait_lib.swing_phase_kernel(new_mode, new_start, time_s + 0.5 * dt, swing_duration_s)
    out[_SWING_PHASE] = s

    # Reference twist and the integrated position reference (integral on velocity).
    v_ref_W = R_yaw @ np.array([reference[0], reference[1], 0.0])
    limit = position_error_limit_m
    for k in range(2):
        p_ref = out[_P_REF + k] + v_ref_W[k] * dt
        out[_P_REF + k] = p_WB[k] + _py_min(_py_max(p_ref - p_WB[k], -limit), limit)
    yaw_ref = out[_YAW_REF] + reference[2] * dt
    out[_YAW_REF] = yaw + _py_min(_py_max(_wrap(yaw_ref - yaw), -0.3), 0.3)
    ground_z = out[_GROUND_Z]

    # 3. Swing feet: footholds, trajectories, and targets in the trunk frame.
    legs = np.flatnonzero(swinging)
    n = len(legs)
    if n == 0:
        return legs, np.zeros((0, 3)), np.zeros((0, 3)), swinging
    time_to_touchdown = _py_max(0.0, (1.0 - s) * swing_duration_s)
    footholds = raibert_footholds_kernel(
        p_WB[0], p_WB[1], yaw, v_WB[0], v_WB[1], v_ref_W[0], v_ref_W[1], reference[2],
        nominal_B_xy[legs], np.full(n, time_to_touchdown), stance_duration_s, raibert_gain_s)
    target = np.empty((n, 3))
    liftoff = np.empty((n, 3))
    for i in range(n):
        target[i, 0], target[i, 1] = footholds[i, 0], footholds[i, 1]
        target[i, 2] = ground_z + aliengo.FOOT_RADIUS_M - swing_target_below_ground_m
        for k in range(3):
            liftoff[i, k] = out[_LIFTOFF_W + 3 * legs[i] + k]
    p_sw, v_sw = swing_trajectory_kernel(s, swing_duration_s, liftoff, target,
                                         swing_clearance_m, late_descent_speed_mps, two)
    p_des_B = (p_sw - p_WB) @ R_WB
    w_B = R_WB.T @ w_WB
    v_des_B = (v_sw - v_WB) @ R_WB
    for i in range(n):   # - w_B x p_des_B
        a, b = w_B, p_des_B[i]
        v_des_B[i, 0] = v_des_B[i, 0] - (a[1] * b[2] - a[2] * b[1])
        v_des_B[i, 1] = v_des_B[i, 1] - (a[2] * b[0] - a[0] * b[2])
        v_des_B[i, 2] = v_des_B[i, 2] - (a[0] * b[1] - a[1] * b[0])
    return legs, p_des_B, v_des_B, swinging


@jit
def _stance_and_outputs(out, q_joints, v_joints, J, legs, q_swing, v_des_B, swinging, p_WB,
                        R_WB, w_WB, v_WB, p_WF, R_yaw, R_yaw_ref, accel_ref_B, reference,
                        parameters):
    """Step 4 of the tick and its outputs, written into `out`: the swing legs' joint
    targets, the stance feet's forces (the trunk wrench of the PD on height, attitude and
    the position reference) mapped to torques, the limits."""
    (position_kp, velocity_kd, height_kp, height_kd, stand_height, mass, orientation_kp,
     orientation_kd, rotational_weight, force_regularisation, friction_coefficient,
     min_normal_force_n, force_distribution_bounded, dt, friction_cone) = parameters
    q_des = q_joints.copy().reshape(4, 3)
    v_des = np.zeros((4, 3))
    tau = np.zeros((4, 3))
    for i in range(len(legs)):
        q_des[legs[i]] = q_swing[i]
    if len(legs):
        rates = _solve_legs(J[legs], v_des_B)
        for i in range(len(legs)):
            v_des[legs[i]] = rates[i]

    # 4. Stance feet: trunk wrench -> foot forces -> joint torques.
    ground_z = out[_GROUND_Z]
    accel_ff = np.ascontiguousarray(R_yaw[:2, :2]) @ accel_ref_B[:2]
    v_ref_W = R_yaw @ np.array([reference[0], reference[1], 0.0])
    a = np.empty(3)
    for k in range(2):
        a[k] = (position_kp * (out[_P_REF + k] - p_WB[k])
                + velocity_kd * (v_ref_W[k] - v_WB[k]) + accel_ff[k])
    a[2] = height_kp * (ground_z + stand_height - p_WB[2]) - height_kd * v_WB[2]
    force = mass * (a + _GRAVITY_W)
    R_err = R_yaw_ref @ R_WB.T
    e_W = 0.5 * np.array([R_err[2, 1] - R_err[1, 2], R_err[0, 2] - R_err[2, 0],
                          R_err[1, 0] - R_err[0, 1]])
    alpha = orientation_kp * e_W + orientation_kd * (np.array([0.0, 0.0, reference[2]]) - w_WB)
    moment = R_WB @ (BODY_INERTIA_B @ (R_WB.T @ alpha))
    wrench = np.empty(6)
    wrench[:3] = force
    wrench[3:] = moment
    stance = ~swinging
    f_W = distribute_forces_kernel(p_WF - p_WB, stance, wrench, rotational_weight,
                                   force_regularisation, friction_coefficient,
                                   min_normal_force_n, force_distribution_bounded,
                                   friction_cone)
    f_B = f_W @ R_WB                       # (4, 3) forces in the trunk frame
    # tau = -J^T f on the stance legs; their PD targets follow the measured motion (the
    # force distribution does the work; the PD only damps within a control period).
    v_joints = v_joints.reshape(4, 3)
    for leg in range(4):
        if stance[leg]:
            tau[leg] = -(f_B[leg:leg + 1] @ J[leg])[0]
            v_des[leg] = v_joints[leg]
            q_des[leg] = q_des[leg] + 0.5 * dt * v_joints[leg]

    q_flat = q_des.reshape(12)
    v_flat = v_des.reshape(12)
    tau_flat = tau.reshape(12)
    for k in range(12):
        q_flat[k] = _minimum(_maximum(q_flat[k], _JOINT_LOWER[k]), _JOINT_UPPER[k])
        v_flat[k] = _minimum(_maximum(v_flat[k], -_JOINT_VELOCITY[k]), _JOINT_VELOCITY[k])
    if not np.isfinite(q_flat.sum() + v_flat.sum() + tau_flat.sum()):
        # A broken state (never from a finite one): hold the stand pose, no torque.
        q_flat, v_flat, tau_flat = _STAND_ANGLES.copy(), np.zeros(12), np.zeros(12)
    out[_Q_DESIRED:_Q_DESIRED + 12] = q_flat
    out[_V_DESIRED:_V_DESIRED + 12] = v_flat
    out[_TAU:_TAU + 12] = tau_flat


@jit
def _minimum(a, b):
    """np.minimum of two floats (NaN if either is)."""
    return a if (a <= b or a != a) else b


@jit
def _wrap(angle):
    """quadstep.interfaces.wrap_angle of a float (the same operations)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


@jit
def _solve_legs(J, v):
    """Joint rates (n, 3) with J q_dot = v per leg (damped if a knee is straight)."""
    n = J.shape[0]
    out = np.empty((n, 3))
    singular = False
    for i in range(n):
        try:
            out[i] = np.linalg.solve(J[i], v[i])
        except Exception:
            singular = True
    if singular:
        for i in range(n):
            A = J[i] @ J[i].T
            for k in range(3):
                A[k, k] += 1e-6
            out[i] = J[i].T @ np.linalg.solve(A, v[i])
    return out
