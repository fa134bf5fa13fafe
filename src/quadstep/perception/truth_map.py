"""The ground-truth elevation grid: the same grid type, filled from the terrain's exact heights.

A cell's height is the highest of n x n samples of `height_fn` over it (the top
surface that a 2.5D map estimates), so a cell that an edge crosses reads as the
higher side, as the camera map does. Where there is no ground (height -inf, off the
walkway) the cell is unknown (NaN). Plain numpy.
"""

import typing

import numpy as np

from quadstep.perception.grid import ElevationGrid, GridGeometry

HeightFunction = typing.Callable[[np.ndarray, np.ndarray], np.ndarray]


def sample_top_surface(height_fn: HeightFunction, geometry: GridGeometry,
                       subsamples: int = 4) -> np.ndarray:
    """(nx, ny) highest of subsamples^2 samples of height_fn(x, y) per closed cell; NaN: no ground."""
    n = max(1, int(subsamples))
    centers = geometry.cell_centers()
    # Closed cells (samples on the borders too): an edge on a cell border, where the
    # scenario puts edges at multiples of 0.02 m, reads as the higher side in both cells,
    # as a camera's points on that border may land in either.
    offsets = (np.linspace(-0.5, 0.5, n) if n > 1 else np.zeros(1)) * geometry.resolution
    highest = np.full(geometry.shape, -np.inf)
    for dx in offsets:
        for dy in offsets:
            z = np.asarray(height_fn(centers[..., 0] + dx, centers[..., 1] + dy), dtype=float)
            highest = np.fmax(highest, np.broadcast_to(z, geometry.shape))
    return np.where(np.isfinite(highest), highest, np.nan)


def truth_elevation_grid(height_fn: HeightFunction, center_xy, config,
                         geometry: typing.Optional[GridGeometry] = None) -> ElevationGrid:
    """The ground-truth grid of the window centred at center_xy (or of `geometry`).

    Args:
        height_fn: vectorised terrain height, e.g. Terrain3D.height_at; -inf = no ground.
        center_xy: the window's centre (world xy, m).
        config: a quadstep.scenario.ElevationMapConfig (resolution, window size, subsamples).
        geometry: the window itself, overriding center_xy.
    """
    if geometry is None:
        geometry = GridGeometry.centered(center_xy, config.resolution, config.length_x,
                                         config.length_y, config.lattice_offset)
    height_m = sample_top_surface(height_fn, geometry, config.truth_subsamples)
    variance_m2 = np.where(np.isfinite(height_m), 0.0, np.inf)
    return ElevationGrid(geometry, height_m, variance_m2)


class TruthMapCache:
    """The ground truth over a fixed region, sampled once, from which windows are cut.

    Windows that leave the region are sampled afresh (open ground has no bounds).

    Args:
        height_fn: vectorised terrain height.
        bounds_xy: (x_min, x_max, y_min, y_max) of the region to sample (m).
        config: a quadstep.scenario.ElevationMapConfig.
    """

    def __init__(self, height_fn: HeightFunction, bounds_xy, config):
        self._height_fn = height_fn
        self._config = config
        x_min, x_max, y_min, y_max = bounds_xy
        self._region = GridGeometry.centered(
            (0.5 * (x_min + x_max), 0.5 * (y_min + y_max)), config.resolution,
            x_max - x_min + 2 * config.resolution, y_max - y_min + 2 * config.resolution,
            config.lattice_offset)
        self._truth = truth_elevation_grid(height_fn, None, config, geometry=self._region)

    @property
    def region(self) -> ElevationGrid:
        """The whole sampled region."""
        return self._truth

    def window(self, geometry: GridGeometry) -> ElevationGrid:
        """The ground truth of one window."""
        shared = geometry.overlap(self._region)
        if shared is not None:
            window_slices, region_slices = shared
            covered = all(s.stop - s.start == n for s, n in zip(window_slices, geometry.shape))
            if covered:
                return ElevationGrid(geometry, self._truth.height_m[region_slices].copy(),
                                     self._truth.variance_m2[region_slices].copy())
        return truth_elevation_grid(self._height_fn, None, self._config, geometry=geometry)
