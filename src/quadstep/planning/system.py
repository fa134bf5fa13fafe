"""PlannerSystem: the A* footstep planner as a Drake LeafSystem, replanning at touchdowns."""

import dataclasses as dc
import gc
import warnings

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from quadstep.drake_util import DeclareTouchdownTrigger
from quadstep.interfaces import HighLevelState
from quadstep.perception.grid import FootCostmap, GridGeometry
from quadstep.planning.actions import action_set_from_config
from quadstep.planning.astar import AStarPlanner, Plan
from quadstep.planning.state import PlannerState


def progress_step(best_m, since_s, distance_m, time_s, distance_step_m, timeout_s):
    """The progress check at one replan: (best distance, time it was set, stuck?).

    The best distance to the goal is replaced (and its clock restarted) by one at least
    `distance_step_m` nearer (or half the best, near the goal), or by the first one;
    `stuck` when the clock has run longer than `timeout_s` (0: never).
    """
    if not np.isfinite(best_m) or distance_m <= best_m - min(distance_step_m, 0.5 * best_m):
        best_m, since_s = distance_m, time_s
    stuck = timeout_s > 0 and time_s - since_s > timeout_s
    return best_m, since_s, stuck


def _default_costmap_value():
    return FootCostmap(GridGeometry((0.0, 0.0), 0.02, (1, 1)), np.full((1, 1), np.nan),
                       np.zeros((1, 1), bool), np.ones((1, 1), bool), np.zeros((1, 1)))


