"""The controller surrogate's pieces on cases with known answers, and its LeafSystem alone."""

import numpy as np
import pytest

from quadstep import aliengo
from quadstep.controller import gait
from quadstep.controller.response import response_step, sanitise_command
from quadstep.controller.stance import distribute_forces
from quadstep.controller.swing import (DESCEND_START, LIFT_END, TRAVEL_START, raibert_footholds,
                                       swing_trajectory)
from quadstep.scenario import ControllerConfig

TIMING = gait.GaitTiming(swing_duration_s=0.28, full_stance_duration_s=0.04,
                         max_swing_extension_s=0.10)
ALL_DOWN = np.ones(4, dtype=bool)


def test_gait_full_stance_then_diagonals_alternate():
    state = gait.GaitState()
    assert gait.gait_step(state, 0.03, ALL_DOWN, TIMING) == state
    state = gait.gait_step(state, 0.04, ALL_DOWN, TIMING)
    assert (state.mode, state.diagonal, state.mode_start_s) == (gait.SWING, 0, 0.04)
    np.testing.assert_array_equal(gait.swing_legs(state), [True, False, False, True])
    assert gait.swing_phase(state, 0.18, TIMING) == pytest.approx(0.5)
    # Feet down early: the swing still runs its time.
    assert gait.gait_step(state, 0.2, ALL_DOWN, TIMING).mode == gait.SWING
    state = gait.gait_step(state, 0.32, ALL_DOWN, TIMING)
    assert (state.mode, state.diagonal, state.footsteps) == (gait.FULL_STANCE, 0, 1)
    state = gait.gait_step(state, 0.36, ALL_DOWN, TIMING)
    assert (state.mode, state.diagonal) == (gait.SWING, 1)
    np.testing.assert_array_equal(gait.swing_legs(state), [False, True, True, False])


def test_gait_waits_for_late_touchdown_and_for_all_feet_down():
    state = gait.GaitState(gait.SWING, 0, 0.0, 0)
    late = np.array([True, True, True, False])
    assert gait.gait_step(state, 0.30, late, TIMING).mode == gait.SWING
    assert gait.gait_step(state, 0.33, late, TIMING).mode == gait.SWING
    assert gait.gait_step(state, 0.30, ALL_DOWN, TIMING).mode == gait.FULL_STANCE
    # Never longer than the extension.
    assert gait.gait_step(state, 0.38, late, TIMING).mode == gait.FULL_STANCE
    full = gait.GaitState(gait.FULL_STANCE, 0, 0.0, 1)
    assert gait.gait_step(full, 0.05, late, TIMING).mode == gait.FULL_STANCE
    assert gait.gait_step(full, 0.14, late, TIMING).mode == gait.SWING   # not for ever


