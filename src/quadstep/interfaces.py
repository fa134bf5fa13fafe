"""The contract between the robot and the planner: what travels on the station's ports.

The robot side (`station.py`, `sensing/`, `controller/`) produces these values and the
planner side (`planning/`, `perception/`, `motion_models/`) consumes them; both import
them from here and from nowhere else, so that a log-replay station or a real robot's
interface can stand in for the simulated one (see `quadstep.station`).

Plain numpy: the planner core imports this module without pydrake.
"""

import dataclasses as dc

import numpy as np

# Feet order everywhere: FL, FR, RL, RR.
FEET = ("FL", "FR", "RL", "RR")
# The trot's diagonals, the one encoding: diagonal 0 = FL + RR, diagonal 1 = FR + RL.
DIAGONAL_FEET = np.array([[0, 3], [1, 2]])
DIAGONAL_FEET.setflags(write=False)
# The same, read the other way: the diagonal of each foot, and each diagonal's feet as a mask.
DIAGONAL_OF_FOOT = np.zeros(4, dtype=int)
DIAGONAL_OF_FOOT[DIAGONAL_FEET[1]] = 1
DIAGONAL_OF_FOOT.setflags(write=False)
DIAGONAL_MASKS = tuple(np.isin(np.arange(4), pair) for pair in DIAGONAL_FEET)
for _mask in DIAGONAL_MASKS:
    _mask.setflags(write=False)
del _mask


@dc.dataclass
class HighLevelState:
    """The robot's state as its API reports it (Aliengo's high-level state).

    The "CoM" is the trunk frame's origin, as on Aliengo, whose state estimator reports
    the base's position. `v_com_prev_B` and `v_ref_prev` hold the values at the
    previous full-stance touchdown (the planner reads at touchdowns).

    Attributes:
        time_s: when the state was sampled (s).
        p_com_W: (3,) CoM position in the world frame (m).
        yaw: heading of the base in the world frame (rad).
        R_WB: (3, 3) orientation of the base in the world frame.
        v_com_B: (3,) CoM velocity in the base frame: vx, vy (m/s), yaw rate (rad/s).
        v_com_prev_B: (3,) the same at the previous touchdown.
        feet_rel_B: (4, 3) feet relative to the CoM in the base frame (m), FEET order.
        foot_forces: (4,) contact force magnitude of each foot (N), FEET order.
        v_ref: (3,) the velocity command being executed (vx, vy, yaw rate), base frame.
        v_ref_prev: (3,) the command in effect at the previous touchdown.
        last_swing_diagonal: the diagonal (DIAGONAL_FEET) that swung last; -1 before the
            first footstep.
    """
    time_s: float = 0.0
    p_com_W: np.ndarray = dc.field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0
    R_WB: np.ndarray = dc.field(default_factory=lambda: np.eye(3))
    v_com_B: np.ndarray = dc.field(default_factory=lambda: np.zeros(3))
    v_com_prev_B: np.ndarray = dc.field(default_factory=lambda: np.zeros(3))
    feet_rel_B: np.ndarray = dc.field(default_factory=lambda: np.zeros((4, 3)))
    foot_forces: np.ndarray = dc.field(default_factory=lambda: np.zeros(4))
    v_ref: np.ndarray = dc.field(default_factory=lambda: np.zeros(3))
    v_ref_prev: np.ndarray = dc.field(default_factory=lambda: np.zeros(3))
    last_swing_diagonal: int = -1


# The angle conventions of the contract (HighLevelState.yaw is yaw_of_rotation(R_WB)).
def wrap_angle(angle):
    """The angle (rad, scalar or array) wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def yaw_of_rotation(R):
    """Yaw (rad) of a rotation matrix (3, 3), or of a stack (..., 3, 3): atan2(R10, R00)."""
    R = np.asarray(R)
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def tilt_of_rotation(R):
    """(roll, pitch) (rad) of a rotation matrix (3, 3), as (2,), or of a stack (..., 3, 3),
    as (..., 2): the base's tilt about its heading frame's x and y axes (the Z-Y-X Euler
    angles' last two): roll = atan2(R21, R22), pitch = -asin(R20)."""
    R = np.asarray(R, float)
    return np.stack([np.arctan2(R[..., 2, 1], R[..., 2, 2]),
                     -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))], axis=-1)
