"""What a run logs, and how touchdown records are read back from the log.

The diagram flattens the robot's high-level state, the stance detector's
touchdown count, the command in effect and the planner's latest statistics into
one vector (`RunLogVectorizer`), which Drake's `VectorLogSink` samples at the
sensing rate. After the run, `touchdown_records` finds every increment of the
touchdown count and rebuilds the `TouchdownRecord`s that the motion-model
samples and the metrics are computed from. Logging costs no Python per step.
"""

import dataclasses as dc
import typing

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from quadstep.drake_util import BlockView
from quadstep.interfaces import DIAGONAL_FEET
from quadstep.motion_models.touchdowns import TouchdownRecord

# The logged vector, field by field.
RunLogVector = BlockView("RunLogVector", [
    ("p_com_W", 3), ("yaw", 1), ("v_com_B", 3), ("feet_rel_B", 12), ("R_WB", 9),
    ("last_swing_diagonal", 1), ("touchdown_count", 1), ("full_stance", 1), ("command", 3),
    # The planner's latest replan: how many so far, its time and its first step's cost.
    ("replans", 1), ("planning_time_ms", 1), ("first_step_cost", 1), ("status", 1),
])
# The planner's fields, in the order of the RunLogVectorizer's plan_stats.
PLAN_FIELDS = ("replans", "planning_time_ms", "first_step_cost", "status")


class RunLogVectorizer(LeafSystem):
    """Flattens what a run's metrics need into one vector for a VectorLogSink.

    .. pydrake_system::

        name: run_log
        input_ports:
        - high_level_state
        - touchdown_count
        - full_stance
        - velocity_command
        - plan (optional)
        output_ports:
        - log_vector

    Args:
        state_type: a default value of the high-level state's type.
        plan_type: a default value of the plan port's type, or None for no plan port.
        plan_stats: a function plan -> (replans, planning_time_ms, first_step_cost, status)
            used with the plan port.
    """

    def __init__(self, state_type, plan_type=None, plan_stats=None):
        super().__init__()
        self._state = self.DeclareAbstractInputPort(
            "high_level_state", AbstractValue.Make(state_type))
        self._touchdowns = self.DeclareVectorInputPort("touchdown_count", 1)
        self._full_stance = self.DeclareVectorInputPort("full_stance", 1)
        self._command = self.DeclareVectorInputPort("velocity_command", 3)
        self._plan = None
        self._plan_stats = plan_stats
        if plan_type is not None:
            self._plan = self.DeclareAbstractInputPort("plan", AbstractValue.Make(plan_type))
        self.DeclareVectorOutputPort("log_vector", RunLogVector.size, self._calc_log_vector)

    def _calc_log_vector(self, context, output: BasicVector):
        # Plain slices of one array (the RunLogVector view's per-field setters cost more
        # than the copies themselves at 200 samples per second).
        state = self._state.Eval(context)
        v = np.zeros(RunLogVector.size)
        v[_L["p_com_W"]] = state.p_com_W
        v[_L["yaw"]] = state.yaw
        v[_L["v_com_B"]] = state.v_com_B
        v[_L["feet_rel_B"]] = np.asarray(state.feet_rel_B).reshape(12)
        v[_L["R_WB"]] = np.asarray(state.R_WB).reshape(9)
        v[_L["last_swing_diagonal"]] = state.last_swing_diagonal
        v[_L["touchdown_count"]] = self._touchdowns.Eval(context)[0]
        v[_L["full_stance"]] = self._full_stance.Eval(context)[0]
        v[_L["command"]] = self._command.Eval(context)
        if self._plan is not None:
            v[_PLAN_SLICE] = self._plan_stats(self._plan.Eval(context))
        output.SetFromVector(v)


_L = RunLogVector.slices
# The plan's fields are contiguous, in PLAN_FIELDS order.
_PLAN_SLICE = slice(_L[PLAN_FIELDS[0]].start, _L[PLAN_FIELDS[-1]].stop)
assert [_L[f].start for f in PLAN_FIELDS] == list(range(_PLAN_SLICE.start, _PLAN_SLICE.stop))


