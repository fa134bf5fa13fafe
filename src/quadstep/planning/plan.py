"""The planner's result: `Plan`, an immutable value."""

import dataclasses as dc
import math

import numpy as np

STATUSES = ("goal", "horizon", "time_budget", "exhausted", "no_safe_step", "no_progress")
# Plan.status_code: 0 for "none" (no plan yet: PlannerSystem's initial value), else 1 + index.
NO_PLAN = "none"


@dc.dataclass(frozen=True)
class Plan:
    """The result of one search; an immutable value (astar_plan's arrays are read-only).

    Attributes:
        commands: (k, 3) velocity commands (vx, vy, yaw_rate), one per planned footstep;
            only commands[0] is sent (k = 0: send `first_command`, a stop).
        com_poses_W: (k, 3) predicted CoM x, y, yaw after each footstep.
        footholds_W: (k, 2, 2) predicted world x, y of the swing pair's feet per footstep.
        swing_diagonals: (k,) the diagonal that swings at each footstep (0: FL+RR, 1: FR+RL).
        com_velocities_B: (k, 3) predicted CoM velocity at each touchdown (base frame).
        step_costs: (k,) each footstep's contribution to g.
        first_step_cost: step_costs[0] (0 when k = 0): the paper's per-replan cost.
        cost: f = g + h of the node that the plan leads to.
        expansions: nodes expanded.
        planning_time_ms: wall-clock time of the search.
        status: one of STATUSES (see the module docstring), or "none" (no plan yet).
        replan_index: PlannerSystem's count of replans (1 for the first; 0: no plan yet).
        time_s: the simulation time of the replan (PlannerSystem; NaN otherwise).
    """
    commands: np.ndarray
    com_poses_W: np.ndarray
    footholds_W: np.ndarray
    swing_diagonals: np.ndarray
    com_velocities_B: np.ndarray
    step_costs: np.ndarray
    first_step_cost: float
    cost: float
    expansions: int
    planning_time_ms: float
    status: str
    replan_index: int = 0
    time_s: float = math.nan

    def __deepcopy__(self, memo):
        # An immutable value is its own copy (as tuples are). Drake copies the planner's
        # abstract state at every stance poll; copying the arrays took 6 % of a run.
        return self

    @property
    def status_code(self) -> int:
        """0 for "none", else 1 + the status's index in STATUSES (for numeric logs)."""
        return 0 if self.status == NO_PLAN else 1 + STATUSES.index(self.status)

    @classmethod
    def empty(cls, status: str = NO_PLAN, expansions: int = 0,
              planning_time_ms: float = 0.0) -> "Plan":
        """A plan without footsteps (its first_command is a stop)."""
        rows = _NO_FOOTSTEPS
        return cls(commands=rows[:, 0:3], com_poses_W=rows[:, 0:3],
                   footholds_W=rows[:, 0:4].reshape(0, 2, 2), swing_diagonals=_NO_SWINGS,
                   com_velocities_B=rows[:, 0:3], step_costs=rows[:, 0],
                   first_step_cost=0.0, cost=0.0, expansions=expansions,
                   planning_time_ms=planning_time_ms, status=status)

    @property
    def first_command(self) -> np.ndarray:
        """The command to send now: commands[0], or zero for an empty plan."""
        return self.commands[0].copy() if len(self.commands) else np.zeros(3)

    @property
    def depth(self) -> int:
        return len(self.commands)


_NO_FOOTSTEPS, _NO_SWINGS = np.zeros((0, 16)), np.zeros(0, np.int64)
for _array in (_NO_FOOTSTEPS, _NO_SWINGS):
    _array.setflags(write=False)
