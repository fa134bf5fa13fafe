"""Compiled (numba) loops of a camera frame's map update, each the same arithmetic as the
numpy it replaces, operation for operation and in the same order, so maps are bit-identical
(tests/test_perception_core.py compares them with the numpy forms on rendered frames).

A frame touches about 10^5 pixels and 1.5 10^4 cells a few times over; in numpy each step
is a pass over a temporary array, here one loop does them all. Scalars that numpy would
treat as "weak" (a Python float against a float32 array: NEP 50) are passed in the
array's own type, as numpy would convert them. Compiled code is cached on disk beside
this module (numba's ``cache=True``).
"""

import functools
import math

import numba
import numpy as np

jit = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy")


@jit
def valid_pixels(depth, used, self_in, self_out, near, far):
    """Indices of the pixels that carry a point: depth (float32) within [near, far] (float32,
    as numpy compares a float32 array with a Python float), a used pixel, and not inside
    the self-filter interval [self_in, self_out] (float64: numpy promotes)."""
    n = depth.size
    index = np.empty(n, dtype=np.intp)
    m = 0
    for k in range(n):
        d = depth[k]
        if d >= near and d <= far and used[k]:
            d64 = np.float64(d)
            if not (d64 >= self_in[k] and d64 <= self_out[k]):
                index[m] = k
                m += 1
    return index[:m]


@jit
def world_points(rays_T, index, depth, R, p):
    """(n, 3) float32 points R rays_T[:, index] * depth + p, as DepthProjector.points_W's
    numpy computes them: ((R_k0 r0 + R_k1 r1) + R_k2 r2) * depth + p_k, all float32."""
    n = index.size
    points = np.empty((n, 3), dtype=np.float32)
    for j in range(n):
        i = index[j]
        r0, r1, r2 = rays_T[0, i], rays_T[1, i], rays_T[2, i]
        d = depth[j]
        for k in range(3):
            points[j, k] = (R[k, 0] * r0 + R[k, 1] * r1 + R[k, 2] * r2) * d + p[k]
    return points


@jit
def frame_observations(points, variance, origin_x, origin_y, resolution, half, nx, ny,
                       min_variance, top_surface_band):
    """Each cell's observation in one frame (fuse_points' first half): the precision-weighted
    fusion of the points on the cell's top surface.

    Args:
        points: (n, 3) float32 or float64; origin_x, origin_y, resolution and half (0.5) in
            the same type (numpy's arithmetic with Python floats).
        variance: (n,) float64, each point's height variance.
    Returns:
        (precision (cells,), precision-weighted height sum (cells,)), both float64; a cell
        with precision 0 has no observation.
    """
    n_cells = nx * ny
    n = points.shape[0]
    cell = np.empty(n, dtype=np.intp)
    z = np.empty(n)
    var = np.empty(n)
    m = 0
    for j in range(n):
        fx = (points[j, 0] - origin_x) / resolution + half
        fy = (points[j, 1] - origin_y) / resolution + half
        pz = points[j, 2]
        v = variance[j]
        if (fx >= 0 and fx < nx and fy >= 0 and fy < ny and np.isfinite(pz)
                and np.isfinite(v) and v > 0):
            cell[m] = np.intp(fx) * ny + np.intp(fy)
            z[m] = np.float64(pz)
            var[m] = v if v > min_variance else min_variance
            m += 1
    top = np.full(n_cells, -np.inf)
    for j in range(m):
        if z[j] > top[cell[j]]:
            top[cell[j]] = z[j]
    precision = np.zeros(n_cells)
    weighted = np.zeros(n_cells)
    for j in range(m):
        c = cell[j]
        if z[j] >= top[c] - top_surface_band - 3.0 * np.sqrt(var[j]):
            w = 1.0 / var[j]
            precision[c] += w
            weighted[c] += w * z[j]
    return precision, weighted


@jit
def fuse_observations(height, variance, assumed, has_assumed, precision, weighted,
                      mahalanobis_threshold, fuse_within, min_variance, multi_height_noise):
    """Fuses each observed cell's observation into the grid's estimate, in place
    (fuse_points' second half): new and higher observations replace the estimate, lower
    ones only add multi_height_noise to its variance, the rest are Kalman-fused."""
    for c in range(height.size):
        p = precision[c]
        if not p > 0:
            continue
        z_obs = weighted[c] / p
        var_obs = 1.0 / p
        prior_known = np.isfinite(height[c])
        if has_assumed:
            prior_known = prior_known and not assumed[c]
            assumed[c] = False
        if not prior_known:
            height[c] = z_obs
            variance[c] = var_obs
            continue
        gap = z_obs - height[c]
        limit = mahalanobis_threshold * np.sqrt(var_obs + variance[c])
        if not limit >= fuse_within:  # np.maximum: NaN stays NaN
            limit = limit if math.isnan(limit) else fuse_within
        if gap > limit:
            height[c] = z_obs
            variance[c] = var_obs
        elif gap < -limit:
            variance[c] += multi_height_noise
        else:
            gain = variance[c] / (variance[c] + var_obs)
            height[c] = height[c] + gain * gap
            shrunk = (1.0 - gain) * variance[c]
            variance[c] = shrunk if shrunk >= min_variance or math.isnan(shrunk) else min_variance


