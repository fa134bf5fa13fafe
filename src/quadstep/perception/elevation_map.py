"""Kalman-style fusion of 3D points into a 2.5D elevation grid (after Fankhauser et al.,
"Probabilistic Terrain Mapping for Mobile Robots with Uncertain Localization", RA-L 2018).

Each cell holds a height estimate and its variance. A frame's points are first reduced
to each cell's top surface (points well below the cell's highest point are walls or
what is seen past an edge), then fused with the cell's estimate as independent
measurements (a 1D Kalman update per point, vectorised with bincount). An observation
far above the estimate (Mahalanobis distance) replaces it; one far below is ignored and
only inflates the cell's variance, so stale heights eventually give way.
numpy, with the per-point and per-cell loops compiled (perception/compiled.py, the same
arithmetic); the window follows the robot and keeps the cells two windows share.
"""

import math

import numpy as np
from quadstep.perception import compiled
from quadstep.perception.camera import depth_to_points_W
from quadstep.perception.grid import ElevationGrid, GridGeometry


def window_geometry(p_WB_xy, yaw: float, config) -> GridGeometry:
    """The map window for a robot at p_WB_xy heading yaw: centred forward_offset ahead.

    Args:
        config: a quadstep.scenario.ElevationMapConfig.
    """
    center = (p_WB_xy[0] + config.forward_offset * math.cos(yaw),
              p_WB_xy[1] + config.forward_offset * math.sin(yaw))
    return GridGeometry.centered(center, config.resolution, config.length_x, config.length_y,
                                 config.lattice_offset)


def fuse_points(grid: ElevationGrid, points_W: np.ndarray, variance_m2, config) -> ElevationGrid:
    """Fuses one frame of world-frame points into a grid; returns a new grid.

    Args:
        grid: the current estimate (not modified).
        points_W: (n, 3) points in the world frame; non-finite rows and points outside
            the window are ignored (an empty array changes nothing).
        variance_m2: (n,) or scalar height variance of each point (m^2).
        config: a quadstep.scenario.ElevationMapConfig.
    """
    points_W = np.asarray(points_W)
    if points_W.dtype not in (np.float32, np.float64):
        points_W = points_W.astype(float)
    points_W = points_W.reshape(-1, 3)
    geometry = grid.geometry
    nx, ny = geometry.shape
    result = grid.copy()
    variance_m2 = np.asarray(variance_m2, dtype=float)
    if not variance_m2.ndim:
        if not (np.isfinite(variance_m2) and variance_m2 > 0):
            return result
        variance_m2 = np.full(points_W.shape[0], float(variance_m2))
    if not points_W.shape[0]:
        return result
    # Compiled (perception/compiled.py), step by step as follows. Each point's cell (NaN
    # coordinates and points outside the window drop out; the arithmetic in the points'
    # type, as numpy's with Python floats); the frame's top surface per cell (points more
    # than top_surface_band + 3 sigma below the cell's highest are dropped); the frame's
    # observation per cell: the precision-weighted fusion of its points.
    real = points_W.dtype.type
    precision, weighted = compiled.frame_observations(
        np.ascontiguousarray(points_W), np.ascontiguousarray(variance_m2),
        real(geometry.origin_xy[0]), real(geometry.origin_xy[1]), real(geometry.resolution),
        real(0.5), nx, ny, float(config.min_variance), float(config.top_surface_band))
    # Then per observed cell: no estimate yet (or an assumed one, which gives way to the
    # first observation): replaced; differences within fuse_within are noise and always
    # fused, however sure both sides are; beyond it, the Mahalanobis distance decides: a
    # higher observation replaces, a lower one only inflates the variance, and the rest
    # are Kalman-fused.
    has_assumed = result.assumed is not None
    compiled.fuse_observations(
        result.height_m.reshape(-1), result.variance_m2.reshape(-1),
        result.assumed.reshape(-1) if has_assumed else np.zeros(0, dtype=bool), has_assumed,
        precision, weighted, float(config.mahalanobis_threshold), float(config.fuse_within),
        float(config.min_variance), float(config.multi_height_noise))
    return result


def update_elevation_map(grid: ElevationGrid, points_W, variance_m2, p_WB_xy, yaw: float,
                         config) -> ElevationGrid:
    """Moves the window to the robot (keeping shared cells), then fuses a frame of points.

    A non-finite robot pose leaves the grid as it is.
    """
    if not (np.all(np.isfinite(p_WB_xy)) and math.isfinite(yaw)):
        return grid
    moved = grid.moved_to(window_geometry(p_WB_xy, yaw, config))
    return fuse_points(moved, points_W, variance_m2, config)


