"""PlannerSystem: replans only when the touchdown count rises, holds the first command."""

import numpy as np
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator

from quadstep.planning import Plan, PlannerSystem
from quadstep.scenario import PlannerConfig
from quadstep.interfaces import HighLevelState

from test_planning import FEET, corridor, costmap, linear_models


def high_level_state(x=0.0, speed=0.5):
    v = np.array([speed, 0.0, 0.0])
    return HighLevelState(p_com_W=np.array([x, 0.0, 0.38]), yaw=0.0, v_com_B=v, v_com_prev_B=v,
                          feet_rel_B=np.c_[FEET, -0.38 * np.ones(4)], v_ref=v, v_ref_prev=v,
                          last_swing_diagonal=1)


def make_dut(x=0.0, models=None, state=None, **config):
    """A PlannerSystem over `models` (default: linear_models()) in the corridor, the goal
    3 m on, its robot in `state` (default: high_level_state(x))."""
    dut = PlannerSystem(linear_models() if models is None else models,
                        PlannerConfig(horizon=3, time_budget_s=1.0, **config),
                        goal_tolerance_m=0.05)
    simulator = Simulator(dut)
    context = simulator.get_mutable_context()
    dut.GetInputPort("high_level_state").FixValue(
        context, high_level_state(x) if state is None else state)
    dut.GetInputPort("foot_costmap").FixValue(context, costmap(corridor))
    dut.GetInputPort("goal").FixValue(context, [3.0, 0.0])
    return dut, simulator, context


def first_plan(models, state, **config):
    """The system of make_dut(models=models, state=state, **config) and its first plan."""
    dut, simulator, context = make_dut(models=models, state=state, **config)
    dut.GetInputPort("touchdown_count").FixValue(context, [0])
    simulator.AdvanceTo(0.01)
    return dut, dut.GetOutputPort("plan").Eval(context)


def test_ports_and_initial_outputs():
    dut = PlannerSystem(linear_models(), PlannerConfig())
    context = dut.CreateDefaultContext()
    assert [dut.get_input_port(i).get_name() for i in range(dut.num_input_ports())] == [
        "high_level_state", "foot_costmap", "goal", "touchdown_count"]
    assert [dut.get_output_port(i).get_name() for i in range(dut.num_output_ports())] == [
        "velocity_command", "plan"]
    assert_allclose(dut.GetOutputPort("velocity_command").Eval(context), np.zeros(3))
    plan = dut.GetOutputPort("plan").Eval(context)
    assert isinstance(plan, Plan) and plan.replan_index == 0 and plan.status_code == 0


def test_replans_only_when_the_count_rises_and_holds_the_command():
    dut, simulator, context = make_dut()
    touchdowns = dut.GetInputPort("touchdown_count")
    # (touchdown count, then simulate 10 ms): expected replans so far.
    script = [(0, 1),          # the first update plans
              (0, 1), (1, 2), (1, 2), (2, 3), (2, 3),
              (5, 4), (5, 4), (6, 5)]   # a jump of the count is one touchdown more
    t = 0.0
    for value, expected in script:
        touchdowns.FixValue(context, [value])
        t += 0.01
        simulator.AdvanceTo(t)
        plan = dut.GetOutputPort("plan").Eval(context)
        assert plan.replan_index == expected, (value, plan.replan_index)
        assert plan.status == "horizon"
        assert_allclose(dut.GetOutputPort("velocity_command").Eval(context), plan.first_command)
    assert_allclose(plan.first_command, [1.0, 0.0, 0.0])
    assert plan.time_s < t and plan.planning_time_ms > 0


def test_holds_the_command_between_edges_when_the_state_changes():
    dut, simulator, context = make_dut()
    dut.GetInputPort("touchdown_count").FixValue(context, [1])
    simulator.AdvanceTo(0.01)
    first = dut.GetOutputPort("plan").Eval(context)
    # The robot moves on, close to the goal: no edge, so neither plan nor command change.
    dut.GetInputPort("high_level_state").FixValue(context, high_level_state(x=2.99))
    simulator.AdvanceTo(0.05)
    assert dut.GetOutputPort("plan").Eval(context) is first
    assert_allclose(dut.GetOutputPort("velocity_command").Eval(context), [1.0, 0.0, 0.0])
    # The next touchdown: at the goal, the command is zero.
    dut.GetInputPort("touchdown_count").FixValue(context, [2])
    simulator.AdvanceTo(0.06)
    assert dut.GetOutputPort("plan").Eval(context).status == "goal"
    assert_allclose(dut.GetOutputPort("velocity_command").Eval(context), np.zeros(3))


def test_waits_for_a_robot_state_before_planning():
    dut, simulator, context = make_dut()
    dut.GetInputPort("high_level_state").FixValue(context, HighLevelState())  # no feet yet
    dut.GetInputPort("touchdown_count").FixValue(context, [0])
    simulator.AdvanceTo(0.01)
    assert dut.GetOutputPort("plan").Eval(context).replan_index == 0
    assert_allclose(dut.GetOutputPort("velocity_command").Eval(context), np.zeros(3))
    dut.GetInputPort("high_level_state").FixValue(context, high_level_state())
    simulator.AdvanceTo(0.02)   # the first valid state: a plan, without waiting for an edge
    assert dut.GetOutputPort("plan").Eval(context).replan_index == 1


