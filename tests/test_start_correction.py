"""The start correction of the footstep from a run's first touchdown: its fit, its file, and
the planner's use (motion_models/start.py)."""

import dataclasses
import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from quadstep.errors import UsageError
from quadstep.motion_models.attitude import OUTPUTS, SPEED_SCALE_MPS, AttitudeCorrection
from quadstep.motion_models.start import (FEATURE_NAMES, MIN_SLOPE_SAMPLES, START_FILE,
                                          StartCorrection, fit_start_correction,
                                          is_first_touchdown, start_features)
from quadstep.planning import astar_plan
from test_planning import Config, corridor, costmap, linear_models, start_state

CDM_DX, FDM_DX, FDM_DY = OUTPUTS.index("cdm_dx"), OUTPUTS.index("fdm_dx"), OUTPUTS.index("fdm_dy")


def short_start(per_speed_up=-0.01, constant=0.0, diagonal=None):
    """Lands the first-touchdown footstep `constant` plus `per_speed_up` per scale unit of
    speeding up further along x (CoM and feet), for one diagonal or both."""
    w = np.zeros((2, len(FEATURE_NAMES), len(OUTPUTS)))
    for d in ((0, 1) if diagonal is None else (diagonal,)):
        w[d, 0, [CDM_DX, FDM_DX]] = constant
        w[d, 1, [CDM_DX, FDM_DX]] = per_speed_up
    return StartCorrection(w, (-1.0, 1.0))


def first_touchdown(speed=0.6, swing=0):
    """A start moving at `speed` (its first command 1.0 m/s) whose previous CoM velocity is
    zero (no touchdown before)."""
    return dataclasses.replace(start_state(speed=speed, swing=swing),
                               v_com_prev_B=np.zeros(3), v_ref=np.array([1.0, 0.0, 0.0]),
                               v_ref_prev=np.zeros(3))


def test_the_fit_recovers_a_known_correction_per_diagonal():
    rng = np.random.default_rng(0)
    dv = rng.uniform(-0.3, 0.4, 60)
    diagonal = np.r_[np.zeros(30, int), np.ones(30, int)]
    W = rng.normal(0.0, 0.01, (2, len(FEATURE_NAMES), len(OUTPUTS)))
    Y = np.einsum("nk,nko->no", start_features(dv), W[diagonal])
    fit = fit_start_correction(dv, diagonal, Y)
    assert_allclose(fit.weights, W, atol=1e-12)
    assert fit.meta["samples"] == [30, 30]
    assert_allclose(fit.correction(dv, diagonal), Y, atol=1e-12)
    assert fit.speed_change_range_mps == (dv.min(), dv.max())


def test_a_slope_needs_starts_that_span_a_speed_scale_and_the_range_holds_it():
    # Starts at 0.63 m/s commanded 0.6-1.0 m/s: one slows down (by 0.03), the rest speed up.
    dv = np.r_[-0.03, np.linspace(0.07, 0.37, 2 * MIN_SLOPE_SAMPLES)]
    Y = np.zeros((len(dv), len(OUTPUTS)))
    Y[:, FDM_DX] = -0.005 - 0.01 * np.maximum(dv, 0.0) / SPEED_SCALE_MPS
    Y[0, FDM_DX] = 0.05                 # the one slowing start: no slope from it
    fit = fit_start_correction(dv, np.ones(len(dv), int), Y)
    assert fit.weights[1, 2, FDM_DX] == 0.0
    assert fit.weights[1, 1, FDM_DX] != 0.0
    # Beyond the speed changes fitted on, the correction is the one at their edge.
    lo, hi = fit.speed_change_range_mps
    assert (lo, hi) == pytest.approx((-0.03, 0.37))
    at = fit.correction(np.array([-0.5, lo, 0.9, hi]), 1)
    assert_allclose(at[0], at[1])
    assert_allclose(at[2], at[3])
    # Too few speeding up: the constant alone.
    few = fit_start_correction(dv[:MIN_SLOPE_SAMPLES], np.ones(MIN_SLOPE_SAMPLES, int),
                               Y[:MIN_SLOPE_SAMPLES])
    assert few.weights[1, 1, FDM_DX] == 0.0 and few.weights[1, 0, FDM_DX] != 0.0


def test_a_diagonal_without_starts_gets_nothing_and_an_unvaried_term_no_slope():
    dv = np.array([0.2, 0.3, 0.4])       # only speeding up: no slow-down slope to fit
    Y = np.zeros((3, len(OUTPUTS)))
    Y[:, FDM_DX] = -0.01 - 0.005 * dv / SPEED_SCALE_MPS
    fit = fit_start_correction(dv, np.ones(3, int), Y)
    assert_allclose(fit.weights[0], 0.0)
    assert_allclose(fit.weights[1, :, FDM_DX], [-0.01, -0.005, 0.0], atol=1e-12)


def test_first_touchdown_means_a_first_command_and_a_previous_velocity_of_exactly_zero():
    moving = [1.0, 0.0, 0.0]
    assert is_first_touchdown([0.0, 0.0, 0.0], moving)
    assert not is_first_touchdown([1e-9, 0.0, 0.0], moving)
    assert not is_first_touchdown([0.0, 0.0, -0.1], moving)
    # The standing start itself: no command executed yet.
    assert not is_first_touchdown([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])


