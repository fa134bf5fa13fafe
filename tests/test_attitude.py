"""The attitude correction of the first footstep: its fit, its file, and the planner's use."""

import dataclasses
import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from quadstep.errors import UsageError
from quadstep.interfaces import HighLevelState, tilt_of_rotation
from quadstep.motion_models.attitude import (ANGLE_SCALE_RAD, ATTITUDE_FILE, FEATURE_NAMES,
                                             LEVEL_CHANGE_M, OUTPUTS, SPEED_SCALE_MPS,
                                             TILT_FEATURES, AttitudeCorrection,
                                             attitude_features, fit_attitude_correction,
                                             regime_of)
from quadstep.motion_models.terrain import MAX_LEVEL_CHANGE_M
from quadstep.perception.costmap import distance_to_unsafe_m
from quadstep.perception.grid import FootCostmap
from quadstep.planning import PlannerState, astar_plan
from test_planning import Config, corridor, costmap, linear_models, start_state

CDM_DY, FDM_DY, CVM_VY = OUTPUTS.index("cdm_dy"), OUTPUTS.index("fdm_dy"), OUTPUTS.index("cvm_vy")
CDM_DX, FDM_DX = OUTPUTS.index("cdm_dx"), OUTPUTS.index("fdm_dx")
N_FEATURES = len(FEATURE_NAMES)


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_tilt_of_rotation_reads_roll_and_pitch_whatever_the_heading():
    assert_allclose(tilt_of_rotation(rot_x(0.1)), [0.1, 0.0], atol=1e-12)
    assert_allclose(tilt_of_rotation(rot_y(-0.05)), [0.0, -0.05], atol=1e-12)
    # Z-Y-X: yaw, then pitch, then roll.
    R = rot_z(2.0) @ rot_y(0.04) @ rot_x(-0.03)
    assert_allclose(tilt_of_rotation(R), [-0.03, 0.04], atol=1e-12)
    assert tilt_of_rotation(np.stack([R, np.eye(3)])).shape == (2, 2)


def test_regime_is_a_level_change_under_the_swing_feet_or_the_stance_pair():
    big, small = LEVEL_CHANGE_M + 0.005, LEVEL_CHANGE_M - 0.005
    dh = [[0, 0], [big, 0], [0, -big], [small, -small], [0, 0], [0, 0],
          [MAX_LEVEL_CHANGE_M + 0.1, 0], [math.nan, 0]]
    tilt = [0, 0, 0, 0, -big, small, 0, 0]
    assert regime_of(dh, tilt).tolist() == [0, 1, 1, 0, 1, 0, 0, 0]


def test_fit_recovers_known_weights_per_diagonal_and_regime():
    rng = np.random.default_rng(0)
    n = 8000
    roll, pitch = rng.normal(0, 0.006, n), rng.normal(0, 0.004, n)
    diagonal, regime = rng.integers(0, 2, n), rng.integers(0, 2, n)
    speed_change = rng.uniform(-0.8, 0.8, n)
    truth = rng.normal(0, 0.02, (2, 2, N_FEATURES, 8))
    X = attitude_features(roll, pitch, speed_change)
    Y = np.einsum("nk,nko->no", X, truth[diagonal, regime]) + rng.normal(0, 0.002, (n, 8))
    model = fit_attitude_correction(X, diagonal, regime, Y, alpha=1e-6)
    assert_allclose(model.weights, truth, atol=2e-3)
    # The correction is that map: a roll of one scale unit adds the roll row, speeding up
    # by one scale unit the speed-up row, slowing down the slow-down row.
    got = model.correction(ANGLE_SCALE_RAD, 0.0, 1, 0)[0]
    assert_allclose(got, model.weights[1, 0, 0] + model.weights[1, 0, 1], atol=1e-12)
    w = model.weights[0, 1]
    assert_allclose(model.correction(0.0, 0.0, 0, 1, 2 * SPEED_SCALE_MPS)[0], w[0] + 2 * w[3],
                    atol=1e-12)
    assert_allclose(model.correction(0.0, 0.0, 0, 1, -SPEED_SCALE_MPS)[0], w[0] + w[4],
                    atol=1e-12)
    # The planner's offsets: the tilt's part, then the two slopes, per regime.
    offsets = model.offsets(ANGLE_SCALE_RAD, 0.0, 1)
    assert offsets.shape == (2, 3, 8)
    assert_allclose(offsets[1, 0], model.weights[1, 1, 0] + model.weights[1, 1, 1], atol=1e-12)
    assert_allclose(offsets[:, 1:], model.weights[1, :, 3:], atol=0)
    assert model.meta["samples"][0][1] == int(((diagonal == 0) & (regime == 1)).sum())


