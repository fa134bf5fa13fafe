"""The robot's high-level state: what the paper's planner reads from Aliengo's API.

`HighLevelState` (quadstep.interfaces, carried as an AbstractValue on the port
"high_level_state") holds the CoM position (world), the CoM velocity (base frame: vx, vy,
yaw rate), the feet relative to the CoM (base frame), the foot contact forces, R_WB, the
current and previous commanded references and the previous CoM velocity.

As on Aliengo, whose state estimator reports the base's position, the "CoM" is the trunk
frame's origin (the whole-body CoM is within about 1 cm of it in the stand pose).
"v_com_prev_B" and "v_ref_prev" are latched at the previous full-stance touchdown: at the
touchdown k (when the planner reads) they hold the values seen at touchdown k - 1. The
latch runs at the sensing period, one period after the detector's edge.

Measurement noise (SensingConfig.position_noise_std, velocity_noise_std; default off) is
drawn from a generator seeded with (seed, tick index): reproducible, no hidden state.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from quadstep import aliengo
from quadstep.drake_util import BlockView
from quadstep.interfaces import HighLevelState, yaw_of_rotation
from quadstep.scenario import SensingConfig

__all__ = ["HighLevelState", "HighLevelStateSystem", "compute_high_level_state",
           "measurement_noise", "rotation_from_quaternion"]

# The latch (discrete state): the last touchdown count seen, the CoM velocity and the
# command at that touchdown, and the same at the touchdown before it.
Latch = BlockView("Latch", [("count", 1), ("v_com_B", 3), ("v_ref", 3),
                            ("v_com_before_B", 3), ("v_ref_before", 3)])


def measurement_noise(config: SensingConfig, seed: int, time_s: float):
    """(position noise (3,), velocity noise (3,)) of the state sampled at time_s: drawn from
    the generator seeded with (seed, sensing tick); zeros where the config turns it off."""
    if config.position_noise_std <= 0 and config.velocity_noise_std <= 0:
        return np.zeros(3), np.zeros(3)
    tick = int(round(time_s / config.sensing_period_s))
    rng = np.random.default_rng([seed, tick])
    return (rng.normal(0.0, config.position_noise_std, 3) * (config.position_noise_std > 0),
            rng.normal(0.0, config.velocity_noise_std, 3) * (config.velocity_noise_std > 0))


def rotation_from_quaternion(quaternion_wxyz) -> np.ndarray:
    # Python floats: the same IEEE operations as on numpy scalars, several times faster.
    w, x, y, z = np.asarray(quaternion_wxyz, dtype=float).tolist()
    n = w * w + x * x + y * y + z * z
    s = 2.0 / n
    return np.array([
        [1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
        [s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)],
        [s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)]])


def compute_high_level_state(time_s, p_WB, quaternion_wxyz, w_WB, v_WB, q_joints, foot_forces,
                             v_ref, v_ref_prev, v_com_prev_B, last_swing_diagonal,
                             position_noise=np.zeros(3), velocity_noise=np.zeros(3)):
    """The HighLevelState of a robot state (plain numpy)."""
    R_WB = rotation_from_quaternion(quaternion_wxyz)
    v_B = R_WB.T @ np.asarray(v_WB, dtype=float)
    w_B = R_WB.T @ np.asarray(w_WB, dtype=float)
    v_com_B = np.array([v_B[0], v_B[1], w_B[2]]) + velocity_noise
    feet = aliengo.leg_forward_kinematics(np.asarray(q_joints, dtype=float).reshape(4, 3))
    return HighLevelState(
        time_s=float(time_s), p_com_W=np.asarray(p_WB, dtype=float) + position_noise,
        yaw=float(yaw_of_rotation(R_WB)), R_WB=R_WB, v_com_B=v_com_B,
        v_com_prev_B=np.array(v_com_prev_B, dtype=float), feet_rel_B=feet,
        foot_forces=np.array(foot_forces, dtype=float), v_ref=np.array(v_ref, dtype=float),
        v_ref_prev=np.array(v_ref_prev, dtype=float),
        last_swing_diagonal=int(last_swing_diagonal))


_LATCH_COUNT = Latch.slices["count"].start


class _LatchArrays:
    """The latch's fields as slices of its vector (a lighter read than the Latch view)."""
    __slots__ = ("count", "v_com_B", "v_ref", "v_com_before_B", "v_ref_before")

    def __init__(self, vector):
        for name in self.__slots__:
            block = Latch.slices[name]
            setattr(self, name, vector[block.start] if name == "count" else vector[block])


