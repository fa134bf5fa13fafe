"""The blind baseline: the robot's own controller alone, walking straight at the goal.

It commands a constant forward speed until the CoM reaches the goal's x (within
the goal tolerance), then zero: what an operator would do with a blind robot.
Like the A* planner, it decides at each full-stance touchdown and holds the
command in between, so that commands change only when all four feet are down.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from quadstep.drake_util import DeclareTouchdownTrigger


def blind_command(p_com_W, goal_xy, speed_mps: float, tolerance_m: float) -> np.ndarray:
    """(vx, 0, 0) while the CoM is short of the goal's x by more than the tolerance, else 0."""
    remaining = float(goal_xy[0]) - float(p_com_W[0])
    vx = speed_mps if remaining > tolerance_m else 0.0
    return np.array([vx, 0.0, 0.0])


class BlindPlannerSystem(LeafSystem):
    """Constant forward command, stopped at the goal, updated at full-stance touchdowns.

    .. pydrake_system::

        name: blind_planner
        input_ports:
        - high_level_state
        - goal
        - touchdown_count
        output_ports:
        - velocity_command

    ``touchdown_count`` is the station's count of full-stance touchdowns: the command is
    recomputed when it rises (and at the first update).

    Args:
        speed_mps: the forward command (the contract's default 0.5 m/s).
        tolerance_m: stop once the CoM is within this of the goal's x.
        state_type: a default value of the high-level state port's type.
        period_s: how often the touchdown count is looked at.
    """

    def __init__(self, speed_mps: float = 0.5, tolerance_m: float = 0.05, state_type=None,
                 period_s: float = 0.002):
        super().__init__()
        self._speed_mps = float(speed_mps)
        self._tolerance_m = float(tolerance_m)
        self._state_port = self.DeclareAbstractInputPort(
            "high_level_state", AbstractValue.Make(state_type))
        self._goal_port = self.DeclareVectorInputPort("goal", 2)
        # (vx, vy, yaw_rate): the command decided at the last touchdown.
        self._command = self.DeclareDiscreteState(3)
        DeclareTouchdownTrigger(self, period_s, self._decide)
        self.DeclareVectorOutputPort(
            "velocity_command", 3, self._calc_velocity_command,
            prerequisites_of_calc={self.discrete_state_ticket(self._command)})

    def _decide(self, context, discrete_state) -> bool:
        state = self._state_port.Eval(context)
        command = blind_command(state.p_com_W, self._goal_port.Eval(context), self._speed_mps,
                                self._tolerance_m)
        discrete_state.get_mutable_vector(self._command).SetFromVector(command)
        return True

    def _calc_velocity_command(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._command).value())