def test_the_speed_change_features_are_one_sided():
    X = attitude_features([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.3, -0.2, 0.0])
    assert_allclose(X[:, 3], [0.3 / SPEED_SCALE_MPS, 0.0, 0.0])
    assert_allclose(X[:, 4], [0.0, 0.2 / SPEED_SCALE_MPS, 0.0])
    assert_allclose(attitude_features(0.01, 0.0), [[1.0, 1.0, 0.0, 0.0, 0.0]])


def test_ridge_shrinks_the_slopes_not_the_constant():
    rng = np.random.default_rng(1)
    n = 200
    X = attitude_features(rng.normal(0, 0.005, n), rng.normal(0, 0.005, n))
    Y = np.zeros((n, 8))
    Y[:, CDM_DY] = 0.03 + 0.02 * X[:, 1]
    zeros = np.zeros(n, int)
    strong = fit_attitude_correction(X, zeros, zeros, Y, alpha=1e9)
    assert strong.weights[0, 0, 0, CDM_DY] == pytest.approx(0.03, abs=1e-3)
    assert abs(strong.weights[0, 0, 1, CDM_DY]) < 1e-4
    # A diagonal or regime without samples gets no correction.
    assert_allclose(strong.weights[1], 0.0)
    assert_allclose(strong.weights[0, 1], 0.0)


def test_save_load_round_trip_and_bad_files(tmp_path):
    size = 2 * 2 * N_FEATURES * 8
    model = AttitudeCorrection(np.arange(size, dtype=float).reshape(2, 2, N_FEATURES, 8) * 1e-3,
                               {"walks": 3})
    model.save(tmp_path)
    back = AttitudeCorrection.load(tmp_path)
    assert_allclose(back.weights, model.weights)
    assert back.meta == {"walks": 3}
    assert AttitudeCorrection.load(tmp_path / "nowhere") is None
    path = tmp_path / ATTITUDE_FILE
    document = json.loads(path.read_text())
    # A file from before the speed change terms (tilt features only) loads with them zero.
    tilt = dict(document, features=list(TILT_FEATURES),
                weights=np.array(document["weights"])[:, :, :len(TILT_FEATURES)].tolist())
    path.write_text(json.dumps(tilt))
    old = AttitudeCorrection.load(tmp_path)
    assert_allclose(old.weights[:, :, :len(TILT_FEATURES)], model.weights[:, :, :len(TILT_FEATURES)])
    assert not old.weights[:, :, len(TILT_FEATURES):].any()
    path.write_text(json.dumps(dict(document, features=["1", "roll"])))
    with pytest.raises(UsageError, match="features"):
        AttitudeCorrection.load(tmp_path)
    document["weights"] = [[1.0, 2.0]]
    path.write_text(json.dumps(document))
    with pytest.raises(UsageError, match="weights must be"):
        AttitudeCorrection.load(tmp_path)
    document["angle_scale_rad"] = 1.0
    path.write_text(json.dumps(document))
    with pytest.raises(UsageError, match="angle scale"):
        AttitudeCorrection.load(tmp_path)


def test_planner_state_carries_the_tilt_of_the_high_level_state():
    feet = np.array([[0.25, 0.13, -0.37], [0.25, -0.13, -0.37],
                     [-0.25, 0.13, -0.37], [-0.25, -0.13, -0.37]])
    state = HighLevelState(p_com_W=np.array([1.0, 0.0, 0.4]), yaw=0.3,
                           R_WB=rot_z(0.3) @ rot_y(0.02) @ rot_x(-0.01), feet_rel_B=feet,
                           last_swing_diagonal=0)
    start = PlannerState.from_high_level_state(state)
    assert (start.roll, start.pitch) == pytest.approx((-0.01, 0.02), abs=1e-12)
    assert PlannerState.from_feet_rel_B([0, 0], 0.0, feet).roll == 0.0


