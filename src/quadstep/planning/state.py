"""The planner's state at a full-stance touchdown: the paper's equation (1).

s_t = (p_com, v_com_B(t), v_com_B(t-1), v_ref(t), v_ref(t-1), feet relative to the CoM),
plus which trot diagonal swings next. The planner keeps the feet in the world frame
(they stay put while in stance) and derives the base-frame relative positions that the
motion models take, with equation (5).
"""

import dataclasses as dc
import math
import typing

import numpy as np

# Feet order everywhere: FL, FR, RL, RR. Diagonal 0 = FL + RR, diagonal 1 = FR + RL.
from quadstep.interfaces import DIAGONAL_FEET, tilt_of_rotation

__all__ = ["DIAGONAL_FEET", "PlannerState", "rotation_2d"]


def rotation_2d(yaw: float) -> np.ndarray:
    """R_WB restricted to the plane: base-frame xy to world-frame xy."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


@dc.dataclass
class PlannerState:
    """One search node's robot state (equation (1) of the paper) at a touchdown.

    Attributes:
        p_com_W: (2,) CoM x, y in the world frame (m).
        yaw: heading of the base in the world frame (rad).
        v_com_B: (3,) CoM velocity (vx, vy, yaw_rate) in the base frame at this touchdown.
        v_com_prev_B: (3,) the same at the previous touchdown.
        v_ref: (3,) the command being executed (sent at the previous touchdown).
        v_ref_prev: (3,) the command before it.
        feet_W: (4, 2) feet x, y in the world frame, order FL, FR, RL, RR.
        next_swing_diagonal: 0 (FL+RR) or 1 (FR+RL): the pair that swings next.
        roll, pitch: the base's tilt at this touchdown (rad; 0 when unknown), for the
            attitude correction of the first footstep (motion_models/attitude.py).
        feet_input_B: (8,) or None: the models' feet input when it is measured: the feet's
            x, y relative to the CoM in the (tilted) base frame, as the footstep data record
            it (HighLevelState.feet_rel_B[:, :2]). None: the planar offsets of feet_W in the
            heading frame, which it equals on a level trunk.
    """
    p_com_W: np.ndarray
    yaw: float
    v_com_B: np.ndarray
    v_com_prev_B: np.ndarray
    v_ref: np.ndarray
    v_ref_prev: np.ndarray
    feet_W: np.ndarray
    next_swing_diagonal: int = 0
    roll: float = 0.0
    pitch: float = 0.0
    feet_input_B: typing.Optional[np.ndarray] = None

    def __post_init__(self):
        self.p_com_W = np.asarray(self.p_com_W, float).reshape(2)
        self.yaw = float(self.yaw)
        self.roll, self.pitch = float(self.roll), float(self.pitch)
        for name in ("v_com_B", "v_com_prev_B", "v_ref", "v_ref_prev"):
            setattr(self, name, np.asarray(getattr(self, name), float).reshape(3))
        self.feet_W = np.asarray(self.feet_W, float).reshape(4, 2)
        if self.feet_input_B is not None:
            self.feet_input_B = np.asarray(self.feet_input_B, float).reshape(8)
        if self.next_swing_diagonal not in (0, 1):
            raise ValueError(f"next_swing_diagonal must be 0 or 1, got {self.next_swing_diagonal}")

    @property
    def feet_rel_B(self) -> np.ndarray:
        """(8,) feet x, y relative to the CoM in the base frame (the models' input):
        feet_input_B when measured, else the planar offsets of feet_W."""
        if self.feet_input_B is not None:
            return self.feet_input_B.copy()
        return ((self.feet_W - self.p_com_W) @ rotation_2d(self.yaw)).reshape(8)

    @classmethod
    def from_feet_rel_B(cls, p_com_W, yaw, feet_rel_B, v_com_B=(0, 0, 0), v_com_prev_B=(0, 0, 0),
                        v_ref=(0, 0, 0), v_ref_prev=(0, 0, 0), next_swing_diagonal=0,
                        roll=0.0, pitch=0.0):
        """A state from feet relative to the CoM in the base frame ((4, 2), (4, 3) or (8,))."""
        feet = np.asarray(feet_rel_B, float)
        feet = feet.reshape(4, -1)[:, :2]
        p = np.asarray(p_com_W, float).reshape(-1)[:2]
        feet_W = p + feet @ rotation_2d(float(yaw)).T
        return cls(p_com_W=p, yaw=yaw, v_com_B=v_com_B, v_com_prev_B=v_com_prev_B, v_ref=v_ref,
                   v_ref_prev=v_ref_prev, feet_W=feet_W, next_swing_diagonal=next_swing_diagonal,
                   roll=roll, pitch=pitch)

    @classmethod
    def from_high_level_state(cls, state) -> "PlannerState":
        """From a HighLevelState (duck-typed: p_com_W, yaw, v_com_B, v_com_prev_B, v_ref,
        v_ref_prev, feet_rel_B (4, 3), last_swing_diagonal (0/1, or -1 unknown: then 0
        swings next), and R_WB (3, 3) if it has one).

        The feet are placed in the world with the base's whole orientation R_WB: feet_rel_B
        is in the tilted base frame, and a trunk rolled or pitched by a few degrees moves a
        foot 0.37 m below it by centimetres across or along (0.37 m * sin(tilt)), which a
        rotation by the yaw alone would put into every predicted foothold. Without R_WB the
        base counts as level (roll and pitch 0).

        The models' input is another matter: they learned from the feet's x, y in the tilted
        base frame (the footstep data's definition), where a roll of the trunk shows as the
        feet's y shifted by 0.37 m * sin(roll), and they read that shift as the sway it
        comes with (the surrogate's FDM: dy about -10 x the feet's summed y). So the state
        keeps those measured offsets as feet_input_B, the start's input; predicted states
        have only planar feet."""
        last = int(getattr(state, "last_swing_diagonal", -1))
        feet_rel_B = np.asarray(state.feet_rel_B, float).reshape(4, -1)
        R_WB = getattr(state, "R_WB", None)
        roll = pitch = 0.0
        if R_WB is not None:
            R_WB = np.asarray(R_WB, float).reshape(3, 3)
            roll, pitch = (float(a) for a in tilt_of_rotation(R_WB))
        feet_input = feet_rel_B[:, :2].reshape(8).copy()
        if R_WB is not None and feet_rel_B.shape[1] == 3:
            # The feet's true horizontal offsets from the CoM, in the heading frame.
            offsets_W = (R_WB @ feet_rel_B.T).T[:, :2]
            feet_rel_B = offsets_W @ rotation_2d(float(state.yaw))
        start = cls.from_feet_rel_B(
            p_com_W=state.p_com_W, yaw=state.yaw, feet_rel_B=feet_rel_B,
            v_com_B=state.v_com_B, v_com_prev_B=state.v_com_prev_B, v_ref=state.v_ref,
            v_ref_prev=state.v_ref_prev, next_swing_diagonal=1 - last if last in (0, 1) else 0,
            roll=roll, pitch=pitch)
        return dc.replace(start, feet_input_B=feet_input)
