"""The black-box controller surrogate as a Drake LeafSystem (a thin wrapper of trot.py)."""

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from quadstep.controller.trot import StateIndices, TrotController, TrotMemory, default_memory
from quadstep.scenario import ControllerConfig


class ControllerSurrogate(LeafSystem):
    """A blind velocity-tracking trot controller, like Aliengo's sport mode.

    .. pydrake_system::

        name: ControllerSurrogate
        input_ports:
        - velocity_command
        - robot_state
        - foot_forces
        output_ports:
        - desired_state
        - feedforward_torque
        - reference_velocity
        - clamped_command
        - command_status
        - gait_state

    ``velocity_command`` (vx, vy, yaw_rate) in the base frame; ``robot_state`` the plant's
    state of the robot (proprioception; the controller never sees the terrain);
    ``foot_forces`` (4) the foot contact force magnitudes (FL, FR, RL, RR).
    ``desired_state`` (24: 12 joint angles then 12 rates, JOINT_NAMES order) feeds the
    plant's PD actuators and ``feedforward_torque`` (12) its actuation input.
    ``reference_velocity`` (3) is the command after the response model;
    ``clamped_command`` (3) the command after clamping to the range (zeros for a NaN/inf
    command); ``command_status`` (2) = (clamped, non-finite) flags;
    ``gait_state`` (4) = (mode 0 full stance / 1 swing, diagonal, swing phase, footsteps).

    All the controller's memory is one discrete state vector updated every
    ``config.control_period_s``; the outputs are slices of it.

    Args:
        config: the scenario's ControllerConfig.
        indices: a StateIndices for robot_state (StateIndices.from_plant(plant, robot)).
    """

    def __init__(self, config: ControllerConfig = None, indices: StateIndices = None):
        super().__init__()
        self._controller = TrotController(config or ControllerConfig(), indices)
        period = self._controller.dt
        self._command = self.DeclareVectorInputPort("velocity_command", 3)
        self._robot_state = self.DeclareVectorInputPort("robot_state", 37)
        self._forces = self.DeclareVectorInputPort("foot_forces", 4)
        self._memory = self.DeclareDiscreteState(default_memory())
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        ticket = {self.discrete_state_ticket(self._memory)}
        every = np.arange(TrotMemory.size)
        for name, fields in (("desired_state", ("q_desired", "v_desired")),
                             ("feedforward_torque", ("tau_feedforward",)),
                             ("reference_velocity", ("reference",)),
                             ("clamped_command", ("command",)),
                             ("command_status", ("command_clamped", "command_non_finite")),
                             ("gait_state", ("gait_mode", "gait_diagonal", "swing_phase",
                                             "footsteps"))):
            index = np.concatenate([every[TrotMemory.slices[field]] for field in fields])
            self.DeclareVectorOutputPort(name, len(index), self._make_calc(index),
                                         prerequisites_of_calc=ticket)

    def _make_calc(self, index):
        def calc(context, output: BasicVector):
            output.SetFromVector(context.get_discrete_state(self._memory).value()[index])
        return calc

    def _update(self, context, discrete_state):
        memory = context.get_discrete_state(self._memory).value()
        new = self._controller.tick(memory, context.get_time(), self._robot_state.Eval(context),
                                    self._forces.Eval(context), self._command.Eval(context))
        discrete_state.get_mutable_vector(self._memory).SetFromVector(new)
        return EventStatus.Succeeded()