def test_warns_when_the_models_cannot_tell_lateral_commands_apart():
    import pytest

    forward_only = linear_models()   # what MotionModelSet reports for the real-robot models
    forward_only.untrained_inputs = ["v_ref_vy_mps", "v_ref_yaw_rate_radps"]
    with pytest.warns(UserWarning, match="never fitted"):
        PlannerSystem(forward_only, PlannerConfig(lateral_speeds_mps=[0.1]))


def test_progress_step_known_answers():
    from quadstep.planning.system import progress_step
    # The first replan sets the best distance and starts the clock.
    assert progress_step(np.inf, 0.0, 2.0, 1.0, 0.15, 10.0) == (2.0, 1.0, False)
    # Less than 0.15 m nearer: the clock runs on; past 10 s it is stuck.
    assert progress_step(2.0, 1.0, 1.9, 5.0, 0.15, 10.0) == (2.0, 1.0, False)
    assert progress_step(2.0, 1.0, 1.9, 11.5, 0.15, 10.0) == (2.0, 1.0, True)
    # 0.15 m nearer restarts it.
    assert progress_step(2.0, 1.0, 1.85, 11.5, 0.15, 10.0) == (1.85, 11.5, False)
    # Near the goal, half the best distance is progress enough.
    assert progress_step(0.1, 1.0, 0.05, 11.5, 0.15, 10.0) == (0.05, 11.5, False)
    # 0: never stuck.
    assert progress_step(2.0, 1.0, 2.0, 100.0, 0.15, 0.0)[2] is False


def test_a_robot_that_makes_no_progress_is_stopped_with_its_reason():
    # The robot stays where it is (its state input is fixed) while the planner asks it to
    # walk on: after no_progress_timeout_s of touchdowns the planner stops it, for good.
    dut, simulator, context = make_dut(no_progress_timeout_s=2.0)
    touchdowns = dut.GetInputPort("touchdown_count")
    statuses = []
    for k in range(10):   # a touchdown every 0.35 s
        touchdowns.FixValue(context, [k])
        simulator.AdvanceTo(0.35 * (k + 1))
        statuses.append(dut.GetOutputPort("plan").Eval(context).status)
    assert statuses[:6] == ["horizon"] * 6            # replans at 0 .. 1.75 s
    assert statuses[6:] == ["no_progress"] * 4        # from 2.1 s: stopped
    assert_allclose(dut.GetOutputPort("velocity_command").Eval(context), np.zeros(3))
    # A robot that moves on is not stopped.
    dut2, simulator2, context2 = make_dut(no_progress_timeout_s=2.0)
    for k in range(10):
        dut2.GetInputPort("high_level_state").FixValue(context2, high_level_state(0.2 * k))
        dut2.GetInputPort("touchdown_count").FixValue(context2, [k])
        simulator2.AdvanceTo(0.35 * (k + 1))
        assert dut2.GetOutputPort("plan").Eval(context2).status == "horizon"


def test_a_robot_without_progress_gets_the_escape_search_until_it_moves_on():
    # The robot stays where it is: from escape_after_s without progress, every replan is the
    # escape search (escape_horizon deep), until the no-progress stop; a robot that moves
    # on keeps the normal search.
    dut, simulator, context = make_dut(no_progress_timeout_s=3.0, escape_after_s=1.0,
                                       escape_horizon=6, escape_time_budget_s=1.0)
    depths = []
    for k in range(10):   # a touchdown every 0.35 s
        dut.GetInputPort("touchdown_count").FixValue(context, [k])
        simulator.AdvanceTo(0.35 * (k + 1))
        depths.append(dut.GetOutputPort("plan").Eval(context).depth)
    assert depths[:3] == [3] * 3                      # replans at 0 .. 0.7 s
    assert depths[3:9] == [6] * 6                     # 1.05 .. 2.8 s: the escape search
    assert depths[9] == 0                             # 3.15 s: stopped
    moving, simulator2, context2 = make_dut(no_progress_timeout_s=3.0, escape_after_s=1.0,
                                            escape_horizon=6)
    for k in range(10):
        moving.GetInputPort("high_level_state").FixValue(context2, high_level_state(0.2 * k))
        moving.GetInputPort("touchdown_count").FixValue(context2, [k])
        simulator2.AdvanceTo(0.35 * (k + 1))
        assert moving.GetOutputPort("plan").Eval(context2).depth == 3


def test_a_replan_is_given_the_rest_of_the_plan_being_executed():
    # What plan_consistency_cost keeps to: at each replan, the previous plan's commands
    # from its second footstep on (its first has just been taken); none before the first.
    dut, simulator, context = make_dut(plan_consistency_cost=1.0)
    given, search = [], dut.planner.plan

    def recorded(start, goal_xy, costmap, escape=False, previous=None):
        given.append(np.array(previous, dtype=float).reshape(-1, 3))
        return search(start, goal_xy, costmap, escape, previous)

    dut.planner.plan = recorded
    touchdowns = dut.GetInputPort("touchdown_count")
    plans = []
    for count, t in ((0, 0.01), (1, 0.02), (2, 0.03)):
        touchdowns.FixValue(context, [count])
        simulator.AdvanceTo(t)
        plans.append(dut.GetOutputPort("plan").Eval(context))
    assert [plan.replan_index for plan in plans] == [1, 2, 3]
    assert len(given) == 3 and given[0].shape == (0, 3)
    assert_allclose(given[1], plans[0].commands[1:])
    assert_allclose(given[2], plans[1].commands[1:])