def sideways_correction(cdm_dy=0.0, fdm_dy=0.0, cvm_vy=0.0, per_roll=0.0, regimes=(0, 1)):
    """A correction that moves the CoM, the swing feet or the next vy sideways: a constant,
    and `per_roll` (m per scale unit of roll) on the CoM and the feet, in `regimes`."""
    w = np.zeros((2, 2, N_FEATURES, 8))
    for g in regimes:
        w[:, g, 0, CDM_DY], w[:, g, 0, FDM_DY], w[:, g, 0, CVM_VY] = cdm_dy, fdm_dy, cvm_vy
        w[:, g, 1, CDM_DY] = w[:, g, 1, FDM_DY] = per_roll
    return AttitudeCorrection(w)


def test_the_correction_bends_the_first_footstep_only():
    models, config, goal = linear_models(), Config(horizon=3), (3.0, 0.0)
    start = start_state()
    plain = astar_plan(start, goal, models, costmap(corridor), config)
    bent = astar_plan(start, goal, models, costmap(corridor), config,
                      attitude=sideways_correction(cdm_dy=0.02, fdm_dy=0.03))
    assert_allclose(bent.commands, plain.commands)
    assert_allclose(bent.com_poses_W[:, 1] - plain.com_poses_W[:, 1], 0.02, atol=1e-12)
    assert_allclose(bent.footholds_W[0, :, 1] - plain.footholds_W[0, :, 1], 0.03, atol=1e-12)
    # The second footstep swings the other pair, from the first one's CoM: its feet are
    # predicted as without the correction (this linear model ignores the feet).
    assert_allclose(bent.footholds_W[1, :, 1], plain.footholds_W[1, :, 1], atol=1e-12)
    # Rolled: the roll term acts (0.01 m per scale unit), and in the world frame.
    rolled = start_state(yaw=math.pi / 2)
    rolled.roll = 2 * ANGLE_SCALE_RAD
    a = astar_plan(rolled, (0.0, 3.0), models, costmap(lambda x, y: np.abs(x) > 0.5,
                                                     (-0.6, 0.6), (-1.0, 4.0)),
                   config, attitude=sideways_correction(per_roll=0.01))
    b = astar_plan(rolled, (0.0, 3.0), models, costmap(lambda x, y: np.abs(x) > 0.5,
                                                     (-0.6, 0.6), (-1.0, 4.0)), config)
    # Heading +y: the base's +y is the world's -x.
    assert_allclose(a.com_poses_W[0, 0] - b.com_poses_W[0, 0], -0.02, atol=1e-12)
    assert_allclose(a.com_poses_W[0, 1] - b.com_poses_W[0, 1], 0.0, atol=1e-12)


def test_the_first_footstep_is_bent_by_its_own_speed_change():
    """Speeding up by dv moves the first footstep by dv / SPEED_SCALE_MPS times the speed-up
    row, slowing down by the slow-down row; the tilt's constant acts whatever the command."""
    models, goal = linear_models(), (3.0, 0.0)
    start = start_state()                       # v_com 1 m/s
    w = np.zeros((2, 2, N_FEATURES, 8))
    w[:, :, 3, [CDM_DX, FDM_DX]] = 0.01         # +1 cm per scale unit of speeding up
    w[:, :, 4, [CDM_DX, FDM_DX]] = -0.02        # -2 cm per scale unit of slowing down
    w[:, :, 0, CDM_DY] = 0.005
    bent_by = AttitudeCorrection(w)
    signs = []
    for speed in (0.4, 1.0, 1.3):
        slow = dataclasses.replace(start, v_com_B=np.array([speed, 0.0, 0.0]))
        config = Config(horizon=1)
        plain = astar_plan(slow, goal, models, costmap(corridor), config)
        bent = astar_plan(slow, goal, models, costmap(corridor), config, attitude=bent_by)
        assert_allclose(bent.commands, plain.commands)
        dv = plain.commands[0, 0] - speed
        expected = (0.01 * max(dv, 0.0) - 0.02 * max(-dv, 0.0)) / SPEED_SCALE_MPS
        assert_allclose(bent.com_poses_W[0, :2] - plain.com_poses_W[0, :2], [expected, 0.005],
                        atol=1e-12)
        assert_allclose(bent.footholds_W[0, :, 0] - plain.footholds_W[0, :, 0], expected,
                        atol=1e-12)
        signs.append(np.sign(round(dv, 6)))
    assert signs == [1.0, 0.0, -1.0]     # it sped up, held the speed, slowed down


