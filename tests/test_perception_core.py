"""Perception's numpy core on cases whose answer is known (no simulator)."""

import math

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from quadstep.perception.camera import DepthProjector, depth_to_points_W
from quadstep.perception.costmap import build_costmap
from quadstep.perception.elevation_map import (assume_footprint, fuse_points, mark_in_view,
                                              update_elevation_map, window_geometry)
from quadstep.perception.map_metrics import compare_to_truth
from quadstep.perception.grid import ElevationGrid, GridGeometry
from quadstep.perception.truth_map import TruthMapCache, truth_elevation_grid
from quadstep.scenario import CameraConfig, CostmapConfig, ElevationMapConfig, Gap

RES = 0.02


def flat_grid(nx=40, ny=30, height=0.0):
    geometry = GridGeometry((0.5 * RES, 0.5 * RES), RES, (nx, ny))
    return ElevationGrid(geometry, np.full((nx, ny), height), np.full((nx, ny), 1e-4))


# ---------------------------------------------------------------- geometry


def test_geometry_index_and_centers():
    geometry = GridGeometry((0.01, -0.99), RES, (150, 100))
    centers = geometry.cell_centers()
    assert centers.shape == (150, 100, 2)
    assert_allclose(centers[3, 7], [0.01 + 3 * RES, -0.99 + 7 * RES])
    ix, iy, inside = geometry.index_of(centers.reshape(-1, 2) + 0.009)
    assert inside.all()
    assert_array_equal(ix.reshape(150, 100), np.arange(150)[:, None] + 0 * np.arange(100))
    ix, iy, inside = geometry.index_of([[-0.5, 0.0], [0.0, 5.0], [np.nan, 0.0], [0.01, -0.99]])
    assert_array_equal(inside, [False, False, False, True])


def test_centered_windows_share_the_lattice():
    a = GridGeometry.centered((1.003, 0.2), RES, 3.0, 2.0)
    b = GridGeometry.centered((1.517, -0.1), RES, 3.0, 2.0)
    assert a.shape == (150, 100)
    for g in (a, b):
        assert_allclose(np.array(g.origin_xy) / RES - 0.5, np.round(np.array(g.origin_xy) / RES - 0.5),
                        atol=1e-9)
    (sa, sb) = a.overlap(b)
    assert_allclose(a.cell_centers()[sa], b.cell_centers()[sb])


# ---------------------------------------------------------------- costmap


def synthetic_grid():
    """Floor at 0 with a gap (x cells 10-14 at -0.30), a step (cells 25-29 at 0.06) and an
    unknown 3 x 3 patch (cells 35-37 x 10-12)."""
    grid = flat_grid()
    grid.height_m[10:15, :] = -0.30
    grid.height_m[25:30, :] = 0.06
    grid.height_m[35:38, 10:13] = np.nan
    return grid


def test_costmap_of_gap_step_and_unknown_patch():
    costmap = build_costmap(synthetic_grid(), CostmapConfig())
    expected = np.zeros((40, 30), dtype=bool)
    expected[9:16, :] = True        # the gap and one cell either side of it
    expected[24:26, :] = True       # both sides of the step's rising edge
    expected[29:31, :] = True       # and of its falling edge
    expected[34:39, 9:14] = True    # the unknown patch and the known cells around it
    assert_array_equal(costmap.unsafe, expected)
    assert_array_equal(costmap.known[35:38, 10:13], False)
    assert costmap.known.sum() == 40 * 30 - 9
    assert_allclose(costmap.distance_m[costmap.unsafe], 0.0)
    # Between the gap and the step: 4 cells from cell 24, 5 from cell 15.
    assert_allclose(costmap.distance_m[20, 15], 4 * RES)
    # On the step's top: one cell from either edge band.
    assert_allclose(costmap.distance_m[27, 15], 2 * RES)
    # Below the patch's ring, and diagonal to it: from (33, 7) to (34, 9).
    assert_allclose(costmap.distance_m[36, 6], 3 * RES)
    assert_allclose(costmap.distance_m[33, 7], math.hypot(1, 2) * RES)
    # Next to the window's border (outside is unsafe): 1 cell beyond.
    assert_allclose(costmap.distance_m[20, 0], RES)