def mark_in_view(grid: ElevationGrid, projector, X_WT: np.ndarray, config,
                 depth_m=None) -> ElevationGrid:
    """Marks the unknown cells that the camera looks at closely enough to see a floor there.

    Such a cell (at least config.view_min_points pixels would land on it, were it level at
    the map's ground height) is unknown because nothing is there to see (a hole, the
    space past an edge) or because something occludes it: either way its neighbours
    stand at an edge. Cells never in view are merely unexplored. Modifies grid.in_view.

    Args:
        grid: a grid with in_view (a camera map).
        projector: the camera's DepthProjector.
        X_WT: 4x4 trunk pose.
        config: a quadstep.scenario.ElevationMapConfig.
        depth_m: the frame's depth image: cells behind the robot's own body (pixels
            that see the robot) are not in view.
    """
    if grid.in_view is None or not np.all(np.isfinite(X_WT)):
        return grid
    # The candidates: unknown cells not yet in view, or never looked at.
    looked_at = grid.in_view if grid.looked_at is None else grid.looked_at
    rows, cols = compiled.view_candidates(grid.height_m, grid.in_view, looked_at)
    if not rows.size:
        return grid
    # Where would the camera have seen this cell's floor? At the height of the highest
    # known cell nearby (a landing's far end lies at the landing's height, and may be out
    # of view where the floor's height would be in view), else at the map's median.
    geometry = grid.geometry
    radius = int(round(config.view_reference_radius / geometry.resolution))
    nearby = compiled.nearby_maximum(grid.height_m, radius)[rows, cols]
    local = np.isfinite(nearby)
    reference_z = nearby
    if not local.all():
        known = np.isfinite(grid.height_m)
        ground_z = float(np.median(grid.height_m[known])) if known.any() else \
            float(X_WT[2, 3]) - config.floor_below_trunk
        reference_z = np.where(local, nearby, ground_z)
    centers = compiled.cell_centers_at(geometry.origin_xy[0], geometry.origin_xy[1],
                                       geometry.resolution, rows, cols)
    p_W = np.column_stack([centers, reference_z])
    blocked = None if depth_m is None else projector.self_pixels(depth_m)
    count = projector.expected_points(p_W, X_WT, geometry.resolution ** 2, blocked)
    # looked_at |= seen; in_view |= seen where the reference height is local: only unknown
    # cells beside known ones matter for the costmap (they make their neighbours an edge),
    # and only there is the reference height local.
    seen = count >= config.view_min_points
    compiled.mark_seen(grid.in_view, looked_at if grid.looked_at is not None else
                       np.zeros_like(grid.in_view), rows, cols, seen, local,
                       bool(config.view_needs_known_neighbour))
    return grid


def assume_footprint(grid: ElevationGrid, X_WT: np.ndarray, config) -> ElevationGrid:
    """Assumes level ground under the robot where the camera has never looked.

    The camera cannot see the ground under and just ahead of the trunk, yet the robot
    stands there: cells inside config.footprint_box (trunk frame) that are unknown and
    were never in view get the height config.floor_below_trunk under the trunk, marked
    as assumed (the first real observation replaces them). Cells that the camera looked
    at (looked_at, in_view) and found empty (a gap the robot now straddles) stay unknown.
    Modifies grid.
    """
    if grid.assumed is None or config.footprint_box is None or not np.all(np.isfinite(X_WT)):
        return grid
    # Compiled: the unknown cells never looked at nor in view whose centres lie inside
    # the box, in the trunk's heading frame.
    nothing = np.zeros(grid.height_m.shape, dtype=bool)
    yaw = math.atan2(X_WT[1, 0], X_WT[0, 0])
    geometry = grid.geometry
    index = compiled.footprint_cells(
        grid.height_m, nothing if grid.looked_at is None else grid.looked_at,
        nothing if grid.in_view is None else grid.in_view, geometry.origin_xy[0],
        geometry.origin_xy[1], geometry.resolution, float(X_WT[0, 3]), float(X_WT[1, 3]),
        math.cos(yaw), math.sin(yaw), np.asarray(config.footprint_box, dtype=float))
    if not index[0].size:
        return grid
    grid.height_m[index] = float(X_WT[2, 3]) - config.floor_below_trunk
    grid.variance_m2[index] = config.footprint_variance
    grid.assumed[index] = True
    return grid


def map_depth_frame(grid: ElevationGrid, projector, depth_m, X_WT: np.ndarray, config,
                    rng=None) -> ElevationGrid:
    """One camera frame's whole update of a camera map (what ElevationMapper does).

    Moves the window with the trunk, fuses the frame's points, marks what the camera
    looked at, and assumes the footprint. A non-finite pose returns `grid` unchanged;
    an empty image fuses nothing.

    Args:
        grid: the map (not modified).
        projector: the camera's DepthProjector.
        depth_m: (height, width) depth image (m); may be empty.
        X_WT: 4x4 trunk pose.
        config: a quadstep.scenario.ElevationMapConfig.
        rng: draws the depth noise (None: none).
    """
    X_WT = np.asarray(X_WT, dtype=float)
    if not np.all(np.isfinite(X_WT)):
        return grid
    depth_m = np.asarray(depth_m)
    if depth_m.size:
        points, variances = depth_to_points_W(projector, depth_m, X_WT, config.point_noise_floor, rng)
    else:
        points, variances = np.zeros((0, 3)), np.zeros(0)
    yaw = math.atan2(X_WT[1, 0], X_WT[0, 0])
    updated = update_elevation_map(grid, points, variances, X_WT[:2, 3], yaw, config)
    if updated is grid:
        updated = grid.copy()
    if depth_m.size:
        mark_in_view(updated, projector, X_WT, config, depth_m)
    return assume_footprint(updated, X_WT, config)
