"""The motion models' terrain correction: features, fit, file, and its use in the planner."""

import dataclasses as dc

import numpy as np
import pytest
from numpy.testing import assert_allclose

from quadstep.errors import UsageError
from quadstep.motion_models.terrain import (FEATURE_NAMES, HEIGHT_SCALE_M, MAX_LEVEL_CHANGE_M,
                                            OUTPUTS, TerrainCorrection,
                                            fit_terrain_correction, terrain_features)
from quadstep.planning import astar_plan

from test_planning import Config, costmap, corridor, linear_models, start_state


def test_level_ground_has_no_features_and_a_step_up_of_the_rear_foot_has_one():
    flat = terrain_features([[0.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]], 1.0, 0.8)
    assert flat.shape == (1, len(FEATURE_NAMES)) and not flat.any()
    up = terrain_features([[0.06, 0.0]], [[0.06, 0.05]], [[0.06, 0.0]], -1.0, 0.5)[0]
    named = dict(zip(FEATURE_NAMES, up))
    assert named["up_rear"] == pytest.approx(0.05 / HEIGHT_SCALE_M)
    assert named["up_rear*vx_cmd"] == pytest.approx(0.5 * 0.05 / HEIGHT_SCALE_M)
    assert named["side*up_rear"] == pytest.approx(-0.05 / HEIGHT_SCALE_M)
    assert named["stance_tilt"] == pytest.approx(0.06 / HEIGHT_SCALE_M)
    assert named["up_front"] == named["down_front"] == named["down_rear"] == 0.0


def test_unknown_heights_and_drops_into_a_gap_count_as_level_ground():
    deep = -(MAX_LEVEL_CHANGE_M + 0.1)
    features = terrain_features([[0.0, np.nan], [0.0, 0.0]], [[deep, 0.05], [np.nan, 0.0]],
                                [[np.nan, 0.0], [0.0, -0.3]], 1.0, 1.0)
    assert not features.any()


def test_the_fit_recovers_a_known_correction_and_leaves_level_ground_alone():
    rng = np.random.default_rng(0)
    n = 400
    h_from = rng.choice([0.0, 0.06], size=(n, 2))
    h_to = rng.choice([0.0, 0.06], size=(n, 2))
    h_stance = rng.choice([0.0, 0.06], size=(n, 2))
    X = terrain_features(h_from, h_to, h_stance, rng.choice([-1.0, 1.0], n),
                         rng.uniform(0.0, 1.0, n))
    W = rng.normal(0.0, 0.02, (len(FEATURE_NAMES), len(OUTPUTS)))
    fit = fit_terrain_correction(X, X @ W, alpha=1e-9)
    assert_allclose(fit.weights, W, atol=1e-6)
    assert not fit.correction(np.zeros((3, len(FEATURE_NAMES)))).any()
    assert fit.meta["terrain_samples"] == int(np.count_nonzero(X.any(axis=1)))


def test_the_correction_file_round_trips_and_bad_files_are_named(tmp_path):
    assert TerrainCorrection.load(str(tmp_path)) is None   # none: the flat models alone
    correction = TerrainCorrection(np.arange(160.0).reshape(20, 8) * 1e-3, {"walks": 3})
    correction.save(str(tmp_path))
    loaded = TerrainCorrection.load(str(tmp_path))
    assert_allclose(loaded.weights, correction.weights)
    assert loaded.meta == {"walks": 3}
    path = tmp_path / "terrain.json"
    path.write_text(path.read_text().replace('"weights": [', '"weights": [[1.0], ', 1))
    with pytest.raises(UsageError, match="terrain.json: weights must be"):
        TerrainCorrection.load(str(tmp_path))
    path.write_text("{")
    with pytest.raises(UsageError, match="terrain.json: not valid JSON"):
        TerrainCorrection.load(str(tmp_path))


def rear_foot_step_up_correction(per_unit_m=-0.04):
    """Only up_rear acts: CDM dx and FDM dx move by per_unit_m per unit of the feature."""
    W = np.zeros((len(FEATURE_NAMES), len(OUTPUTS)))
    W[FEATURE_NAMES.index("up_rear"), OUTPUTS.index("cdm_dx")] = per_unit_m
    W[FEATURE_NAMES.index("up_rear"), OUTPUTS.index("fdm_dx")] = per_unit_m
    return TerrainCorrection(W)


def step_costmap(edge_x, height):
    cm = costmap(corridor)
    cm.height_m[cm.geometry.cell_centers()[..., 0] > edge_x] = height
    return cm