def test_the_file_round_trips_and_a_foreign_one_is_refused(tmp_path):
    model = short_start(-0.01, 0.002)
    model.meta["samples"] = [0, 5]
    model.save(tmp_path)
    back = StartCorrection.load(tmp_path)
    assert_allclose(back.weights, model.weights)
    assert back.meta == {"samples": [0, 5]}
    assert back.speed_change_range_mps == (-1.0, 1.0)
    assert StartCorrection.load(tmp_path / "nowhere") is None
    document = json.loads((tmp_path / START_FILE).read_text())
    document["features"] = ["1", "roll"]
    (tmp_path / START_FILE).write_text(json.dumps(document))
    with pytest.raises(UsageError, match="start.json"):
        StartCorrection.load(tmp_path)
    model.save(tmp_path)
    document = json.loads((tmp_path / START_FILE).read_text())
    del document["speed_change_range_mps"]
    (tmp_path / START_FILE).write_text(json.dumps(document))
    with pytest.raises(UsageError, match="speed_change_range_mps"):
        StartCorrection.load(tmp_path)


def test_the_planner_corrects_only_a_first_touchdowns_first_footstep():
    models, config, goal = linear_models(), Config(horizon=3), (3.0, 0.0)
    correction = short_start(-0.01, 0.002)
    start = first_touchdown(0.6)
    plain = astar_plan(start, goal, models, costmap(corridor), config)
    bent = astar_plan(start, goal, models, costmap(corridor), config,
                      start_correction=correction)
    assert_allclose(bent.commands, plain.commands)
    dv = plain.commands[0, 0] - 0.6
    expected = 0.002 - 0.01 * max(dv, 0.0) / SPEED_SCALE_MPS
    assert dv > 0
    assert_allclose(bent.com_poses_W[:, 0] - plain.com_poses_W[:, 0], expected, atol=1e-12)
    assert_allclose(bent.footholds_W[0, :, 0] - plain.footholds_W[0, :, 0], expected, atol=1e-12)
    # Not from the standing start (no command executed yet), nor from a state that had a
    # touchdown before: the same plan as without it.
    standing = dataclasses.replace(start, v_com_B=np.zeros(3), v_ref=np.zeros(3))
    assert_allclose(astar_plan(standing, goal, models, costmap(corridor), config,
                               start_correction=correction).com_poses_W,
                    astar_plan(standing, goal, models, costmap(corridor), config).com_poses_W)
    later = start_state(speed=0.6)
    assert_allclose(astar_plan(later, goal, models, costmap(corridor), config,
                               start_correction=correction).com_poses_W,
                    astar_plan(later, goal, models, costmap(corridor), config).com_poses_W)
    # Its swing diagonal's own: a correction of the other diagonal does nothing.
    other = short_start(-0.01, 0.002, diagonal=1)
    assert_allclose(astar_plan(start, goal, models, costmap(corridor), config,
                               start_correction=other).com_poses_W, plain.com_poses_W)


def test_the_start_and_attitude_corrections_add():
    models, config, goal = linear_models(), Config(horizon=1), (3.0, 0.0)
    w = np.zeros((2, 2, 5, len(OUTPUTS)))
    w[:, :, 0, FDM_DY] = 0.01
    attitude = AttitudeCorrection(w)
    start = first_touchdown(0.6)
    plain = astar_plan(start, goal, models, costmap(corridor), config)
    both = astar_plan(start, goal, models, costmap(corridor), config, attitude=attitude,
                      start_correction=short_start(0.0, 0.003))
    assert_allclose(both.footholds_W[0, :, 0] - plain.footholds_W[0, :, 0], 0.003, atol=1e-12)
    assert_allclose(both.footholds_W[0, :, 1] - plain.footholds_W[0, :, 1], 0.01, atol=1e-12)


def test_planner_system_applies_the_model_sets_start_correction_unless_turned_off():
    from quadstep.interfaces import HighLevelState
    from test_planning import FEET
    from test_planning_system import first_plan

    models = linear_models()
    models.start = short_start(0.0, -0.02)
    v = np.array([0.6, 0.0, 0.0])
    state = HighLevelState(p_com_W=np.array([0.0, 0.0, 0.38]), yaw=0.0, v_com_B=v,
                           v_com_prev_B=np.zeros(3), feet_rel_B=np.c_[FEET, -0.38 * np.ones(4)],
                           v_ref=v, v_ref_prev=np.zeros(3), R_WB=np.eye(3),
                           last_swing_diagonal=1)

    on, plan_on = first_plan(models, state)
    off, plan_off = first_plan(models, state, start_correction=False)
    assert on.planner.start_correction is models.start and off.planner.start_correction is None
    assert_allclose(plan_on.commands, plan_off.commands)
    assert plan_on.com_poses_W[0, 0] - plan_off.com_poses_W[0, 0] == pytest.approx(-0.02, abs=1e-9)
