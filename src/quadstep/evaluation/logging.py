"""What a run logs, and how touchdown records are read back from the log.

Two VectorLogSinks sample at the sensing period, with no Python at all per sample: the
station's own log of the robot's state and last swing diagonal (station.py,
"robot_state_log"), and the run log (diagram.AddRunLog) of the stance detector's
touchdown count and full-stance flag, the command in effect and the planner's latest
statistics (`PlanStatistics`, recomputed only when the plan changes). After the run,
`RunLog.from_sink` turns the robot's logged states into the high-level state that the
station's port gave at each sample (HighLevelStateSystem.state_of_logged, the same
arithmetic) and lays both logs out as one `RunLogVector` per sample; `touchdown_records`
finds every increment of the touchdown count and rebuilds the `TouchdownRecord`s that
the motion-model samples and the metrics are computed from.
"""

import dataclasses as dc
import typing

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from quadstep.drake_util import BlockView
from quadstep.interfaces import DIAGONAL_FEET
from quadstep.motion_models.touchdowns import TouchdownRecord

# The log, sample by sample, field by field.
RunLogVector = BlockView("RunLogVector", [
    ("p_com_W", 3), ("yaw", 1), ("v_com_B", 3), ("feet_rel_B", 12), ("R_WB", 9),
    ("last_swing_diagonal", 1), ("touchdown_count", 1), ("full_stance", 1), ("command", 3),
    # The planner's latest replan: how many so far, its time, its first step's cost, its
    # search status and the nodes it expanded.
    ("replans", 1), ("planning_time_ms", 1), ("first_step_cost", 1), ("status", 1),
    ("expansions", 1),
])
# The planner's fields, in the order of PlanStatistics' output.
PLAN_FIELDS = ("replans", "planning_time_ms", "first_step_cost", "status", "expansions")
# What the run log's own sink samples (the rest comes from the station's robot-state log).
EVENT_FIELDS = ("touchdown_count", "full_stance", "command") + PLAN_FIELDS


class PlanStatistics(LeafSystem):
    """The planner's latest statistics as a vector, for the run log.

    .. pydrake_system::

        name: plan_statistics
        input_ports:
        - plan
        output_ports:
        - plan_statistics

    ``plan_statistics`` is (replans, planning_time_ms, first_step_cost, status, expansions),
    PLAN_FIELDS;
    it is computed only when the plan changes (at replans), not at every sample.

    Args:
        plan_type: a default value of the plan port's type.
        plan_stats: a function plan -> (replans, planning_time_ms, first_step_cost, status,
            expansions).
    """

    def __init__(self, plan_type, plan_stats):
        super().__init__()
        self._plan_stats = plan_stats
        self._plan = self.DeclareAbstractInputPort("plan", AbstractValue.Make(plan_type))
        self.DeclareVectorOutputPort("plan_statistics", len(PLAN_FIELDS), self._calc_statistics,
                                     prerequisites_of_calc={self._plan.ticket()})

    def _calc_statistics(self, context, output: BasicVector):
        output.SetFromVector(np.asarray(self._plan_stats(self._plan.Eval(context)), dtype=float))


@dc.dataclass
class RunLogSinks:
    """Where a run's log is: the run log's sink and the station's robot-state log."""
    events: typing.Any          # VectorLogSink of EVENT_FIELDS
    robot_states: typing.Any    # the station's VectorLogSink: robot state, last swing diagonal
    high_level_state: typing.Any  # the station's HighLevelStateSystem (state_of_logged)


# The fields that the robot's logged states give (the high-level state's), and of those
# the ones computed only where read (touchdowns, or on demand): p_com_W is at every row.
STATE_FIELDS = ("p_com_W", "yaw", "v_com_B", "feet_rel_B", "R_WB", "last_swing_diagonal")
_DERIVED_FIELDS = STATE_FIELDS[1:]