@dc.dataclass
class RunLog:
    """A run's log as arrays: times (k,) and the named fields (k, width)."""
    times: np.ndarray
    data: np.ndarray  # (k, RunLogVector.size)

    @staticmethod
    def from_sink(log_sink, root_context) -> "RunLog":
        log = log_sink.FindLog(root_context)
        return RunLog(times=np.array(log.sample_times()), data=np.array(log.data()).T)

    def field(self, name) -> np.ndarray:
        return self.data[:, RunLogVector.slices[name]]


def touchdown_indices(log: RunLog) -> np.ndarray:
    """Log rows at which the touchdown count increased (the first row of each full stance)."""
    count = log.field("touchdown_count")[:, 0]
    return np.flatnonzero(np.diff(count) > 0) + 1


def touchdown_records(log: RunLog) -> typing.List[TouchdownRecord]:
    """The high-level state at every full-stance touchdown, with the command in effect during
    the swing that ended there and whether that command changed mid-swing."""
    rows = touchdown_indices(log)
    command = log.field("command")
    swinging = log.field("full_stance")[:, 0] < 0.5
    records = []
    previous = None
    for row in rows:
        before = command[max(row - 1, 0)]
        changed = False
        if previous is not None:
            # Commands change during full stance (the planner replans then); a change
            # while some foot was in the air means the step saw two commands.
            window = slice(previous, row)
            inside = command[window][swinging[window]]
            changed = bool(np.any(np.abs(inside - before) > 1e-9))
        records.append(TouchdownRecord(
            time_s=float(log.times[row]),
            p_com_W=log.field("p_com_W")[row].copy(),
            yaw=float(log.field("yaw")[row, 0]),
            v_com_B=log.field("v_com_B")[row].copy(),
            feet_rel_B=log.field("feet_rel_B")[row].reshape(4, 3).copy(),
            R_WB=log.field("R_WB")[row].reshape(3, 3).copy(),
            swing_diagonal=int(round(log.field("last_swing_diagonal")[row, 0])),
            command_before=before.copy(),
            command_changed_mid_swing=changed))
        previous = row
    return records


def touchdown_footholds_W(records: typing.Sequence[TouchdownRecord]) -> np.ndarray:
    """(k, 2, 2) world xy of the two feet that touched down at each record (the swing pair)."""
    footholds = []
    for record in records:
        if record.swing_diagonal not in (0, 1):
            continue
        feet_W = record.p_com_W + (record.R_WB @ record.feet_rel_B.T).T
        footholds.append(feet_W[list(DIAGONAL_FEET[record.swing_diagonal]), :2])
    return np.array(footholds).reshape(-1, 2, 2)


def _replan_rows(log: RunLog) -> np.ndarray:
    """Log rows at which the planner's replan count rose (each replan's first row)."""
    replans = log.field("replans")[:, 0]
    rows = np.flatnonzero(np.diff(replans) > 0) + 1
    if len(replans) and replans[0] > 0:
        rows = np.concatenate([[0], rows])
    return rows


def replan_statistics(log: RunLog):
    """(planning times in ms, first-step costs) of every replan in the log."""
    rows = _replan_rows(log)
    return log.field("planning_time_ms")[rows, 0], log.field("first_step_cost")[rows, 0]


def replan_status_counts(log: RunLog, since_s: float = -np.inf) -> typing.Dict[str, int]:
    """How many replans at or after time `since_s` ended with each search status
    (planning/plan.py's STATUSES; "none" for a code the log does not know)."""
    from quadstep.planning.plan import NO_PLAN, STATUSES
    rows = _replan_rows(log)
    rows = rows[log.times[rows] >= since_s - 1e-9]
    counts = {}
    for code in np.round(log.field("status")[rows, 0]).astype(int):
        name = STATUSES[code - 1] if 1 <= code <= len(STATUSES) else NO_PLAN
        counts[name] = counts.get(name, 0) + 1
    return counts
