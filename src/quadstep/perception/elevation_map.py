"""Kalman-style fusion of 3D points into a 2.5D elevation grid (after Fankhauser et al.,
"Probabilistic Terrain Mapping for Mobile Robots with Uncertain Localization", RA-L 2018).

Each cell holds a height estimate and its variance. A frame's points are first reduced
to each cell's top surface (points well below the cell's highest point are walls or
what is seen past an edge), then fused with the cell's estimate as independent
measurements (a 1D Kalman update per point, vectorised with bincount). An observation
far above the estimate (Mahalanobis distance) replaces it; one far below is ignored and
only inflates the cell's variance, so stale heights eventually give way.
Plain numpy; the window follows the robot and keeps the cells two windows share.
"""

import math

import numpy as np
from scipy import ndimage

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
    n_cells = nx * ny
    result = grid.copy()
    # Cell of each point; NaN coordinates fail every comparison and drop out.
    with np.errstate(invalid="ignore"):
        fx = (points_W[:, 0] - geometry.origin_xy[0]) / geometry.resolution + 0.5
        fy = (points_W[:, 1] - geometry.origin_xy[1]) / geometry.resolution + 0.5
        keep = (fx >= 0) & (fx < nx) & (fy >= 0) & (fy < ny) & np.isfinite(points_W[:, 2])
    variance_m2 = np.asarray(variance_m2, dtype=float)
    if variance_m2.ndim:
        with np.errstate(invalid="ignore"):
            keep &= np.isfinite(variance_m2) & (variance_m2 > 0)
    elif not (np.isfinite(variance_m2) and variance_m2 > 0):
        return result
    index = np.flatnonzero(keep)
    if not index.size:
        return result
    cell = fx[index].astype(np.intp) * ny + fy[index].astype(np.intp)
    z = points_W[index, 2].astype(float)
    var = np.maximum(variance_m2[index] if variance_m2.ndim else np.full(index.size, variance_m2),
                     config.min_variance)

    # The frame's top surface per cell.
    top = np.full(n_cells, -np.inf)
    np.maximum.at(top, cell, z)
    on_top = z >= top[cell] - config.top_surface_band - 3.0 * np.sqrt(var)
    cell, z, var = cell[on_top], z[on_top], var[on_top]

    # The frame's observation per cell: the fusion of its points (precision-weighted).
    weight = 1.0 / var
    precision_obs = np.bincount(cell, weight, minlength=n_cells)
    observed = precision_obs > 0
    z_obs = np.zeros(n_cells)
    z_obs[observed] = np.bincount(cell, weight * z, minlength=n_cells)[observed] / precision_obs[observed]
    var_obs = np.full(n_cells, np.inf)
    var_obs[observed] = 1.0 / precision_obs[observed]

    height = result.height_m.reshape(-1)
    variance = result.variance_m2.reshape(-1)
    prior_known = np.isfinite(height)
    if result.assumed is not None:
        # An assumed height gives way to the first observation.
        assumed = result.assumed.reshape(-1)
        prior_known &= ~assumed
        assumed[observed] = False
    with np.errstate(invalid="ignore"):
        gap = z_obs - height
        # Differences within fuse_within are noise and always fused, however sure both
        # sides are; beyond it, the Mahalanobis distance decides.
        limit = np.maximum(config.mahalanobis_threshold * np.sqrt(var_obs + variance),
                           config.fuse_within)
    new = observed & ~prior_known
    higher = observed & prior_known & (gap > limit)
    lower = observed & prior_known & (gap < -limit)
    fuse = observed & prior_known & ~higher & ~lower

    replace = new | higher
    height[replace] = z_obs[replace]
    variance[replace] = var_obs[replace]
    gain = variance[fuse] / (variance[fuse] + var_obs[fuse])
    height[fuse] = height[fuse] + gain * gap[fuse]
    variance[fuse] = np.maximum((1.0 - gain) * variance[fuse], config.min_variance)
    variance[lower] += config.multi_height_noise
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
    known = np.isfinite(grid.height_m)
    candidates = ~known & ~grid.in_view
    if grid.looked_at is not None:
        candidates |= ~known & ~grid.looked_at
    if not candidates.any():
        return grid
    ground_z = float(np.median(grid.height_m[known])) if known.any() else \
        float(X_WT[2, 3]) - config.floor_below_trunk
    # Where would the camera have seen this cell's floor? At the height of the highest
    # known cell nearby (a landing's far end lies at the landing's height, and may be out
    # of view where the floor's height would be in view), else at the map's median.
    size = 2 * int(round(config.view_reference_radius / grid.geometry.resolution)) + 1
    nearby = ndimage.maximum_filter(np.where(known, grid.height_m, -np.inf), size=size,
                                    mode="nearest")[candidates]
    local = np.isfinite(nearby)
    index = np.nonzero(candidates)
    centers = grid.geometry.cell_centers()[index]
    p_W = np.column_stack([centers, np.where(local, nearby, ground_z)])
    blocked = None if depth_m is None else projector.self_pixels(depth_m)
    count = projector.expected_points(p_W, X_WT, grid.geometry.resolution ** 2, blocked)
    seen = count >= config.view_min_points
    if grid.looked_at is not None:
        grid.looked_at[index] |= seen
    # Only unknown cells beside known ones matter for the costmap (they make their
    # neighbours an edge), and only there is the reference height local.
    edge = seen & local if config.view_needs_known_neighbour else seen
    grid.in_view[index] |= edge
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
    unknown = ~np.isfinite(grid.height_m)
    if grid.looked_at is not None:
        unknown &= ~grid.looked_at
    if grid.in_view is not None:
        unknown &= ~grid.in_view
    if not unknown.any():
        return grid
    centers = grid.geometry.cell_centers()[unknown]
    yaw = math.atan2(X_WT[1, 0], X_WT[0, 0])
    d = centers - X_WT[:2, 3]
    c, s = math.cos(yaw), math.sin(yaw)
    x_T, y_T = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    b = config.footprint_box
    inside = (x_T >= b[0]) & (x_T <= b[1]) & (y_T >= b[2]) & (y_T <= b[3])
    if not inside.any():
        return grid
    index = tuple(i[inside] for i in np.nonzero(unknown))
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