def test_usable_distance_is_positive_exactly_on_known_safe_cells():
    # The planner reads usable_distance_m alone: > 0 must mean known and safe.
    costmap = build_costmap(synthetic_grid(), CostmapConfig())
    assert_array_equal(costmap.usable_distance_m > 0, costmap.known & ~costmap.unsafe)
    assert costmap.usable_distance_m.flags.c_contiguous


def test_costmap_sees_edges_along_y_as_well():
    # The original implementation only saw edges across x; a step whose edge runs along
    # x (heights change with y) must be unsafe too.
    grid = flat_grid()
    grid.height_m[:, 20:] = 0.05
    costmap = build_costmap(grid, CostmapConfig())
    assert_array_equal(np.flatnonzero(costmap.unsafe.any(axis=0)), [19, 20])
    assert costmap.unsafe[:, 19].all() and costmap.unsafe[:, 20].all()


def test_small_height_changes_are_safe_and_threshold_is_config():
    grid = flat_grid()
    grid.height_m[:, 15:] = 0.02
    assert not build_costmap(grid, CostmapConfig()).unsafe.any()
    assert build_costmap(grid, CostmapConfig(gradient_threshold=0.01)).unsafe.any()


def test_single_sampling_holes_are_filled_but_occlusions_are_not():
    grid = flat_grid()
    grid.height_m[5, 5] = np.nan        # an isolated unobserved cell: filled
    grid.height_m[20:, :] = np.nan      # a region known on one side only: stays unknown
    costmap = build_costmap(grid, CostmapConfig())
    assert costmap.known[5, 5] and not costmap.unsafe[5, 5]
    assert_allclose(costmap.height_m[5, 5], 0.0)
    assert not costmap.known[20:].any()
    assert costmap.unsafe[19].all() and not costmap.unsafe[17].any()



def test_a_hole_between_two_levels_stays_unknown_and_the_edge_stays_unsafe():
    # A step down seen from above leaves a one-cell shadow between the two levels. Filled
    # with its neighbours' mean (6 cm between 8 and 4) it would make two 2 cm steps, each
    # under the 2.5 cm threshold: the upper level's last cell would pass as safe.
    grid = flat_grid(height=0.04)
    grid.height_m[:20, :] = 0.08
    grid.height_m[20, :] = np.nan
    grid.in_view = np.zeros(grid.height_m.shape, dtype=bool)
    costmap = build_costmap(grid, CostmapConfig())
    assert not costmap.known[20].any() and costmap.unsafe[20].all()
    # The upper level's last cell stands at an edge once the shadow counts as a drop.
    grid.in_view[20, :] = True
    costmap = build_costmap(grid, CostmapConfig())
    assert costmap.unsafe[19].all() and not costmap.unsafe[17].any()
    # Within the threshold the two sides are one surface: the hole is filled.
    grid.height_m[:20, :] = 0.05
    costmap = build_costmap(grid, CostmapConfig())
    assert costmap.known[20, 1:-1].all()
    assert_allclose(costmap.height_m[20, 1:-1], 0.045)

def test_query_inside_and_outside_the_window():
    costmap = build_costmap(synthetic_grid(), CostmapConfig())
    centers = costmap.geometry.cell_centers()
    xy = np.array([centers[20, 15], centers[12, 3], [-1.0, 0.0], [0.3, 7.0], [np.nan, 0.1]])
    q = costmap.query(xy)
    assert_array_equal(q.known, [True, True, False, False, False])
    assert_array_equal(q.unsafe, [False, True, True, True, True])
    assert_allclose(q.distance_m, [4 * RES, 0, 0, 0, 0])
    assert_allclose(q.height_m[:2], [0.0, -0.30])
    assert np.isnan(q.height_m[2:]).all()
    single = costmap.query(centers[20, 15])
    assert single.known.shape == (1,) and single.known[0]


