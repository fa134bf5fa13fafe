"""The stance detector on scripted force sequences, and the high-level state on a known pose."""

import math

import numpy as np
import pytest

from quadstep import aliengo
from quadstep.scenario import SensingConfig
from quadstep.sensing.high_level_state import HighLevelState, HighLevelStateSystem
from quadstep.sensing.stance_detector import (DetectorState, StanceDetector, detector_step,
                                              initial_detector_state)



def column(states, name):
    """One field of the detector's state along a sequence of states."""
    return np.array([getattr(DetectorState(x), name) for x in states])
PERIOD = 0.002


def run_forces(sequence, hold_s=0.010, x=None):
    """Feeds (4,) forces every PERIOD; returns the states after each."""
    x = initial_detector_state() if x is None else x
    out = []
    for k, forces in enumerate(sequence):
        x = detector_step(x, forces, k * PERIOD, 5.0, 10.0, hold_s)
        out.append(x)
    return np.array(out)


def step_cycle(swinging, bounce=False):
    """One footstep: the diagonal `swinging` (0 FL+RR, 1 FR+RL) lifts, swings, lands."""
    legs = [0, 3] if swinging == 0 else [1, 2]
    up = np.full(4, 120.0)
    up[legs] = 0.0
    seq = [np.full(4, 60.0)] * 10 + [up] * 100
    landing = np.full(4, 60.0)
    landing[legs] = 1800.0  # impact spike
    seq += [landing]
    if bounce:
        gone = np.full(4, 60.0)
        gone[legs[0]] = 0.0
        seq += [gone] * 2
    seq += [np.full(4, 60.0)] * 10
    return seq


def test_hysteresis_thresholds_on_one_foot():
    x = initial_detector_state()
    x = detector_step(x, [7.0, 60, 60, 60], 0.0)        # between 5 and 10 N: still in contact
    assert x[0] == 1.0
    x = detector_step(x, [5.0, 60, 60, 60], 0.002)      # at 5 N: lifted
    assert x[0] == 0.0
    x = detector_step(x, [9.9, 60, 60, 60], 0.004)      # below 10 N: still in the air
    assert x[0] == 0.0
    x = detector_step(x, [10.0, 60, 60, 60], 0.006)     # at 10 N: down
    assert x[0] == 1.0


def test_one_rising_edge_per_footstep_despite_impacts_and_bounces():
    sequence = []
    for k in range(6):
        sequence += step_cycle(k % 2, bounce=(k % 3 == 1))
    states = run_forces(sequence)
    full = column(states, "full_stance")
    edges = np.flatnonzero(np.diff(full) > 0)
    assert len(edges) == 6
    assert DetectorState(states[-1]).touchdown_count == 6
    np.testing.assert_array_equal(column(states, "last_swing_diagonal")[edges + 1], [0, 1, 0, 1, 0, 1])
    # A rising edge only after the hold (10 ms = 5 periods) of four-feet contact.
    first_landing = 110
    assert edges[0] + 1 >= first_landing + 5


def test_initial_zero_reading_does_not_end_full_stance():
    # Contact results read zero before the first plant step: one tick of zeros.
    states = run_forces([np.zeros(4)] + [np.full(4, 60.0)] * 20)
    assert np.all(column(states, "full_stance") == 1.0)
    assert DetectorState(states[-1]).touchdown_count == 0


def test_stance_detector_system_keeps_its_state_in_the_context():
    dut = StanceDetector(SensingConfig(sensing_period_s=PERIOD))
    context = dut.CreateDefaultContext()
    forces = dut.GetInputPort("foot_forces")
    sequence = step_cycle(1)
    for k, f in enumerate(sequence):
        context.SetTime(k * PERIOD)
        forces.FixValue(context, f)
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
    assert dut.GetOutputPort("touchdown_count").Eval(context)[0] == 1
    assert dut.GetOutputPort("full_stance").Eval(context)[0] == 1
    assert dut.GetOutputPort("last_swing_diagonal").Eval(context)[0] == 1
    np.testing.assert_allclose(dut.GetOutputPort("foot_contact").Eval(context), 1.0)
    # A fresh context starts over: nothing lives on the system.
    fresh = dut.CreateDefaultContext()
    assert dut.GetOutputPort("touchdown_count").Eval(fresh)[0] == 0
    assert dut.GetOutputPort("last_swing_diagonal").Eval(fresh)[0] == -1


def _known_pose():
    from quadstep.controller.trot import StateIndices
    yaw = math.pi / 2
    x = np.zeros(37)
    x[0:4] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    x[4:7] = [1.0, 2.0, 0.4]
    x[7:19] = aliengo.STAND_JOINT_ANGLES
    x[19:22] = [0.0, 0.0, 0.3]          # w_WB
    x[22:25] = [0.0, 1.0, 0.0]          # v_WB: along world +y = base +x
    return StateIndices(), x


