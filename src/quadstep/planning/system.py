"""PlannerSystem: the A* footstep planner as a Drake LeafSystem, replanning at touchdowns."""

import dataclasses
import math
import warnings

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from quadstep.planning.actions import action_set_from_config
from quadstep.planning.astar import Plan, astar_plan
from quadstep.planning.state import PlannerState


def _default_state_value():
    try:
        from quadstep.sensing.high_level_state import HighLevelState
        return HighLevelState()
    except ImportError:  # pragma: no cover
        return None


def _default_costmap_value():
    try:
        from quadstep.perception.grid import FootCostmap, GridGeometry
    except ImportError:  # pragma: no cover
        return None
    return FootCostmap(GridGeometry((0.0, 0.0), 0.02, (1, 1)), np.full((1, 1), np.nan),
                       np.zeros((1, 1), bool), np.ones((1, 1), bool), np.zeros((1, 1)))


class PlannerSystem(LeafSystem):
    """Replans with `astar_plan` at each rising edge of full stance; holds the first command.

    .. pydrake_system::

        name: planner
        input_ports:
        - high_level_state
        - foot_costmap
        - goal
        - full_stance
        output_ports:
        - velocity_command
        - plan

    ``high_level_state`` is a HighLevelState (AbstractValue; read by duck typing:
    p_com_W, yaw, v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B,
    last_swing_diagonal), ``foot_costmap`` a FootCostmap (AbstractValue), ``goal`` the
    CoM goal (x, y) in the world, ``full_stance`` either the stance detector's 0/1
    full-stance flag or its touchdown count: the planner replans whenever the value rises
    above the last one seen (a 0 -> 1 edge or a count increment), and at its first update.
    A periodic unrestricted update (every ``config.poll_period_s``) looks at the input;
    between edges it returns DidNothing. The command and the plan are Context state.
    Until the high-level state holds feet (all zero: no sample yet) it does not plan.

    ``velocity_command`` is (vx, vy, yaw_rate), base frame: the first command of the
    latest plan (zero before the first plan, when no safe step exists, and at the goal).
    ``plan`` is the latest Plan (AbstractValue) with its predicted footholds, status,
    planning time, ``replan_index`` (1, 2, ...) and ``time_s``.

    Args:
        models: a MotionModelSet (linearised once here when it is affine).
        config: a PlannerConfig.
        goal_tolerance_m: the goal's radius (the scenario's goal_tolerance).
        d_max_m: the foot term's margin (the scenario's costmap.d_max).
        state_type: a default value for the high-level state port (default HighLevelState()).
        costmap_type: a default value for the costmap port (default: a 1-cell FootCostmap).
    """

    def __init__(self, models, config, goal_tolerance_m: float = 0.05, d_max_m: float = 0.12,
                 state_type=None, costmap_type=None):
        super().__init__()
        self._models = models
        self._config = config
        # The model set's terrain correction, unless the config turns it off.
        self._terrain = getattr(models, "terrain", None) if config.terrain_correction else None
        self._actions = action_set_from_config(config)
        untrained = set(getattr(models, "untrained_inputs", ()))
        if not self._actions.forward_only and untrained & {"v_ref_vy_mps", "v_ref_yaw_rate_radps"}:
            warnings.warn("PlannerSystem: the action set has lateral or yaw-rate commands that "
                          f"the motion models were never fitted on ({sorted(untrained)}): they "
                          "are predicted as if they were 0", stacklevel=2)
        self._goal_tolerance_m = float(goal_tolerance_m)
        self._d_max_m = float(d_max_m)
        self._state_port = self.DeclareAbstractInputPort(
            "high_level_state", AbstractValue.Make(
                state_type if state_type is not None else _default_state_value()))
        self._costmap_port = self.DeclareAbstractInputPort(
            "foot_costmap", AbstractValue.Make(
                costmap_type if costmap_type is not None else _default_costmap_value()))
        self._goal_port = self.DeclareVectorInputPort("goal", 2)
        self._edge_port = self.DeclareVectorInputPort("full_stance", 1)
        # [vx, vy, yaw_rate, last full_stance value seen (-inf: none yet), replans]
        self._memory = self.DeclareDiscreteState(np.array([0.0, 0.0, 0.0, -math.inf, 0.0]))
        self._plan_index = self.DeclareAbstractState(AbstractValue.Make(Plan.empty()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            float(config.poll_period_s), 0.0, self._update)
        self.DeclareVectorOutputPort(
            "velocity_command", 3, self._calc_velocity_command,
            prerequisites_of_calc={self.discrete_state_ticket(self._memory)})
        self.DeclareAbstractOutputPort(
            "plan", lambda: AbstractValue.Make(Plan.empty()), self._calc_plan,
            prerequisites_of_calc={self.abstract_state_ticket(self._plan_index)})

    def _update(self, context, state):
        memory = context.get_discrete_state(self._memory).value()
        value = float(self._edge_port.Eval(context)[0])
        if value == memory[3]:
            return EventStatus.DidNothing()
        new_memory = memory.copy()
        new_memory[3] = value
        if value > memory[3]:
            robot = self._state_port.Eval(context)
            if not np.any(np.asarray(robot.feet_rel_B, float).reshape(4, -1)[:, :2]):
                # No robot state yet (the sensing system's first sample is still to come):
                # keep the stop and look again at the next update.
                return EventStatus.DidNothing()
            plan = dataclasses.replace(self.plan(context), replan_index=int(memory[4]) + 1,
                                       time_s=float(context.get_time()))
            new_memory[:3] = plan.first_command
            new_memory[4] = plan.replan_index
            state.get_mutable_abstract_state(int(self._plan_index)).set_value(plan)
        state.get_mutable_discrete_state(self._memory).SetFromVector(new_memory)
        return EventStatus.Succeeded()

    def plan(self, context) -> Plan:
        """One search from the inputs in `context` (what a replan computes)."""
        start = PlannerState.from_high_level_state(self._state_port.Eval(context))
        return astar_plan(start, self._goal_port.Eval(context), self._models,
                          self._costmap_port.Eval(context), self._config,
                          goal_tolerance_m=self._goal_tolerance_m, d_max_m=self._d_max_m,
                          actions=self._actions, terrain=self._terrain)

    def _calc_velocity_command(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._memory).value()[:3])

    def _calc_plan(self, context, output):
        output.set_value(context.get_abstract_state(int(self._plan_index)).get_value())