def test_costmap_of_an_all_unknown_grid_is_all_unsafe():
    geometry = GridGeometry((0.01, 0.01), RES, (10, 8))
    costmap = build_costmap(ElevationGrid.unknown(geometry), CostmapConfig())
    assert costmap.unsafe.all() and not costmap.known.any()
    assert_allclose(costmap.distance_m, 0.0)


# ---------------------------------------------------------------- fusion


def plane(xy):
    return 0.10 + 0.05 * xy[:, 0] - 0.02 * xy[:, 1]


def test_fusing_two_noisy_observations_of_a_plane():
    config = ElevationMapConfig()
    geometry = GridGeometry((0.01, 0.01), RES, (30, 20))
    xy = geometry.cell_centers().reshape(-1, 2)
    rng = np.random.default_rng(3)
    std1, std2 = 0.010, 0.020
    e1 = np.clip(rng.standard_normal(len(xy)), -1, 1) * std1
    e2 = np.clip(rng.standard_normal(len(xy)), -1, 1) * std2
    grid = ElevationGrid.unknown(geometry)
    grid = fuse_points(grid, np.column_stack([xy, plane(xy) + e1]), std1 ** 2, config)
    grid = fuse_points(grid, np.column_stack([xy, plane(xy) + e2]), std2 ** 2, config)
    w1, w2 = 1 / std1 ** 2, 1 / std2 ** 2
    expected_mean = plane(xy) + (w1 * e1 + w2 * e2) / (w1 + w2)
    assert_allclose(grid.height_m.reshape(-1), expected_mean, atol=1e-12)
    assert_allclose(grid.variance_m2, 1 / (w1 + w2))
    # The same two points in one frame give the same answer.
    both = np.vstack([np.column_stack([xy, plane(xy) + e1]), np.column_stack([xy, plane(xy) + e2])])
    variances = np.concatenate([np.full(len(xy), std1 ** 2), np.full(len(xy), std2 ** 2)])
    one_frame = fuse_points(ElevationGrid.unknown(geometry), both, variances, config)
    assert_allclose(one_frame.height_m, grid.height_m, atol=1e-12)


def test_fused_error_has_the_predicted_spread():
    config = ElevationMapConfig(mahalanobis_threshold=10.0)
    geometry = GridGeometry((0.01, 0.01), RES, (100, 100))
    xy = geometry.cell_centers().reshape(-1, 2)
    rng = np.random.default_rng(7)
    grid = ElevationGrid.unknown(geometry)
    std = 0.01
    for _ in range(4):
        grid = fuse_points(grid, np.column_stack([xy, plane(xy) + std * rng.standard_normal(len(xy))]),
                           std ** 2, config)
    error = grid.height_m.reshape(-1) - plane(xy)
    assert abs(error.mean()) < 3 * (std / 2) / 100
    assert_allclose(error.std(), std / 2, rtol=0.05)
    assert_allclose(grid.variance_m2, std ** 2 / 4)


def test_higher_observation_replaces_lower_is_ignored():
    config = ElevationMapConfig()
    grid = flat_grid(4, 4)  # height 0, variance 1e-4
    point = np.array([[0.03, 0.03, 0.20]])
    raised = fuse_points(grid, point, 1e-4, config)
    assert_allclose(raised.height_m[1, 1], 0.20)
    assert_allclose(raised.variance_m2[1, 1], 1e-4)
    lowered = fuse_points(raised, [[0.03, 0.03, -0.30]], 1e-4, config)
    assert_allclose(lowered.height_m[1, 1], 0.20)
    assert_allclose(lowered.variance_m2[1, 1], 1e-4 + config.multi_height_noise)
    # Within one frame only the top surface counts (the wall below it is dropped).
    geometry = GridGeometry((0.01, 0.01), RES, (2, 2))
    frame = np.array([[0.01, 0.01, 0.0], [0.01, 0.01, -0.1], [0.01, 0.01, -0.2]])
    top = fuse_points(ElevationGrid.unknown(geometry), frame, 1e-6, config)
    assert_allclose(top.height_m[0, 0], 0.0)