def test_high_level_state_on_a_known_pose():
    indices, x = _known_pose()
    dut = HighLevelStateSystem(indices, SensingConfig())
    context = dut.CreateDefaultContext()
    dut.GetInputPort("robot_state").FixValue(context, x)
    dut.GetInputPort("foot_forces").FixValue(context, [50.0, 60.0, 70.0, 80.0])
    dut.GetInputPort("velocity_command").FixValue(context, [0.5, 0.0, 0.1])
    dut.GetInputPort("touchdown_count").FixValue(context, [0.0])
    dut.GetInputPort("last_swing_diagonal").FixValue(context, [1.0])
    state = dut.GetOutputPort("high_level_state").Eval(context)
    assert isinstance(state, HighLevelState)
    np.testing.assert_allclose(state.p_com_W, [1.0, 2.0, 0.4])
    assert state.yaw == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(state.R_WB, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(state.v_com_B, [1.0, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(state.feet_rel_B, aliengo.STAND_FEET_B, atol=1e-12)
    np.testing.assert_allclose(state.foot_forces, [50, 60, 70, 80])
    np.testing.assert_allclose(state.v_ref, [0.5, 0.0, 0.1])
    np.testing.assert_allclose(state.v_ref_prev, 0.0)
    assert state.last_swing_diagonal == 1
    np.testing.assert_allclose(dut.GetOutputPort("v_com_B").Eval(context), [1.0, 0.0, 0.3],
                               atol=1e-12)


def test_high_level_state_latches_previous_values_at_touchdowns():
    indices, x = _known_pose()
    dut = HighLevelStateSystem(indices, SensingConfig())
    context = dut.CreateDefaultContext()
    for name, value in (("robot_state", x), ("foot_forces", np.full(4, 60.0)),
                        ("velocity_command", [0.2, 0.0, 0.0]), ("touchdown_count", [0.0]),
                        ("last_swing_diagonal", [0.0])):
        dut.GetInputPort(name).FixValue(context, value)

    def touchdown(count, command, vy_world):
        x[23] = vy_world
        dut.GetInputPort("robot_state").FixValue(context, x)
        dut.GetInputPort("velocity_command").FixValue(context, command)
        dut.GetInputPort("touchdown_count").FixValue(context, [count])
        seen = dut.GetOutputPort("high_level_state").Eval(context)   # at the edge itself
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        after = dut.GetOutputPort("high_level_state").Eval(context)  # one period later
        np.testing.assert_allclose(seen.v_com_prev_B, after.v_com_prev_B)
        np.testing.assert_allclose(seen.v_ref_prev, after.v_ref_prev)
        return after

    first = touchdown(1, [0.2, 0.0, 0.0], 0.25)
    np.testing.assert_allclose(first.v_ref_prev, 0.0)
    second = touchdown(2, [0.4, 0.0, 0.0], 0.35)
    np.testing.assert_allclose(second.v_ref_prev, [0.2, 0.0, 0.0])
    np.testing.assert_allclose(second.v_com_prev_B, [0.25, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(second.v_com_B, [0.35, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(second.v_ref, [0.4, 0.0, 0.0])


def test_high_level_state_noise_is_seeded_and_off_by_default():
    indices, x = _known_pose()

    def make(seed, std):
        dut = HighLevelStateSystem(indices, SensingConfig(velocity_noise_std=std), seed=seed)
        context = dut.CreateDefaultContext()
        for name, value in (("robot_state", x), ("foot_forces", np.full(4, 60.0)),
                            ("velocity_command", [0.2, 0.0, 0.0]), ("touchdown_count", [0.0]),
                            ("last_swing_diagonal", [0.0])):
            dut.GetInputPort(name).FixValue(context, value)
        context.SetTime(0.1)
        return dut.GetOutputPort("high_level_state").Eval(context).v_com_B

    np.testing.assert_allclose(make(0, 0.0), [1.0, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(make(3, 0.05), make(3, 0.05))
    assert not np.allclose(make(3, 0.05), make(4, 0.05))
    assert not np.allclose(make(3, 0.05), [1.0, 0.0, 0.3])


@pytest.mark.parametrize("swinging", [0, 1])
def test_a_stance_foot_unloading_mid_swing_does_not_relabel_the_step(swinging):
    # While one diagonal swings, a foot of the other (stance) diagonal unloads for 6 ms, as
    # a rear foot does when the trunk pitches onto a step. The step is still the swinging
    # diagonal's (labelling by the last foot to lift off called it the other one's).
    legs_stance = [1, 2] if swinging == 0 else [0, 3]
    sequence = step_cycle(swinging)
    unloaded = np.array(sequence[60], dtype=float)
    unloaded[legs_stance[1]] = 2.0
    sequence[60:63] = [unloaded] * 3
    states = run_forces(sequence)
    assert DetectorState(states[-1]).touchdown_count == 1
    assert DetectorState(states[-1]).last_swing_diagonal == swinging
    # The per-diagonal air time starts again at each edge.
    assert np.all(DetectorState(states[-1]).air_updates == 0.0)


@pytest.mark.parametrize("noise_std", [0.0, 0.02])
def test_state_of_logged_is_what_the_port_gave(noise_std):
    # The run log stores the robot state and rebuilds the high-level state from it: every
    # field the robot state decides must be the port's, to the bit, noise included.
    indices, x = _known_pose()
    config = SensingConfig(position_noise_std=noise_std, velocity_noise_std=noise_std)
    dut = HighLevelStateSystem(indices, config, seed=7)
    context = dut.CreateDefaultContext()
    for name, value in (("robot_state", x), ("foot_forces", np.full(4, 60.0)),
                        ("velocity_command", [0.2, 0.0, 0.0]), ("touchdown_count", [3.0]),
                        ("last_swing_diagonal", [1.0])):
        dut.GetInputPort(name).FixValue(context, value)
    context.SetTime(0.135)
    port = dut.GetOutputPort("high_level_state").Eval(context)
    logged = dut.state_of_logged(0.135, x, 1.0)
    for field in ("p_com_W", "yaw", "R_WB", "v_com_B", "feet_rel_B", "last_swing_diagonal"):
        np.testing.assert_array_equal(getattr(logged, field), getattr(port, field), err_msg=field)