class HighLevelStateSystem(LeafSystem):
    """The robot's API state (HighLevelState) from the plant state, forces and command.

    .. pydrake_system::

        name: HighLevelStateSystem
        input_ports:
        - robot_state
        - foot_forces
        - velocity_command
        - touchdown_count
        - last_swing_diagonal
        output_ports:
        - high_level_state
        - v_com_B
        - p_com_W

    Args:
        indices: a quadstep.controller.trot.StateIndices-like object with `quaternion`,
            `position`, `angular`, `linear`, `joint_q` index arrays into robot_state.
        config: the scenario's SensingConfig (noise, period).
        seed: the run's seed (added to config.noise_seed).
    """

    def __init__(self, indices, config: SensingConfig = None, seed: int = 0):
        super().__init__()
        self._config = config or SensingConfig()
        self._indices = indices
        self._seed = int(seed) + int(self._config.noise_seed)
        self._robot_state = self.DeclareVectorInputPort("robot_state", 37)
        self._forces = self.DeclareVectorInputPort("foot_forces", 4)
        self._command = self.DeclareVectorInputPort("velocity_command", 3)
        self._count = self.DeclareVectorInputPort("touchdown_count", 1)
        self._diagonal = self.DeclareVectorInputPort("last_swing_diagonal", 1)
        self._latch = self.DeclareDiscreteState(Latch.size)
        self.DeclarePeriodicDiscreteUpdateEvent(self._config.sensing_period_s, 0.0, self._update)
        self.DeclareAbstractOutputPort("high_level_state", lambda: AbstractValue.Make(HighLevelState()),
                                       self._calc_state)
        self.DeclareVectorOutputPort("v_com_B", 3, self._calc_v_com)
        self.DeclareVectorOutputPort("p_com_W", 3, self._calc_p_com)

    @property
    def config(self) -> SensingConfig:
        """The sensing configuration (noise, period)."""
        return self._config

    @property
    def seed(self) -> int:
        """The noise's seed (the run's seed plus config.noise_seed)."""
        return self._seed

    @property
    def indices(self):
        """The StateIndices into robot_state."""
        return self._indices

    @property
    def has_position_noise(self) -> bool:
        return self._config.position_noise_std > 0

    def state_of_logged(self, time_s: float, robot_state, last_swing_diagonal) -> HighLevelState:
        """The high-level state that the port gave at time_s, from the robot state and the
        last swing diagonal logged then (a run log stores those, not the state itself).

        Every field the robot state decides (position, attitude, velocity, feet; with the
        same noise) is what the port gave; the forces, commands and latched fields are zero.
        """
        i = self._indices
        x = np.asarray(robot_state, dtype=float)
        position_noise, velocity_noise = measurement_noise(self._config, self._seed, time_s)
        zeros = np.zeros(3)
        return compute_high_level_state(
            time_s, x[i.position], x[i.quaternion], x[i.angular], x[i.linear], x[i.joint_q],
            np.zeros(4), zeros, zeros, zeros, last_swing_diagonal, position_noise, velocity_noise)

    def _state(self, context) -> HighLevelState:
        x = self._robot_state.Eval(context)
        i = self._indices
        latch = _LatchArrays(context.get_discrete_state(self._latch).value())
        command = self._command.Eval(context)
        v_ref = np.where(np.isfinite(command), command, 0.0)
        position_noise, velocity_noise = measurement_noise(self._config, self._seed,
                                                            context.get_time())
        # A touchdown that the latch has not seen yet (same-tick updates): its "previous"
        # values are the ones latched at the touchdown before it.
        if self._count.Eval(context)[0] != latch.count:
            v_com_prev, v_ref_prev = latch.v_com_B, latch.v_ref
        else:
            v_com_prev, v_ref_prev = latch.v_com_before_B, latch.v_ref_before
        return compute_high_level_state(
            context.get_time(), x[i.position], x[i.quaternion], x[i.angular], x[i.linear],
            x[i.joint_q], self._forces.Eval(context), v_ref, v_ref_prev, v_com_prev,
            self._diagonal.Eval(context)[0], position_noise, velocity_noise)

    def _calc_state(self, context, output):
        output.set_value(self._state(context))

    def _calc_v_com(self, context, output: BasicVector):
        x = self._robot_state.Eval(context)
        i = self._indices
        R_WB = rotation_from_quaternion(x[i.quaternion])
        v_B = R_WB.T @ x[i.linear]
        w_B = R_WB.T @ x[i.angular]
        output.SetFromVector([v_B[0], v_B[1], w_B[2]])

    def _calc_p_com(self, context, output: BasicVector):
        output.SetFromVector(self._robot_state.Eval(context)[self._indices.position])

    def _update(self, context, discrete_state):
        count = self._count.Eval(context)[0]
        if count == context.get_discrete_state(self._latch).value()[_LATCH_COUNT]:
            return EventStatus.DidNothing()
        latch = Latch(context.get_discrete_state(self._latch).value())
        state = self._state(context)
        new = Latch.Zero()
        new.count = count
        new.v_com_B = state.v_com_B
        new.v_ref = state.v_ref
        new.v_com_before_B = latch.v_com_B
        new.v_ref_before = latch.v_ref
        discrete_state.get_mutable_vector(self._latch).SetFromVector(new[:])
        return EventStatus.Succeeded()