def test_small_differences_are_fused_even_when_both_sides_are_sure():
    config = ElevationMapConfig()
    grid = flat_grid(4, 4)
    grid.variance_m2[:] = config.min_variance
    # 1 cm above a very sure estimate: beyond 3 sigma, but within fuse_within, so fused.
    fused = fuse_points(grid, [[0.03, 0.03, 0.01]], config.min_variance, config)
    assert_allclose(fused.height_m[1, 1], 0.005)
    # 3 cm above: a change of the terrain, which replaces the estimate.
    replaced = fuse_points(grid, [[0.03, 0.03, 0.03]], config.min_variance, config)
    assert_allclose(replaced.height_m[1, 1], 0.03)


def test_window_moves_and_keeps_shared_cells():
    config = ElevationMapConfig()
    grid = ElevationGrid.unknown(window_geometry((0.0, 0.0), 0.0, config))
    points = np.array([[1.01, 0.01, 0.05], [0.01, 0.01, 0.02]])
    grid = update_elevation_map(grid, points, 1e-4, (0.0, 0.0), 0.0, config)
    assert np.isfinite(grid.height_m).sum() == 2
    moved = update_elevation_map(grid, np.zeros((0, 3)), 1e-4, (0.6, 0.0), 0.0, config)
    assert moved.geometry.origin_xy[0] == pytest.approx(grid.geometry.origin_xy[0] + 0.6)
    q = build_costmap(moved, CostmapConfig()).query([[1.01, 0.01]])
    assert_allclose(q.height_m, [0.05])
    # (0, 0) is now 0.6 m behind the trunk, outside the window (-0.5 to 2.5 m).
    assert np.isfinite(moved.height_m).sum() == 1


def test_empty_frames_and_nan_poses_change_nothing():
    config = ElevationMapConfig()
    grid = update_elevation_map(ElevationGrid.unknown(window_geometry((0, 0), 0, config)),
                                [[1.0, 0.0, 0.05]], 1e-4, (0.0, 0.0), 0.0, config)
    for points in (np.zeros((0, 3)), np.full((5, 3), np.nan), [[50.0, 0.0, 0.0]]):
        same = update_elevation_map(grid, points, 1e-4, (0.0, 0.0), 0.0, config)
        assert_array_equal(same.height_m, grid.height_m)
    same = update_elevation_map(grid, [[1.0, 0.1, 0.0]], 1e-4, (np.nan, 0.0), 0.0, config)
    assert same is grid
    same = update_elevation_map(grid, [[1.0, 0.1, 0.0]], 1e-4, (0.0, 0.0), np.nan, config)
    assert same is grid


# ---------------------------------------------------------------- depth -> points


def test_depth_image_of_the_floor_from_above():
    camera = CameraConfig(width=8, height=6, fov_y=1.0, pitch=math.pi / 2, mount_xyz=[0, 0, 0])
    projector = DepthProjector(camera, principal_point_offset_px=0.0)
    X_WT = np.eye(4)
    X_WT[:3, 3] = [1.0, 2.0, 1.5]
    depth = np.full((6, 8), 1.5, dtype=np.float32)  # looking straight down at z = 0
    p_W, variance = depth_to_points_W(projector, depth, X_WT, point_noise_floor_m=0.004)
    assert p_W.shape == (48, 3)
    assert_allclose(p_W[:, 2], 0.0, atol=1e-6)  # float32 points
    assert_allclose(p_W[:, :2].mean(axis=0), [1.0, 2.0], atol=1e-5)
    assert_allclose(variance, 0.004 ** 2)
    # Image "up" (row 0) is the trunk's forward direction when looking down.
    assert p_W[0, 0] > 1.0 and p_W[-1, 0] < 1.0
    # Image left (column 0) is the trunk's left (+y).
    assert p_W[0, 1] > 2.0 and p_W[7, 1] < 2.0