@dc.dataclass
class RunLog:
    """A run's log as arrays: times (k,) and the named fields (k, width).

    From a run (`from_sink`), the fields that the high-level state gives besides p_com_W
    are computed at the touchdown rows at once and at every other row on the first
    `field` call that asks for one of them (the metrics read only the touchdowns).
    """
    times: np.ndarray
    data: np.ndarray  # (k, RunLogVector.size)
    # Rows still without their derived fields, and how to compute a row's state.
    _pending: typing.Optional[np.ndarray] = dc.field(default=None, repr=False)
    _robot_rows: typing.Optional[np.ndarray] = dc.field(default=None, repr=False)
    _to_state: typing.Any = dc.field(default=None, repr=False)

    @staticmethod
    def from_sink(sinks: RunLogSinks, root_context) -> "RunLog":
        """The log of a run that diagram.AddRunLog logged, in `root_context`."""
        from quadstep.sensing.high_level_state import measurement_noise

        events = sinks.events.FindLog(root_context)
        robot = sinks.robot_states.FindLog(root_context)
        times = np.array(events.sample_times())
        if not np.array_equal(times, np.array(robot.sample_times())):
            raise ValueError("the run log and the station's robot-state log were not sampled "
                             "at the same times")
        data = np.zeros((times.size, RunLogVector.size))
        data[:, _EVENT_COLUMNS] = np.array(events.data()).T
        robot_rows = np.array(robot.data()).T
        hls = sinks.high_level_state
        # p_com_W at every row, as the state's port computes it (position + noise).
        noise = np.array([measurement_noise(hls.config, hls.seed, t)[0] for t in times.tolist()]
                         ) if hls.has_position_noise else np.zeros(3)
        data[:, _L["p_com_W"]] = robot_rows[:, hls.indices.position] + noise
        log = RunLog(times=times, data=data, _pending=np.ones(times.size, dtype=bool),
                     _robot_rows=robot_rows, _to_state=hls.state_of_logged)
        log._derive(touchdown_indices(log))
        return log

    def _derive(self, rows):
        """Fills the derived fields of these rows (those still pending)."""
        if self._pending is None:
            return
        rows = np.asarray(rows, dtype=np.intp)
        for k in rows[self._pending[rows]].tolist():
            robot = self._robot_rows[k]
            state = self._to_state(float(self.times[k]), robot[:-1], robot[-1])
            v = self.data[k]
            v[_L["yaw"]] = state.yaw
            v[_L["v_com_B"]] = state.v_com_B
            v[_L["feet_rel_B"]] = state.feet_rel_B.reshape(12)
            v[_L["R_WB"]] = state.R_WB.reshape(9)
            v[_L["last_swing_diagonal"]] = state.last_swing_diagonal
        self._pending[rows] = False

    def field(self, name) -> np.ndarray:
        if name in _DERIVED_FIELDS and self._pending is not None and self._pending.any():
            self._derive(np.flatnonzero(self._pending))
        return self.data[:, RunLogVector.slices[name]]

    def at(self, row: int, name) -> np.ndarray:
        """One row's field (computing only that row's derived fields)."""
        if name in _DERIVED_FIELDS:
            self._derive([row])
        return self.data[row, RunLogVector.slices[name]]


_L = RunLogVector.slices
# The run log's own sink's columns, in EVENT_FIELDS order, within RunLogVector.
_EVENT_COLUMNS = np.concatenate([np.arange(_L[f].start, _L[f].stop) for f in EVENT_FIELDS])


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
            p_com_W=log.at(row, "p_com_W").copy(),
            yaw=float(log.at(row, "yaw")[0]),
            v_com_B=log.at(row, "v_com_B").copy(),
            feet_rel_B=log.at(row, "feet_rel_B").reshape(4, 3).copy(),
            R_WB=log.at(row, "R_WB").reshape(3, 3).copy(),
            swing_diagonal=int(round(log.at(row, "last_swing_diagonal")[0])),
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
        footholds.append(record.feet_W[list(DIAGONAL_FEET[record.swing_diagonal]), :2])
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


def replan_expansions(log: RunLog) -> np.ndarray:
    """The nodes each replan in the log expanded."""
    return log.field("expansions")[_replan_rows(log), 0]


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
