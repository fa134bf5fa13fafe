"""Run bookkeeping: touchdown records from a log, samples from records, metrics, the blind
baseline and the collection commander, each on cases whose answer is known."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator

from quadstep.evaluation import metrics
from quadstep.evaluation.collect import FORWARD_SPEEDS, MakeProtocol, ScheduleCommander
from quadstep.evaluation.logging import RunLog, RunLogVector, touchdown_records
from quadstep.motion_models.touchdowns import TouchdownRecord, samples_from_touchdowns
from quadstep.planning.blind import BlindPlannerSystem, blind_command
from quadstep.scenario import LoadScenario
from quadstep.interfaces import HighLevelState
from quadstep.terrain import Terrain3D


def _yaw_rotation(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _straight_records(n=6, speed=0.3, step_s=0.3, yaw=0.5):
    """A robot walking straight along its heading `yaw` at `speed`, touching down every step_s."""
    heading = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    feet = np.array([[0.24, 0.13, -0.38], [0.24, -0.13, -0.38],
                     [-0.24, 0.13, -0.38], [-0.24, -0.13, -0.38]])
    records = []
    for k in range(n):
        # The swing pair moved twice as far as the CoM in the last step: keep feet fixed
        # relative to the body for simplicity (every foot moves with the CoM).
        records.append(TouchdownRecord(
            time_s=k * step_s, p_com_W=heading * speed * step_s * k + [0, 0, 0.38], yaw=yaw,
            v_com_B=np.array([speed, 0.0, 0.0]), feet_rel_B=feet, R_WB=_yaw_rotation(yaw),
            swing_diagonal=k % 2, command_before=np.array([speed, 0.0, 0.0])))
    return records


def test_samples_from_straight_walk_are_in_the_heading_frame():
    samples, dropped = samples_from_touchdowns(_straight_records(), "run")
    assert len(samples["time_s"]) == 4 and dropped["no_history"] == 2
    assert_allclose(samples["com_dx_m"], 0.09)
    assert_allclose(samples["com_dy_m"], 0.0, atol=1e-12)
    assert_allclose(samples["swing_foot_dx_m"], 0.09)
    assert_allclose(samples["v_ref_vx_mps"], 0.3)
    assert_allclose(samples["foot_FL_x_m"], 0.24)


def test_a_standing_start_keeps_the_footstep_from_the_first_touchdown():
    # The run began standing: the footstep from the first touchdown is a sample too, with
    # the standing robot's previous CoM velocity (zero); the later ones are as before.
    records = _straight_records()
    samples, dropped = samples_from_touchdowns(records, "run", standing_start=True)
    assert len(samples["time_s"]) == 5 and dropped["no_history"] == 1
    assert_allclose(samples["time_s"], [0.0, 0.3, 0.6, 0.9, 1.2])
    assert_allclose(samples["v_com_prev_vx_mps"], [0.0, 0.3, 0.3, 0.3, 0.3])
    assert_allclose(samples["v_ref_prev_vx_mps"], 0.3)
    plain, _ = samples_from_touchdowns(records, "run")
    numeric = [name for name in plain if name != "run_id"]
    for name in numeric:
        assert_allclose(np.asarray(samples[name])[1:], plain[name])


def test_command_changed_mid_swing_is_dropped():
    records = _straight_records()
    records[3].command_changed_mid_swing = True
    samples, dropped = samples_from_touchdowns(records, "run")
    # Record 3's flag spoils the steps that end and start there.
    assert dropped["command_changed_mid_swing"] == 2 and len(samples["time_s"]) == 2


def _log_with(counts, full_stance, commands):
    k = len(counts)
    data = np.zeros((k, RunLogVector.size))
    f = RunLogVector.slices
    data[:, f["touchdown_count"]] = np.asarray(counts)[:, None]
    data[:, f["full_stance"]] = np.asarray(full_stance)[:, None]
    data[:, f["command"]] = commands
    data[:, f["R_WB"]] = np.eye(3).reshape(9)
    data[:, f["last_swing_diagonal"]] = 0
    return RunLog(times=0.01 * np.arange(k), data=data)


def test_touchdown_records_find_edges_and_mid_swing_changes():
    counts = [0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3]
    stance = [0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1]
    commands = np.zeros((11, 3))
    commands[3:, 0] = 0.5  # changed during the full stance that began at row 2: allowed
    commands[9:, 0] = 0.7  # changed while swinging (row 9): not allowed
    records = touchdown_records(_log_with(counts, stance, commands))
    assert [r.time_s for r in records] == pytest.approx([0.02, 0.06, 0.10])
    assert [r.command_before[0] for r in records] == pytest.approx([0.0, 0.5, 0.7])
    assert [r.command_changed_mid_swing for r in records] == [False, False, True]


def test_fall_reasons():
    terrain = Terrain3D.from_scenario(LoadScenario(None, "scenario_1"))
    assert metrics.fall_reason([0.0, 0.0, 0.38], np.eye(3), terrain) is None
    assert "above the terrain" in metrics.fall_reason([0.0, 0.0, 0.10], np.eye(3), terrain)
    assert "tilted" in metrics.fall_reason([0.0, 0.0, 0.38], _roll(np.radians(50)), terrain)
    # Over a gap the terrain under the trunk is the pit floor: 0.38 m is still standing tall.
    assert metrics.fall_reason([1.05, 0.0, 0.38], np.eye(3), terrain) is None
    # Off the walkway's side, a trunk at floor height has fallen off.
    assert metrics.fall_reason([0.0, 1.0, -0.2], np.eye(3), terrain) is not None


def _roll(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def test_unsafe_footholds_and_summary():
    terrain = Terrain3D.from_scenario(LoadScenario(None, "scenario_1"))
    assert metrics.count_unsafe_footholds([[1.05, 0.0], [0.5, 0.1], [0.99, 0.2]], terrain) == 2
    assert metrics.count_unsafe_footholds(np.zeros((0, 2)), terrain) == 0
    run = {"scenario": "s", "horizon": 3, "planner": "astar", "success": True,
           "planning_time_ms": {"median": 0.4}, "cumulative_cost": 10.0,
           "model_mae": {"cdm_m": 0.01, "fdm_m": 0.02, "cvm_mps": 0.03}}
    failed = dict(run, success=False, cumulative_cost=20.0)
    (row,) = metrics.summarise_runs([run, failed])
    assert row["attempts"] == 2 and row["success_rate"] == 0.5
    assert row["cumulative_cost_mean"] == 15.0
    blind = dict(run, planner="blind", cumulative_cost=None)
    assert metrics.summarise_runs([blind])[0]["cumulative_cost_mean"] is None


def test_blind_command():
    assert_allclose(blind_command([0.0, 0.0, 0.4], [3.0, 0.0], 0.5, 0.05), [0.5, 0, 0])
    assert_allclose(blind_command([2.96, 0.0, 0.4], [3.0, 0.0], 0.5, 0.05), [0, 0, 0])


def _advance(dut, context, simulator, t, **inputs):
    for name, value in inputs.items():
        port = dut.GetInputPort(name)
        if name == "high_level_state":
            port.FixValue(context, value)
        else:
            port.FixValue(context, np.atleast_1d(np.asarray(value, dtype=float)))
    simulator.AdvanceTo(t)


def test_blind_planner_decides_only_at_touchdowns():
    dut = BlindPlannerSystem(0.5, 0.05, state_type=HighLevelState())
    simulator = Simulator(dut)
    context = simulator.get_mutable_context()
    near = HighLevelState(p_com_W=np.array([2.97, 0.0, 0.38]))
    far = HighLevelState(p_com_W=np.array([0.0, 0.0, 0.38]))
    _advance(dut, context, simulator, 0.01, high_level_state=far, goal=[3.0, 0.0],
             touchdown_count=0)
    command = dut.GetOutputPort("velocity_command")
    assert_allclose(command.Eval(context), [0.5, 0, 0])
    # Near the goal, but no new touchdown: the command is held.
    _advance(dut, context, simulator, 0.02, high_level_state=near)
    assert_allclose(command.Eval(context), [0.5, 0, 0])
    _advance(dut, context, simulator, 0.03, touchdown_count=1)
    assert_allclose(command.Eval(context), [0, 0, 0])


def test_schedule_commander_switches_at_touchdowns_after_the_hold():
    dut = ScheduleCommander([[0.2, 0, 0], [0.6, 0, 0]], [0.05, 0.05])
    simulator = Simulator(dut)
    context = simulator.get_mutable_context()
    command = dut.GetOutputPort("velocity_command")
    _advance(dut, context, simulator, 0.1, touchdown_count=0)
    assert_allclose(command.Eval(context), [0.2, 0, 0])  # hold passed, but no touchdown yet
    _advance(dut, context, simulator, 0.11, touchdown_count=1)
    assert_allclose(command.Eval(context), [0.6, 0, 0])
    _advance(dut, context, simulator, 0.13, touchdown_count=2)
    assert_allclose(command.Eval(context), [0.6, 0, 0])  # its hold has not passed
    _advance(dut, context, simulator, 0.2)
    assert_allclose(command.Eval(context), [0.6, 0, 0])  # held past its hold: no touchdown yet
    _advance(dut, context, simulator, 0.21, touchdown_count=3)
    assert_allclose(command.Eval(context), [0, 0, 0])
    assert dut.GetOutputPort("finished").Eval(context)[0] == 1.0


def test_protocol_covers_every_ordered_pair_of_forward_speeds():
    episodes = MakeProtocol(repetitions=2, mixed_episodes=1)
    for r in range(2):
        pairs = set()
        for e in episodes:
            if e.episode_id.startswith(f"transitions_r{r}_"):
                vx = e.commands[:, 0]
                pairs |= {(round(a, 1), round(b, 1)) for a, b in zip(vx[0::2], vx[1::2])}
        assert len(pairs) == len(FORWARD_SPEEDS) * (len(FORWARD_SPEEDS) - 1)
    for e in episodes:
        if e.kind in ("transitions", "mixed"):
            assert np.all((e.holds_s >= 0.6) & (e.holds_s <= 0.9))
    kinds = {e.kind for e in episodes}
    assert kinds == {"steady", "transitions", "mixed", "stepwise"}
    stepwise = [e for e in episodes if e.kind == "stepwise"]
    assert all(np.all(e.holds_s == 0) for e in stepwise)
    assert any(np.any(e.commands[:, 1] != 0) for e in episodes)
    assert any(np.any(e.commands[:, 2] != 0) for e in episodes)