def test_empty_depth_image_and_nan_pose_give_no_points():
    camera = CameraConfig(width=8, height=6)
    projector = DepthProjector(camera)
    empty = np.full((6, 8), np.inf, dtype=np.float32)
    p_W, variance = depth_to_points_W(projector, empty, np.eye(4))
    assert p_W.shape == (0, 3) and variance.shape == (0,)
    p_W, _ = depth_to_points_W(projector, np.zeros((6, 8)), np.eye(4))
    assert p_W.shape == (0, 3)  # depth 0: too near
    p_W, _ = depth_to_points_W(projector, np.ones((6, 8)), np.full((4, 4), np.nan))
    assert p_W.shape == (0, 3)


def test_self_filter_drops_points_on_the_robot():
    # Camera at the trunk's origin looking straight down; the box reaches 0.3 m below.
    camera = CameraConfig(width=8, height=6, fov_y=1.0, pitch=math.pi / 2, mount_xyz=[0, 0, 0])
    projector = DepthProjector(camera, self_filter_box=[-1, 1, -1, 1, -0.3, 0.1])
    X_WT = np.eye(4)
    X_WT[2, 3] = 1.0
    p_W, _ = depth_to_points_W(projector, np.full((6, 8), 0.2), X_WT)
    assert p_W.shape == (0, 3)
    p_W, _ = depth_to_points_W(projector, np.full((6, 8), 0.5), X_WT)
    assert p_W.shape == (48, 3)


def test_depth_noise_grows_with_range_and_is_seeded():
    # The left half of the image sees a wall at 1 m, the right half one at 2 m: the noise's
    # standard deviation is 0.002 * depth^2, 2 mm and 8 mm.
    camera = CameraConfig(width=80, height=60, depth_noise_coefficient=0.002)
    projector = DepthProjector(camera)
    depth = np.full((60, 80), 1.0)
    depth[:, 40:] = 2.0
    a, std = projector.points_C(depth, np.random.default_rng(1))
    b, _ = projector.points_C(depth, np.random.default_rng(1))
    assert_allclose(a, b)
    near = depth.reshape(-1) == 1.0
    assert_allclose(std[near], 0.002)
    assert_allclose(std[~near], 0.008)
    assert_allclose(np.std(a[near, 2] - 1.0), 0.002, rtol=0.05)
    assert_allclose(np.std(a[~near, 2] - 2.0), 0.008, rtol=0.05)


# ---------------------------------------------------------------- ground truth


def stand_in_height(x, y):
    """A stand-in terrain: walkway |y| <= 0.4, gap x in [0.5, 0.6], step x in [1.0, 1.3]."""
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    z = np.zeros(x.shape)
    z[(x >= 0.5) & (x <= 0.6)] = -0.30
    z[(x >= 1.0) & (x <= 1.3)] = 0.06
    z[np.abs(y) > 0.4] = -np.inf
    return z