def test_the_planner_moves_a_rear_foot_that_steps_up_by_the_correction_and_nothing_else():
    models = linear_models()
    config = Config(horizon=1, forward_speed_min_mps=0.5, forward_speed_max_mps=0.5)
    # From x = 0.3 at 0.5 m/s the swing pair (FL + RR) moves 0.3 m: the rear foot from 0.05
    # to 0.35, over the edge at 0.2 and 0.06 m up; the front one from 0.55 to 0.85, on top.
    start = start_state(x=0.3, speed=0.5)
    correction = rear_foot_step_up_correction()
    shift = -0.04 * 0.06 / HEIGHT_SCALE_M
    up = step_costmap(0.2, 0.06)
    plain = astar_plan(start, (3.0, 0.0), models, up, config)
    corrected = astar_plan(start, (3.0, 0.0), models, up, config, terrain=correction)
    assert_allclose(plain.footholds_W[0, :, 0], [0.85, 0.35], atol=1e-9)
    assert_allclose(corrected.footholds_W[0] - plain.footholds_W[0], [[shift, 0.0]] * 2,
                    atol=1e-9)
    assert_allclose(corrected.com_poses_W[0] - plain.com_poses_W[0], [shift, 0.0, 0.0],
                    atol=1e-9)
    # Stepping down instead, or on level ground, the same plan as without the correction.
    for cm in (step_costmap(0.2, -0.06), costmap(corridor)):
        plain = astar_plan(start, (3.0, 0.0), models, cm, config)
        corrected = astar_plan(start, (3.0, 0.0), models, cm, config, terrain=correction)
        assert_allclose(corrected.footholds_W, plain.footholds_W, atol=1e-12)


def test_the_planner_system_applies_the_model_sets_correction_only_when_turned_on():
    from quadstep.planning.system import PlannerSystem
    models = linear_models()
    models.terrain = rear_foot_step_up_correction()
    config = Config(horizon=1)
    assert not config.terrain_correction      # off by default (terrain_correction.md)
    assert PlannerSystem(models, config).planner.terrain is None
    assert (PlannerSystem(models, dc.replace(config, terrain_correction=True)).planner.terrain
            is models.terrain)


def test_the_committed_surrogate_correction_loads_with_the_model_set():
    from quadstep.motion_models import MotionModelSet, default_model_set_dir
    models = MotionModelSet.load(default_model_set_dir())
    assert models.terrain is not None
    # Fitted on all five level-change features over walks on the benchmark's distribution
    # (analysis/terrain_correction.py --source benchmark; terrain_correction_dagger0.md).
    assert models.terrain.meta["base_features"] == ["up_front", "down_front", "up_rear",
                                                    "down_rear", "stance_tilt"]
    up_rear = np.zeros((1, len(FEATURE_NAMES)))
    up_rear[0, FEATURE_NAMES.index("up_rear")] = 0.06 / HEIGHT_SCALE_M
    up_rear[0, FEATURE_NAMES.index("up_rear*vx_cmd")] = 0.06 / HEIGHT_SCALE_M
    # A rear foot climbing 6 cm at 1 m/s lands short of the level-ground prediction.
    assert models.terrain.correction(up_rear)[0, OUTPUTS.index("fdm_dx")] < -0.01


def test_the_planners_fast_correction_is_the_features_times_the_weights():
    models = linear_models()
    config = Config(horizon=1, forward_speed_min_mps=0.5, forward_speed_max_mps=0.5)
    start = start_state(x=0.3, speed=0.5)       # as above: FL + RR swing, RR steps up
    W = np.random.default_rng(3).normal(0.0, 0.01, (len(FEATURE_NAMES), len(OUTPUTS)))
    correction = TerrainCorrection(W)
    up = step_costmap(0.2, 0.06)
    plain = astar_plan(start, (3.0, 0.0), models, up, config)
    corrected = astar_plan(start, (3.0, 0.0), models, up, config, terrain=correction)
    # Swing FL 0.55 -> 0.85 (on top), RR 0.05 -> 0.35 (up); stance FR 0.55 (top), RL 0.05.
    expected = correction.correction(terrain_features([[0.06, 0.0]], [[0.06, 0.06]],
                                                      [[0.06, 0.0]], 1.0, 0.5))[0]
    # At yaw 0 the base frame is the world's: FDM moves both swing feet, CDM the CoM pose.
    assert_allclose(corrected.footholds_W[0] - plain.footholds_W[0], [expected[3:5]] * 2,
                    atol=1e-9)
    assert_allclose(corrected.com_poses_W[0] - plain.com_poses_W[0], expected[0:3], atol=1e-9)
    assert_allclose(corrected.com_velocities_B[0] - plain.com_velocities_B[0], expected[5:8],
                    atol=1e-9)
