"""The foot costmap: which cells a foot must not land on, and how far each cell is from one.

Plain numpy/scipy (no simulator). Unlike the original implementation, whose
y-gradient overwrote its x-gradient so that only edges across the walking
direction were seen, the height variation is taken over a square neighbourhood,
so edges in every direction count.
"""

import typing

import numpy as np
from scipy import ndimage

from quadstep.perception.grid import ElevationGrid, FootCostmap

# Unknown cells take this height in the variation test: a known cell beside an
# unknown one might stand at an edge (a gap seen from before it), so it is unsafe.
_UNKNOWN_HEIGHT_M = -1.0e3


def fill_sampling_holes(height_m: np.ndarray, min_known_neighbours: int,
                        max_spread_m: float = np.inf) -> np.ndarray:
    """Fills unknown cells that have at least `min_known_neighbours` of 8 neighbours known,
    where those neighbours agree within `max_spread_m` (their highest minus their lowest).

    A far-away floor seen at a grazing angle leaves single unobserved cells between
    observed ones; an occlusion (a gap's inside, the shadow behind a step down) leaves a
    region known on one side only, or a one-cell shadow between two levels. Filled cells
    get the mean of their known neighbours. A hole whose neighbours disagree lies on an
    edge: filled, it would turn the step into a ramp of two smaller steps that the
    variation test passes, so it stays unknown. Returns a new array.
    """
    known = np.isfinite(height_m)
    if min_known_neighbours > 8 or known.all() or not known.any():
        return height_m.copy()
    kernel = np.ones((3, 3))
    kernel[1, 1] = 0.0
    count = ndimage.convolve(known.astype(float), kernel, mode="constant", cval=0.0)
    total = ndimage.convolve(np.where(known, height_m, 0.0), kernel, mode="constant", cval=0.0)
    fill = ~known & (count >= min_known_neighbours - 0.5)
    if np.isfinite(max_spread_m) and fill.any():
        # The centre is unknown, so a 3 x 3 window's extremes are its neighbours'.
        spread = (ndimage.maximum_filter(np.where(known, height_m, -np.inf), size=3,
                                         mode="constant", cval=-np.inf)
                  - ndimage.minimum_filter(np.where(known, height_m, np.inf), size=3,
                                           mode="constant", cval=np.inf))
        fill &= spread <= max_spread_m
    filled = height_m.copy()
    filled[fill] = total[fill] / count[fill]
    return filled


def unsafe_mask(height_m: np.ndarray, resolution: float, config,
                no_ground: typing.Optional[np.ndarray] = None) -> np.ndarray:
    """Unsafe cells of a height array (NaN = unknown); see build_costmap.

    no_ground: the unknown cells that count as a drop for their neighbours (None: all
    unknown cells); the other unknown cells are unsafe but leave their neighbours alone.
    """
    known = np.isfinite(height_m)
    drop = ~known if no_ground is None else no_ground & ~known
    # Unknown cells that are not a drop are left out of the max and the min.
    for_max = np.where(known, height_m, np.where(drop, _UNKNOWN_HEIGHT_M, -np.inf))
    for_min = np.where(known, height_m, np.where(drop, _UNKNOWN_HEIGHT_M, np.inf))
    size = 2 * int(config.neighbourhood_radius_cells) + 1
    # mode="nearest": the window's border is not an edge.
    variation = (ndimage.maximum_filter(for_max, size=size, mode="nearest")
                 - ndimage.minimum_filter(for_min, size=size, mode="nearest"))
    unsafe = ~known | (variation > config.gradient_threshold)
    hole_size = 2 * int(round(config.hole_radius / resolution)) + 1
    if hole_size > 1:
        highest = ndimage.maximum_filter(for_max, size=hole_size, mode="nearest")
        unsafe |= known & (highest - height_m > config.hole_depth)
    return unsafe


def distance_to_unsafe_m(unsafe: np.ndarray, resolution: float) -> np.ndarray:
    """Euclidean distance (m) from every cell's centre to the nearest unsafe cell's centre.

    Outside the window counts as unsafe (as a query there says), so the distance is
    finite even when no cell is unsafe: at most the distance to just beyond the border.
    """
    padded = np.zeros((unsafe.shape[0] + 2, unsafe.shape[1] + 2), dtype=bool)
    padded[1:-1, 1:-1] = ~unsafe
    return ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * resolution


def build_costmap(grid: ElevationGrid, config) -> FootCostmap:
    """The foot costmap of an elevation grid.

    A cell is unsafe when it is unknown (after filling single sampling holes whose known
    neighbours agree within `config.gradient_threshold`), when the
    heights within its (2 r + 1)^2 neighbourhood differ by more than
    `config.gradient_threshold` (unknown neighbours with no ground, see
    ElevationGrid.in_view, count as a drop), or when it lies
    more than `config.hole_depth` below the highest cell within `config.hole_radius` (a
    gap's pit floor). distance_m is the Euclidean distance transform of the safe cells
    (scipy), in metres.

    Args:
        grid: the elevation grid.
        config: a quadstep.scenario.CostmapConfig.
    """
    resolution = grid.geometry.resolution
    height_m = fill_sampling_holes(grid.height_m, int(config.fill_min_known_neighbours),
                                   float(config.gradient_threshold))
    known = np.isfinite(height_m)
    unsafe = unsafe_mask(height_m, resolution, config, grid.no_ground())
    return FootCostmap(geometry=grid.geometry, height_m=height_m, known=known, unsafe=unsafe,
                       distance_m=distance_to_unsafe_m(unsafe, resolution))