def test_truth_grid_reads_the_top_surface_and_no_ground_as_unknown():
    config = ElevationMapConfig(length_x=2.0, length_y=1.0)
    grid = truth_elevation_grid(stand_in_height, (1.0, 0.0), config)
    assert grid.geometry.shape == (100, 50)
    centers = grid.geometry.cell_centers()
    x, y = centers[..., 0], centers[..., 1]
    # A cell is known when it touches the walkway (|y| <= 0.4).
    touches = (y - RES / 2 <= 0.4) & (y + RES / 2 >= -0.4)
    assert_array_equal(np.isfinite(grid.height_m), touches)
    walkway = np.abs(y) < 0.39
    assert_allclose(grid.height_m[walkway & (x > 0.52) & (x < 0.58)], -0.30)
    assert_allclose(grid.height_m[walkway & (x > 1.02) & (x < 1.28)], 0.06)
    # A cell that the step's edge crosses reads as the step's top.
    assert_allclose(grid.height_m[walkway & (np.abs(x - 1.0) < 0.0099)], 0.06)
    costmap = build_costmap(grid, CostmapConfig())
    q = costmap.query([[0.3, 0.0], [0.55, 0.0], [0.5, 0.0], [1.15, 0.0], [1.0, 0.0], [0.3, 0.5]])
    assert_array_equal(q.unsafe, [False, True, True, False, True, True])
    cache = TruthMapCache(stand_in_height, (-1.0, 3.0, -0.6, 0.6), config)
    assert_allclose(cache.window(grid.geometry).height_m, grid.height_m)
    far = GridGeometry.centered((10.0, 0.0), RES, 1.0, 0.6)
    assert_allclose(cache.window(far).height_m, 0.0)


# ---------------------------------------------------------------- unexplored vs no ground


def test_unexplored_cells_do_not_make_their_neighbours_unsafe():
    grid = flat_grid()
    grid.height_m[20:, :] = np.nan
    grid.in_view = np.zeros(grid.height_m.shape, dtype=bool)
    # Cells 20-24 were looked at and are empty (a gap); 25 and beyond never in view.
    grid.in_view[20:25, :15] = True
    costmap = build_costmap(grid, CostmapConfig())
    assert costmap.unsafe[19, :14].all()        # beside the looked-at empty cells: an edge
    assert not costmap.unsafe[18, :].any()
    assert not costmap.unsafe[19, 16:].any()    # beside unexplored cells: just unknown
    assert costmap.unsafe[20:].all()            # unknown cells are unsafe either way


def test_mark_in_view_sees_the_floor_ahead_but_not_far_away_or_behind():
    camera, config = CameraConfig(), ElevationMapConfig()
    projector = DepthProjector(camera, config.self_filter_box)
    X_WT = np.eye(4)
    X_WT[2, 3] = 0.38
    probes = [[1.0, 0.0], [-0.3, 0.0], [0.1, 0.0], [1.0, 0.9], [1.5, 0.0]]
    everywhere = ElevationMapConfig(view_needs_known_neighbour=False)
    grid = ElevationGrid.unknown(window_geometry((0.0, 0.0), 0.0, config), track_view=True)
    mark_in_view(grid, projector, X_WT, everywhere)
    q = grid.geometry.index_of(probes)
    assert_array_equal(grid.in_view[q[0], q[1]], [True, False, False, False, True])
    # By default only unknown cells beside known ones are marked, judged at the height of
    # their known neighbours: beside the floor at 1 m and at 1.5 m the floor is in view;
    # beside a 0.3 m ledge at 1.5 m it is not (the view's top edge passes below 0.3 m there).
    for ledge_m, expected in ((0.0, True), (0.3, False)):
        grid = ElevationGrid.unknown(window_geometry((0.0, 0.0), 0.0, config), track_view=True)
        ix, iy, _ = grid.geometry.index_of([[0.98, 0.0], [1.48, 0.0]])
        grid.height_m[ix, iy] = [0.0, ledge_m]
        mark_in_view(grid, projector, X_WT, config)
        assert_array_equal(grid.in_view[q[0], q[1]], [True, False, False, False, expected])
        assert grid.in_view.sum() <= 2 * 7 * 7  # only cells within 0.06 m of the known ones
    # A pixel that sees the robot itself hides what lies behind it.
    index = np.arange(camera.width * camera.height)
    everything_blocked = np.ones(index.size, dtype=bool)
    p_W = np.array([[1.0, 0.0, 0.0]])
    assert projector.expected_points(p_W, X_WT, 4e-4) > 1
    assert projector.expected_points(p_W, X_WT, 4e-4, everything_blocked) == 0