def test_the_correction_can_make_every_first_step_unsafe():
    """A gap beside the rear right foot's path: straight on is safe; bent 10 cm to the
    right, the rear right foot lands in it whatever the command (it moves along x only)."""
    models, config = linear_models(), Config(horizon=2)
    map_ = costmap(lambda x, y: corridor(x, y) | ((x > -0.35) & (x < 0.45) & (y < -0.20)))
    start = start_state()      # diagonal 0 swings: FL and RR (-0.25, -0.13)
    plain = astar_plan(start, (3.0, 0.0), models, map_, config)
    assert plain.status == "horizon" and plain.depth == 2
    bent = astar_plan(start, (3.0, 0.0), models, map_, config,
                      attitude=sideways_correction(fdm_dy=-0.10))
    assert bent.status == "no_safe_step" and bent.depth == 0
    # The same correction in the level-change regime alone: on this flat map it never acts.
    level_only = astar_plan(start, (3.0, 0.0), models, map_, config,
                            attitude=sideways_correction(fdm_dy=-0.10, regimes=(1,)))
    assert_allclose(level_only.com_poses_W, plain.com_poses_W)
    assert_allclose(level_only.footholds_W, plain.footholds_W)


def test_a_step_under_the_footholds_selects_the_level_change_regime():
    """A 5 cm step that the first footstep's front foot lands on: the level-change
    correction acts, the level one does not."""
    models, config = linear_models(), Config(horizon=1)
    flat = costmap(corridor)
    unsafe = corridor(*np.moveaxis(flat.geometry.cell_centers(), -1, 0))
    step = FootCostmap(flat.geometry, np.where(flat.geometry.cell_centers()[..., 0] > 0.5,
                                               0.05, 0.0), np.ones(unsafe.shape, bool), unsafe,
                       distance_to_unsafe_m(unsafe, flat.geometry.resolution))
    start = start_state()          # FL lands near x = 0.85 at 1 m/s
    plain = astar_plan(start, (3.0, 0.0), models, step, config)
    assert plain.commands[0, 0] == 1.0 and plain.footholds_W[0, 0, 0] > 0.5
    level = astar_plan(start, (3.0, 0.0), models, step, config,
                       attitude=sideways_correction(cdm_dy=0.02, regimes=(0,)))
    change = astar_plan(start, (3.0, 0.0), models, step, config,
                        attitude=sideways_correction(cdm_dy=0.02, regimes=(1,)))
    assert_allclose(level.com_poses_W, plain.com_poses_W)
    assert_allclose(change.com_poses_W[0, 1] - plain.com_poses_W[0, 1], 0.02, atol=1e-12)
    # The regime picks an offset; it is not a price (it once overwrote the start's cost so
    # far, g, in the search): f = the footsteps' costs + h, with the first step in the
    # level-change regime as in any other.
    h = config.goal_weight_per_m * np.hypot(*(change.com_poses_W[-1, :2] - (3.0, 0.0)))
    assert_allclose(change.cost, change.step_costs.sum() + h, rtol=1e-12)
    assert_allclose(plain.cost, plain.step_costs.sum()
                    + config.goal_weight_per_m * np.hypot(*(plain.com_poses_W[-1, :2] - (3.0, 0.0))),
                    rtol=1e-12)


def test_planner_system_reads_the_tilt_and_applies_the_model_sets_correction():
    from test_planning import FEET
    from test_planning_system import first_plan

    models = linear_models()
    models.attitude = sideways_correction(per_roll=0.01)
    v = np.array([0.5, 0.0, 0.0])
    state = HighLevelState(p_com_W=np.array([0.0, 0.0, 0.38]), yaw=0.0, v_com_B=v,
                           v_com_prev_B=v, feet_rel_B=np.c_[FEET, -0.38 * np.ones(4)], v_ref=v,
                           v_ref_prev=v, R_WB=rot_x(3 * ANGLE_SCALE_RAD), last_swing_diagonal=1)

    def first_com_y(**config):
        dut, plan = first_plan(models, state, **config)
        return dut, plan.com_poses_W[0, 1]

    on, y_on = first_com_y()
    off, y_off = first_com_y(attitude_correction=False)
    assert on.planner.attitude is models.attitude and off.planner.attitude is None
    # Rolled by 3 scale units at 0.01 m each; the tilted feet add their own small offset
    # to both, so compare the two.
    assert y_on - y_off == pytest.approx(0.03, abs=1e-9)