class PlannerSystem(LeafSystem):
    """Replans with `astar_plan` at each full-stance touchdown; holds the first command.

    .. pydrake_system::

        name: planner
        input_ports:
        - high_level_state
        - foot_costmap
        - goal
        - touchdown_count
        output_ports:
        - velocity_command
        - plan

    ``high_level_state`` is a HighLevelState (AbstractValue; read by duck typing:
    p_com_W, yaw, v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B,
    last_swing_diagonal), ``foot_costmap`` a FootCostmap (AbstractValue), ``goal`` the
    CoM goal (x, y) in the world, ``touchdown_count`` the station's count of full-stance
    touchdowns: the planner replans whenever it has risen since the last replan, and at
    its first update. A periodic unrestricted update (every ``config.poll_period_s``)
    looks at the count; between touchdowns it does nothing. Until the high-level state
    holds feet (all zero: no sample yet) it does not plan.

    ``plan`` is the latest Plan (the system's abstract state) with its predicted
    footholds, status, planning time, ``replan_index`` (1, 2, ...; 0 before the first)
    and ``time_s``. ``velocity_command`` is (vx, vy, yaw_rate), base frame: the plan's
    first command (zero before the first plan, when no safe step exists, and at the goal).

    Args:
        models: a MotionModelSet.
        config: a PlannerConfig.
        goal_tolerance_m: the goal's radius (the scenario's goal_tolerance).
        d_max_m: the foot term's margin (the scenario's costmap.d_max).
        state_type: a default value for the high-level state port (default HighLevelState()).
        costmap_type: a default value for the costmap port (default: a 1-cell FootCostmap).
    """

    def __init__(self, models, config, goal_tolerance_m: float = 0.05, d_max_m: float = 0.12,
                 state_type=None, costmap_type=None):
        super().__init__()
        actions = action_set_from_config(config)
        untrained = set(getattr(models, "untrained_inputs", ()))
        if not actions.forward_only and untrained & {"v_ref_vy_mps", "v_ref_yaw_rate_radps"}:
            warnings.warn("PlannerSystem: the action set has lateral or yaw-rate commands that "
                          f"the motion models were never fitted on ({sorted(untrained)}): they "
                          "are predicted as if they were 0", stacklevel=2)
        # The search, set up once (the model set's terrain correction unless the config
        # turns it off). It holds no changing state: that is all in the Context.
        self._planner = AStarPlanner(
            models, config, goal_tolerance_m=float(goal_tolerance_m), d_max_m=float(d_max_m),
            actions=actions,
            terrain=getattr(models, "terrain", None) if config.terrain_correction else None,
            attitude=getattr(models, "attitude", None) if config.attitude_correction else None,
            start_correction=(getattr(models, "start", None) if config.start_correction
                              else None))
        self._state_port = self.DeclareAbstractInputPort(
            "high_level_state", AbstractValue.Make(
                state_type if state_type is not None else HighLevelState()))
        self._costmap_port = self.DeclareAbstractInputPort(
            "foot_costmap", AbstractValue.Make(
                costmap_type if costmap_type is not None else _default_costmap_value()))
        self._goal_port = self.DeclareVectorInputPort("goal", 2)
        self._plan_index = self.DeclareAbstractState(AbstractValue.Make(Plan.empty()))
        # Progress: [best distance to the goal (inf: none yet), time it was set (s)].
        self._no_progress_timeout_s = float(config.no_progress_timeout_s)
        self._no_progress_distance_m = float(config.no_progress_distance_m)
        self._escape_after_s = float(config.escape_after_s)
        self._progress_index = self.DeclareDiscreteState(np.array([np.inf, 0.0]))
        DeclareTouchdownTrigger(self, float(config.poll_period_s), self._replan,
                                unrestricted=True)
        self.DeclareVectorOutputPort(
            "velocity_command", 3, self._calc_velocity_command,
            prerequisites_of_calc={self.abstract_state_ticket(self._plan_index)})
        self.DeclareStateOutputPort("plan", self._plan_index)

    def _replan(self, context, state) -> bool:
        robot = self._state_port.Eval(context)
        if not np.any(np.asarray(robot.feet_rel_B, float).reshape(4, -1)[:, :2]):
            # No robot state yet (the sensing system's first sample is still to come):
            # keep the stop and look again at the next update.
            return False
        previous = context.get_abstract_state(int(self._plan_index)).get_value()
        now = float(context.get_time())
        best, since = context.get_discrete_state(self._progress_index).value()
        distance = float(np.linalg.norm(np.asarray(robot.p_com_W, float)[:2]
                                        - self._goal_port.Eval(context)))
        best, since, stuck = progress_step(best, since, distance, now,
                                           self._no_progress_distance_m,
                                           self._no_progress_timeout_s)
        state.get_mutable_discrete_state(self._progress_index).set_value([best, since])
        escape = self._escape_after_s > 0 and now - since > self._escape_after_s
        # The rest of the plan being executed (its first footstep has just been taken).
        plan = (Plan.empty("no_progress") if stuck
                else self.plan(context, escape, previous.commands[1:]))
        plan = dc.replace(plan, replan_index=previous.replan_index + 1, time_s=now)
        state.get_mutable_abstract_state(int(self._plan_index)).set_value(plan)
        return True

    @property
    def planner(self) -> AStarPlanner:
        """The search this system runs (its settings, action set and terrain correction)."""
        return self._planner

    def plan(self, context, escape: bool = False, previous=None) -> Plan:
        """One search from the inputs in `context` (what a replan computes); with `escape`,
        the escape search; `previous`: the previous plan's commands for this plan's
        footsteps (AStarPlanner.plan)."""
        start = PlannerState.from_high_level_state(self._state_port.Eval(context))
        # The cyclic garbage collector is paused during the search (and restored, also on
        # an error): a collection triggered by the search's allocations can take 10 ms with
        # many live objects in the process, inside a replan; the search leaves no cycles.
        gc_was_enabled = gc.isenabled()
        gc.disable()
        try:
            return self._planner.plan(start, self._goal_port.Eval(context),
                                      self._costmap_port.Eval(context), escape, previous)
        finally:
            if gc_was_enabled:
                gc.enable()

    def _calc_velocity_command(self, context, output: BasicVector):
        plan = context.get_abstract_state(int(self._plan_index)).get_value()
        output.SetFromVector(plan.first_command)