def test_footprint_is_assumed_until_observed():
    config = ElevationMapConfig()
    grid = ElevationGrid.unknown(window_geometry((0.0, 0.0), 0.0, config), track_view=True)
    ix, iy, _ = grid.geometry.index_of([[0.2, 0.0]])
    grid.in_view[ix, iy] = True  # looked at and empty: stays unknown
    X_WT = np.eye(4)
    X_WT[2, 3] = 0.40
    assume_footprint(grid, X_WT, config)
    q = grid.geometry.index_of([[0.0, 0.0], [0.5, 0.2], [0.2, 0.0], [1.0, 0.0], [0.0, 0.4]])
    assert_array_equal(grid.assumed[q[0], q[1]], [True, True, False, False, False])
    assert_allclose(grid.height_m[q[0][0], q[1][0]], 0.02)
    assert not grid.observed.any()
    seen = fuse_points(grid, [[0.0, 0.0, 0.03]], 1e-4, config)
    assert_allclose(seen.height_m[q[0][0], q[1][0]], 0.03)
    assert seen.observed.sum() == 1 and seen.assumed.sum() == grid.assumed.sum() - 1


# ---------------------------------------------------------------- map metrics


def test_compare_to_truth_perfect_and_shifted_maps():
    config = ElevationMapConfig(length_x=2.0, length_y=0.8)
    truth = truth_elevation_grid(stand_in_height, (0.8, 0.0), config)
    gaps = [Gap(x=0.5, width=0.1)]
    perfect = compare_to_truth(truth.copy(), truth, CostmapConfig(), gaps, 0.4)
    assert perfect["cells_observed"] == np.isfinite(truth.height_m).sum()
    assert perfect["height_error_m"]["p95"] == 0.0 and perfect["fraction_within_1cm"] == 1.0
    assert perfect["unsafe_iou"] == 1.0
    assert perfect["gap_edges"]["rows"] > 0 and perfect["gap_edges"]["max_offset_cells"] == 0
    # The same terrain two cells further along x: the edges are found two cells late.
    shifted = truth.copy()
    shifted.height_m[2:] = truth.height_m[:-2]
    shifted.height_m[:2] = np.nan
    worse = compare_to_truth(shifted, truth, CostmapConfig(), gaps, 0.4)
    assert worse["gap_edges"]["max_offset_cells"] == 2
    assert worse["gap_edges"]["fraction_within_one_cell"] == 0.0
    assert worse["unsafe_iou"] < 0.7 and worse["fraction_within_1cm"] < 0.99


def test_a_wide_gap_seen_from_afar_is_never_assumed_to_be_ground():
    camera, config = CameraConfig(), ElevationMapConfig()
    projector = DepthProjector(camera, config.self_filter_box)
    grid = ElevationGrid.unknown(window_geometry((0.0, 0.0), 0.0, config), track_view=True)
    x = grid.geometry.cell_centers()[..., 0]
    floor = ((x > 0.5) & (x < 0.9)) | ((x > 1.2) & (x < 1.6))
    grid.height_m[floor] = 0.0
    X_WT = np.eye(4)
    X_WT[2, 3] = 0.38
    mark_in_view(grid, projector, X_WT, config)
    ix, iy, _ = grid.geometry.index_of([[1.05, 0.0], [0.91, 0.0]])
    # The gap's middle is 0.15 m from any known cell: looked at, but not an edge's drop.
    assert grid.looked_at[ix[0], iy[0]] and not grid.in_view[ix[0], iy[0]]
    assert grid.in_view[ix[1], iy[1]]
    X_WT[0, 3] = 0.9  # the robot now straddles the gap
    assume_footprint(grid, X_WT, config)
    assert np.isnan(grid.height_m[ix, iy]).all() and not grid.assumed[ix, iy].any()