@jit
def nearby_maximum(height, radius):
    """(nx, ny): at each cell, the maximum known height (finite) within the
    (2 radius + 1)^2 square around it, clipped to the grid (-inf: none), as
    scipy.ndimage.maximum_filter of the known heights (-inf elsewhere), mode "nearest"
    (a maximum is exact, so the two separable passes give the same values)."""
    nx, ny = height.shape
    along_y = np.empty((nx, ny))
    for a in range(nx):
        for b in range(ny):
            best = -np.inf
            for c in range(max(b - radius, 0), min(b + radius, ny - 1) + 1):
                h = height[a, c]
                if np.isfinite(h) and h > best:
                    best = h
            along_y[a, b] = best
    out = np.empty((nx, ny))
    for a in range(nx):
        lo, hi = max(a - radius, 0), min(a + radius, nx - 1)
        for b in range(ny):
            best = -np.inf
            for c in range(lo, hi + 1):
                h = along_y[c, b]
                if h > best:
                    best = h
            out[a, b] = best
    return out


@jit
def view_candidates(height, in_view, looked_at):
    """(rows, cols) of the unknown cells not in view or never looked at, in C order."""
    nx, ny = height.shape
    rows = np.empty(nx * ny, dtype=np.intp)
    cols = np.empty(nx * ny, dtype=np.intp)
    m = 0
    for a in range(nx):
        for b in range(ny):
            if not np.isfinite(height[a, b]) and (not in_view[a, b] or not looked_at[a, b]):
                rows[m] = a
                cols[m] = b
                m += 1
    return rows[:m], cols[:m]


@jit
def mark_seen(in_view, looked_at, rows, cols, seen, local, needs_local):
    """looked_at |= seen; in_view |= seen (and local, when needs_local), at (rows, cols)."""
    for j in range(rows.size):
        if seen[j]:
            looked_at[rows[j], cols[j]] = True
            if local[j] or not needs_local:
                in_view[rows[j], cols[j]] = True


@jit
def cell_centers_at(origin_x, origin_y, resolution, rows, cols):
    """(n, 2) world xy of the centres of cells (rows, cols), as GridGeometry.cell_centers."""
    out = np.empty((rows.size, 2))
    for j in range(rows.size):
        out[j, 0] = origin_x + resolution * np.float64(rows[j])
        out[j, 1] = origin_y + resolution * np.float64(cols[j])
    return out


@jit
def footprint_cells(height, looked_at, in_view, origin_x, origin_y, resolution, px, py, c, s,
                    box):
    """Cells never looked at, not in view and unknown whose centre lies in the trunk-frame
    box [x_min, x_max, y_min, y_max] of a trunk at (px, py) with yaw cos c, sin s:
    (rows, cols), as assume_footprint's numpy finds them."""
    nx, ny = height.shape
    rows = np.empty(nx * ny, dtype=np.intp)
    cols = np.empty(nx * ny, dtype=np.intp)
    m = 0
    for a in range(nx):
        x = origin_x + resolution * np.float64(a)
        for b in range(ny):
            if np.isfinite(height[a, b]) or looked_at[a, b] or in_view[a, b]:
                continue
            y = origin_y + resolution * np.float64(b)
            d0, d1 = x - px, y - py
            x_T = c * d0 + s * d1
            y_T = -s * d0 + c * d1
            if x_T >= box[0] and x_T <= box[1] and y_T >= box[2] and y_T <= box[3]:
                rows[m] = a
                cols[m] = b
                m += 1
    return rows[:m], cols[:m]


@jit
def self_pixels(depth, self_in, self_out, near):
    """(n,) bool: depth (float32) below near (float32), or inside [self_in, self_out]."""
    n = depth.size
    out = np.empty(n, dtype=np.bool_)
    for k in range(n):
        d = depth[k]
        d64 = np.float64(d)
        out[k] = (d < near) | ((d64 >= self_in[k]) & (d64 <= self_out[k]))
    return out