def test_swing_trajectory_lift_travel_descend_with_clearance():
    p0 = np.array([[0.0, 0.0, 0.02], [0.1, -0.2, 0.02]])
    p1 = np.array([[0.3, 0.05, -0.01], [0.35, -0.2, 0.04]])
    s = np.linspace(0.0, 1.0, 201)
    p = np.array([swing_trajectory(si, 0.28, p0, p1, 0.08, 0.9)[0] for si in s])  # (201, 2, 3)
    apex = np.maximum(p0[:, 2], p1[:, 2]) + 0.08
    np.testing.assert_allclose(p[:, :, 2].max(axis=0), apex, atol=1e-12)
    hold = (s >= LIFT_END) & (s <= DESCEND_START)
    np.testing.assert_allclose(p[hold][:, :, 2], np.broadcast_to(apex, (hold.sum(), 2)))
    np.testing.assert_allclose(p[0], p0, atol=1e-12)
    np.testing.assert_allclose(p[-1], p1, atol=1e-12)
    # No horizontal motion before the foot has begun to lift.
    np.testing.assert_allclose(p[s <= TRAVEL_START][:, :, :2],
                               np.broadcast_to(p0[:, :2], ((s <= TRAVEL_START).sum(), 2, 2)))
    # Velocities are the derivative of the positions, and zero at both ends.
    p_a, v_a = swing_trajectory(0.3, 0.28, p0, p1, 0.08, 0.9)
    p_b, _ = swing_trajectory(0.3 + 1e-6, 0.28, p0, p1, 0.08, 0.9)
    np.testing.assert_allclose(v_a, (p_b - p_a) / (1e-6 * 0.28), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(swing_trajectory(0.0, 0.28, p0, p1, 0.08, 0.9)[1], 0.0, atol=1e-12)
    # A late touchdown keeps descending below the target.
    late_p, late_v = swing_trajectory(1.2, 0.28, p0, p1, 0.08, 0.9)
    np.testing.assert_allclose(late_p[:, 2], p1[:, 2] - 0.9 * 0.2 * 0.28)
    np.testing.assert_allclose(late_v[:, 2], -0.9)


def test_raibert_footholds():
    nominal = aliengo.STAND_FEET_B[:, :2]
    at_rest = raibert_footholds(np.array([1.0, 2.0]), 0.0, np.zeros(2), np.zeros(2), 0.0, nominal,
                                0.1, 0.36, 0.1)
    np.testing.assert_allclose(at_rest, nominal + [1.0, 2.0])
    v = np.array([0.5, 0.0])
    moving = raibert_footholds(np.zeros(2), 0.0, v, v, 0.0, nominal, 0.1, 0.36, 0.1)
    np.testing.assert_allclose(moving, nominal + v * (0.1 + 0.18))
    # Slower than the reference: step shorter (feedback), by gain * error.
    slow = raibert_footholds(np.zeros(2), 0.0, np.zeros(2), v, 0.0, nominal, 0.0, 0.36, 0.1)
    np.testing.assert_allclose(slow - nominal, np.broadcast_to(v * 0.18 - 0.1 * v, (4, 2)))


def test_force_distribution_four_feet_and_diagonal():
    m_g = aliengo.TOTAL_MASS_KG * 9.81
    r = aliengo.STAND_FEET_B
    wrench = np.array([0.0, 0.0, m_g, 0.0, 0.0, 0.0])
    f = distribute_forces(r, ALL_DOWN, wrench, 20.0, 1e-6, 0.6, 5.0)
    np.testing.assert_allclose(f[:, 2], m_g / 4, rtol=1e-4)
    np.testing.assert_allclose(f[:, :2], 0.0, atol=1e-3)
    diagonal = np.array([True, False, False, True])
    f = distribute_forces(r, diagonal, wrench, 20.0, 1e-6, 0.6, 5.0)
    np.testing.assert_allclose(f[~diagonal], 0.0)
    np.testing.assert_allclose(f[diagonal, 2], m_g / 2, rtol=1e-3)
    # On a diagonal, a forward push also asks for a moment about the line through the two
    # feet, which they cannot give: the (heavily weighted) moment wins, the push gives way.
    wrench = np.array([20.0, 0.0, m_g, 0.0, 0.0, 0.0])
    f = distribute_forces(r, diagonal, wrench, 20.0, 1e-6, 0.6, 5.0)
    moment = sum(np.cross(r[i], f[i]) for i in range(4))
    np.testing.assert_allclose(f.sum(axis=0)[2], m_g, rtol=1e-3)
    assert np.linalg.norm(moment) < 0.5
    assert 0.0 < f.sum(axis=0)[0] < 20.0
    equal = distribute_forces(r, diagonal, wrench, 1.0, 1e-6, 0.6, 5.0)
    assert np.linalg.norm(sum(np.cross(r[i], equal[i]) for i in range(4))) > 2 * np.linalg.norm(moment)


def test_force_distribution_friction_and_minimum_normal_force():
    r = aliengo.STAND_FEET_B
    f = distribute_forces(r, ALL_DOWN, np.array([400.0, 0.0, 200.0, 0, 0, 0]), 20.0, 1e-6, 0.6, 30.0)
    tangential = np.hypot(f[:, 0], f[:, 1])
    assert np.all(tangential <= 0.6 * f[:, 2] + 1e-9)
    assert np.all(f[:, 2] >= 30.0 - 1e-9)


def test_response_model_lags_more_than_one_step():
    dt, v = 0.005, np.zeros(3)
    command = np.array([1.0, 0.0, 0.0])
    history = []
    for _ in range(int(round(0.64 / dt))):  # one gait cycle: two footsteps
        previous = v
        v = response_step(v, command, dt, 0.4, [1.0, 1.0, 2.0])
        assert v[0] - previous[0] <= 1.0 * dt + 1e-12    # the acceleration limit
        history.append(v[0])
    assert history[-1] < 0.7
    for _ in range(2000):
        v = response_step(v, command, dt, 0.4, [1.0, 1.0, 2.0])
    np.testing.assert_allclose(v, command, atol=1e-6)
    np.testing.assert_allclose(response_step(np.zeros(3), command, dt, 0.4, [1, 1, 2], False),
                               command)


def test_command_sanitising():
    lower, upper = np.array([-0.5, -0.3, -0.6]), np.array([1.0, 0.3, 0.6])
    used, clamped, bad = sanitise_command([2.0, 0.5, -1.0], lower, upper)
    np.testing.assert_allclose(used, [1.0, 0.3, -0.6])
    assert clamped and not bad
    used, clamped, bad = sanitise_command([np.nan, 0.0, 0.0], lower, upper)
    np.testing.assert_allclose(used, 0.0)
    assert bad and not clamped
    used, clamped, bad = sanitise_command([0.5, 0.0, np.inf], lower, upper)
    assert bad
    used, clamped, bad = sanitise_command([0.5, -0.1, 0.2], lower, upper)
    np.testing.assert_allclose(used, [0.5, -0.1, 0.2])
    assert not clamped and not bad


def _standing_state(height=aliengo.STAND_TRUNK_HEIGHT_M):
    x = np.zeros(37)
    x[0] = 1.0
    x[6] = height
    x[7:19] = aliengo.STAND_JOINT_ANGLES
    return x


def _tick(dut, context):
    values = dut.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(values)


def test_controller_surrogate_system_outputs():
    from quadstep.controller.surrogate import ControllerSurrogate
    dut = ControllerSurrogate(ControllerConfig())
    context = dut.CreateDefaultContext()
    # Before the first tick: the stand pose, no torque.
    np.testing.assert_allclose(dut.GetOutputPort("desired_state").Eval(context),
                               np.r_[aliengo.STAND_JOINT_ANGLES, np.zeros(12)])
    np.testing.assert_allclose(dut.GetOutputPort("feedforward_torque").Eval(context), 0.0)
    dut.GetInputPort("robot_state").FixValue(context, _standing_state())
    dut.GetInputPort("foot_forces").FixValue(context, np.full(4, 57.0))
    dut.GetInputPort("velocity_command").FixValue(context, np.zeros(3))
    _tick(dut, context)
    # Standing: the knees (calf) push the trunk up, about m g / 4 per foot.
    tau = dut.GetOutputPort("feedforward_torque").Eval(context).reshape(4, 3)
    _, J = aliengo.leg_kinematics(aliengo.STAND_JOINT_ANGLES)
    f_B = np.array([np.linalg.solve(-J[i].T, tau[i]) for i in range(4)])
    np.testing.assert_allclose(f_B[:, 2].sum(), aliengo.TOTAL_MASS_KG * 9.81, rtol=0.05)
    dut.GetInputPort("velocity_command").FixValue(context, [2.0, 0.5, -1.0])
    _tick(dut, context)
    np.testing.assert_allclose(dut.GetOutputPort("clamped_command").Eval(context), [1.0, 0.3, -0.6])
    np.testing.assert_allclose(dut.GetOutputPort("command_status").Eval(context), [1.0, 0.0])
    reference = dut.GetOutputPort("reference_velocity").Eval(context)
    # One 5 ms tick of the lag, capped by the acceleration limit (3 m/s^2).
    np.testing.assert_allclose(reference[0], 3.0 * 0.005)
    np.testing.assert_allclose(dut.GetOutputPort("gait_state").Eval(context)[:2], [0, -1])
    # A non-finite command becomes a stop and is flagged.
    dut.GetInputPort("velocity_command").FixValue(context, [np.nan, 0.0, 0.0])
    _tick(dut, context)
    np.testing.assert_allclose(dut.GetOutputPort("clamped_command").Eval(context), 0.0)
    np.testing.assert_allclose(dut.GetOutputPort("command_status").Eval(context), [0.0, 1.0])
    assert np.all(np.isfinite(dut.GetOutputPort("desired_state").Eval(context)))


def test_controller_surrogate_swings_the_first_diagonal_with_clearance():
    from quadstep.controller.surrogate import ControllerSurrogate
    config = ControllerConfig()
    dut = ControllerSurrogate(config)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("robot_state").FixValue(context, _standing_state())
    dut.GetInputPort("foot_forces").FixValue(context, np.full(4, 57.0))
    dut.GetInputPort("velocity_command").FixValue(context, np.zeros(3))
    heights = []
    period = config.control_period_s
    for k in range(int(round(0.3 / period))):
        context.SetTime(k * period)
        _tick(dut, context)
        q = dut.GetOutputPort("desired_state").Eval(context)[:12]
        heights.append(aliengo.leg_forward_kinematics(q)[:, 2])
    heights = np.array(heights)
    mode = dut.GetOutputPort("gait_state").Eval(context)
    assert (mode[0], mode[1]) == (gait.SWING, 0)
    stand_z = aliengo.STAND_FEET_B[0, 2]
    # FL and RR rise by the clearance (the trunk does not move here); FR and RL stay down.
    lift = heights.max(axis=0) - stand_z
    np.testing.assert_allclose(lift[[0, 3]], config.swing_clearance_m, atol=0.005)
    np.testing.assert_allclose(lift[[1, 2]], 0.0, atol=0.002)


def test_command_gain_scales_the_reference():
    from quadstep.controller.trot import TrotController, TrotMemory, default_memory
    controller = TrotController(ControllerConfig(command_gain=[0.95, 1.0, 1.0]))
    memory = default_memory()
    state = _standing_state()
    for k in range(400):
        memory = controller.tick(memory, k * 0.005, state, np.full(4, 57.0), [1.0, 0.2, 0.0])
    np.testing.assert_allclose(TrotMemory(memory).reference, [0.95, 0.2, 0.0], atol=1e-5)
    np.testing.assert_allclose(TrotMemory(memory).command, [1.0, 0.2, 0.0])


def test_bad_controller_configuration_is_a_usage_error_naming_the_field():
    from quadstep.controller.trot import TrotController
    from quadstep.errors import UsageError
    with pytest.raises(UsageError, match="controller.control_period_s"):
        TrotController(ControllerConfig(control_period_s=0.0))
    with pytest.raises(UsageError, match="controller.command_lower"):
        TrotController(ControllerConfig(command_lower=[1.0, 0.0, 0.0], command_upper=[0.5, 0.3, 0.6]))
    with pytest.raises(UsageError, match="controller.command_gain"):
        TrotController(ControllerConfig(command_gain=[1.0, 1.0]))


def test_bounded_force_distribution_holds_the_vertical_force_when_a_foot_would_pull():
    # The swing pair's partner just landed (three feet down) and the trunk must roll back:
    # the unconstrained least squares asks the landed foot to pull.
    m_g = aliengo.TOTAL_MASS_KG * 9.81
    r = aliengo.STAND_FEET_B
    three = np.array([True, False, True, True])
    wrench = np.array([0.0, 0.0, m_g, -30.0, 0.0, 0.0])
    unconstrained = distribute_forces(r, three, wrench, 20.0, 1e-6, 10.0, -1e6)
    assert unconstrained[2, 2] < 0.0
    bounded = distribute_forces(r, three, wrench, 20.0, 1e-6, 10.0, 25.0, bounded=True)
    np.testing.assert_allclose(bounded[2, 2], 25.0)
    np.testing.assert_allclose(bounded[:, 2].sum(), m_g, rtol=0.02)
    # Clipped afterwards, the other two keep their share: far more than the weight.
    clipped = distribute_forces(r, three, wrench, 20.0, 1e-6, 10.0, 25.0)
    assert clipped[:, 2].sum() > 1.2 * m_g
    # Where nothing would pull, bounded and clipped agree.
    level = np.array([0.0, 0.0, m_g, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(distribute_forces(r, ALL_DOWN, level, 20.0, 1e-6, 0.6, 5.0, True),
                               distribute_forces(r, ALL_DOWN, level, 20.0, 1e-6, 0.6, 5.0))


def _asked_vertical_force(dut, context):
    """Sum of the stance feet's normal forces that the feed-forward torques ask for (N)."""
    tau = dut.GetOutputPort("feedforward_torque").Eval(context).reshape(4, 3)
    _, J = aliengo.leg_kinematics(aliengo.STAND_JOINT_ANGLES)
    return sum(np.linalg.solve(-J[i].T, tau[i])[2] for i in range(4))


def test_controller_surrogate_bounded_forces_do_not_push_the_trunk_up_while_it_rolls():
    from quadstep.controller.surrogate import ControllerSurrogate
    rolling = _standing_state()
    rolling[19] = -4.0   # rolling right at 4 rad/s: the right feet would have to pull
    totals = {}
    for bounded in (False, True):
        dut = ControllerSurrogate(ControllerConfig(force_distribution_bounded=bounded,
                                                   force_distribution_friction_cone=False))
        context = dut.CreateDefaultContext()
        dut.GetInputPort("robot_state").FixValue(context, rolling)
        dut.GetInputPort("foot_forces").FixValue(context, np.full(4, 57.0))
        dut.GetInputPort("velocity_command").FixValue(context, np.zeros(3))
        _tick(dut, context)
        totals[bounded] = _asked_vertical_force(dut, context)
    m_g = aliengo.TOTAL_MASS_KG * 9.81
    # Bounded: about the weight (the left pair trades a little lift for roll moment);
    # clipped: the right feet are raised to the floor and the left keep their share.
    assert abs(totals[True] - m_g) < 0.12 * m_g
    assert totals[False] > 1.3 * m_g


# Three feet down on a stair descent (the force distribution's inputs recorded at 2.925 s of
# tuning seed 7's A* run with the clipped distribution, 5 ms before its 45 deg roll): FR and RR
# just beside the CoM on the right, RL far behind on the left, FL late in the air; the centre
# of mass lies beside their triangle.
STAIR_R = np.array([[0.425, 0.133, -0.394], [0.061, -0.122, -0.396],
                    [-0.419, 0.151, -0.355], [-0.059, -0.135, -0.392]])
STAIR_STANCE = np.array([False, True, True, True])
STAIR_WRENCH = np.array([-20.1, -25.1, 235.2, 3.57, -7.30, 3.71])


def _moment(r, f):
    return sum(np.cross(r[i], f[i]) for i in range(4))


def _nnls_reference(r, stance, wrench, rotational_weight, regularisation, mu, floor, edges):
    """The friction-cone force distribution built explicitly and solved by scipy's bounded
    least squares (BVLS; scipy's own nnls is avoided: it corrupts the heap on some inputs in
    scipy 1.17: a double free)."""
    from scipy.optimize import lsq_linear
    legs = np.flatnonzero(stance)
    n = len(legs)
    angle = 2 * np.pi * np.arange(edges) / edges
    E = np.stack([mu * np.cos(angle), mu * np.sin(angle), np.ones(edges)])
    A = np.zeros((6, 3 * n))
    B = np.zeros((3 * n, edges * n))
    f0 = np.zeros(3 * n)
    for i, leg in enumerate(legs):
        x, y, z = r[leg]
        A[:3, 3 * i:3 * i + 3] = np.eye(3)
        A[3:, 3 * i:3 * i + 3] = [[0, -z, y], [z, 0, -x], [-y, x, 0]]
        B[3 * i:3 * i + 3, edges * i:edges * (i + 1)] = E
        f0[3 * i + 2] = floor
    W = np.array([1, 1, 1, rotational_weight, rotational_weight, rotational_weight])
    M = np.vstack([W[:, None] * A @ B, np.sqrt(regularisation) * B, 1e-4 * np.eye(edges * n)])
    d = np.concatenate([W * (wrench - A @ f0), -np.sqrt(regularisation) * f0,
                        np.zeros(edges * n)])
    c = lsq_linear(M, d, bounds=(0.0, np.inf), method="bvls", tol=1e-12).x
    forces = np.zeros((4, 3))
    forces[legs] = (f0 + B @ c).reshape(n, 3)
    return forces


def test_friction_cone_distribution_keeps_the_moment_that_clipping_loses():
    args = (STAIR_R, STAIR_STANCE, STAIR_WRENCH, 20.0, 1e-4, 0.6, 25.0)
    clipped = distribute_forces(*args, bounded=True)
    cone = distribute_forces(*args, bounded=True, friction_cone=True)
    # The bounded least squares leans on tangential forces far beyond the cone; clipped into
    # it, the roll moment they balanced turns into a large one of the other sign.
    assert _moment(STAIR_R, clipped)[0] < -30.0
    # Inside the cone by construction, the roll moment is the one asked for, within 1 N m,
    # and the horizontal force gives way instead.
    np.testing.assert_allclose(_moment(STAIR_R, cone), STAIR_WRENCH[3:], atol=1.0)
    tangential = np.hypot(cone[:, 0], cone[:, 1])
    assert np.all(tangential <= 0.6 * cone[:, 2] + 1e-9)
    assert np.all(cone[STAIR_STANCE, 2] >= 25.0 - 1e-9)
    np.testing.assert_array_equal(cone[~STAIR_STANCE], 0.0)


def test_friction_cone_distribution_is_the_bounded_one_where_no_constraint_binds():
    m_g = aliengo.TOTAL_MASS_KG * 9.81
    r = aliengo.STAND_FEET_B
    for stance in (ALL_DOWN, np.array([True, False, False, True])):
        wrench = np.array([8.0, -5.0, m_g, 1.0, -2.0, 0.5])
        bounded = distribute_forces(r, stance, wrench, 20.0, 1e-4, 0.6, 25.0, bounded=True)
        cone = distribute_forces(r, stance, wrench, 20.0, 1e-4, 0.6, 25.0, friction_cone=True)
        np.testing.assert_allclose(cone, bounded, atol=0.05)


def test_friction_cone_distribution_is_the_nonnegative_least_squares_of_its_pyramid():
    from hypothesis import given, settings, strategies as st
    from quadstep.controller.stance import FRICTION_EDGES

    @settings(max_examples=150, deadline=None, database=None)
    @given(st.integers(0, 2 ** 32 - 1))
    def check(seed):
        rng = np.random.default_rng(seed)
        r = aliengo.STAND_FEET_B + rng.normal(0.0, 0.12, (4, 3))
        stance = rng.random(4) < 0.7
        wrench = np.concatenate([rng.normal(0.0, 60.0, 3) + [0, 0, 200.0],
                                 rng.normal(0.0, 40.0, 3)])
        mu, floor = rng.uniform(0.3, 1.0), rng.uniform(0.0, 40.0)
        f = distribute_forces(r, stance, wrench, 20.0, 1e-4, mu, floor, friction_cone=True)
        np.testing.assert_array_equal(f[~stance], 0.0)
        assert np.all(np.hypot(f[:, 0], f[:, 1]) <= mu * f[:, 2] + 1e-6)
        assert np.all(f[stance, 2] >= floor - 1e-9)
        expected = _nnls_reference(r, stance, wrench, 20.0, 1e-4, mu, floor, FRICTION_EDGES)
        np.testing.assert_allclose(f, expected, atol=0.05)

    check()
