"""The grid types that perception hands to planning: an elevation grid and a foot costmap.

Both live on a `GridGeometry`: an axis-aligned window of square cells in the world
xy plane. The window moves with the robot, but its cells stay on one global lattice
(cell centres at (k + 1/2) * resolution), so overlapping cells of two windows are
the same cells. Everything here is plain numpy; LeafSystem ports carry these
objects as AbstractValue.
"""

import dataclasses as dc
import math
import typing

import numpy as np


@dc.dataclass(frozen=True)
class GridGeometry:
    """An axis-aligned grid of square cells in the world xy plane.

    Args:
        origin_xy: world xy of the CENTRE of cell (0, 0) (m).
        resolution: cell side (m).
        shape: (nx, ny) cells along world x and y.
    """
    origin_xy: typing.Tuple[float, float]
    resolution: float
    shape: typing.Tuple[int, int]

    def __post_init__(self):
        object.__setattr__(self, "origin_xy", (float(self.origin_xy[0]), float(self.origin_xy[1])))
        object.__setattr__(self, "shape", (int(self.shape[0]), int(self.shape[1])))
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"GridGeometry: resolution must be positive, got {self.resolution}")

    @staticmethod
    def centered(center_xy, resolution: float, length_x: float, length_y: float) -> "GridGeometry":
        """The window of about length_x by length_y around center_xy, snapped to the lattice.

        Cell centres lie at (k + 1/2) * resolution, so windows centred anywhere share cells.
        """
        nx = max(1, int(round(length_x / resolution)))
        ny = max(1, int(round(length_y / resolution)))
        # Lattice index of the first cell: the window's low corner rounded to the lattice.
        kx = int(math.floor((center_xy[0] - 0.5 * nx * resolution) / resolution + 0.5))
        ky = int(math.floor((center_xy[1] - 0.5 * ny * resolution) / resolution + 0.5))
        return GridGeometry(((kx + 0.5) * resolution, (ky + 0.5) * resolution), resolution, (nx, ny))

    @property
    def lattice_index(self) -> typing.Tuple[int, int]:
        """The global lattice index (kx, ky) of cell (0, 0)."""
        return (int(round(self.origin_xy[0] / self.resolution - 0.5)),
                int(round(self.origin_xy[1] / self.resolution - 0.5)))

    @property
    def extent_xy(self) -> typing.Tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the window's outer cell boundaries (m)."""
        h = 0.5 * self.resolution
        return (self.origin_xy[0] - h, self.origin_xy[0] + (self.shape[0] - 0.5) * self.resolution,
                self.origin_xy[1] - h, self.origin_xy[1] + (self.shape[1] - 0.5) * self.resolution)

    def cell_centers(self) -> np.ndarray:
        """World xy of every cell centre, (nx, ny, 2)."""
        x = self.origin_xy[0] + self.resolution * np.arange(self.shape[0])
        y = self.origin_xy[1] + self.resolution * np.arange(self.shape[1])
        xx, yy = np.meshgrid(x, y, indexing="ij")
        return np.stack([xx, yy], axis=-1)

    def index_of(self, xy) -> typing.Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The cell holding each point: (ix, iy, inside), each (n,).

        Points outside the window (or NaN) get inside False and are clipped to a valid
        index, so ix and iy can always be used to index an array.
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            fx = np.floor((xy[:, 0] - self.origin_xy[0]) / self.resolution + 0.5)
            fy = np.floor((xy[:, 1] - self.origin_xy[1]) / self.resolution + 0.5)
            inside = ((fx >= 0) & (fx < self.shape[0]) & (fy >= 0) & (fy < self.shape[1]))
        ix = np.clip(np.nan_to_num(fx, nan=0.0, posinf=0.0, neginf=0.0), 0, self.shape[0] - 1)
        iy = np.clip(np.nan_to_num(fy, nan=0.0, posinf=0.0, neginf=0.0), 0, self.shape[1] - 1)
        return ix.astype(np.intp), iy.astype(np.intp), inside

    def overlap(self, other: "GridGeometry"):
        """Slices (self_slices, other_slices) of the cells two same-resolution windows share.

        Returns None when they share no cell or lie on different lattices.
        """
        if not math.isclose(self.resolution, other.resolution):
            return None
        (ax, ay), (bx, by) = self.lattice_index, other.lattice_index
        x0, x1 = max(ax, bx), min(ax + self.shape[0], bx + other.shape[0])
        y0, y1 = max(ay, by), min(ay + self.shape[1], by + other.shape[1])
        if x0 >= x1 or y0 >= y1:
            return None
        return ((slice(x0 - ax, x1 - ax), slice(y0 - ay, y1 - ay)),
                (slice(x0 - bx, x1 - bx), slice(y0 - by, y1 - by)))


@dc.dataclass
class ElevationGrid:
    """A 2.5D elevation map: per cell a height estimate and its variance.

    Args:
        geometry: the window.
        height_m: (nx, ny) height of the terrain's top surface (m); NaN = unknown.
        variance_m2: (nx, ny) variance of that estimate (m^2); inf where unknown.
    """
    geometry: GridGeometry
    height_m: np.ndarray
    variance_m2: np.ndarray

    @staticmethod
    def unknown(geometry: GridGeometry) -> "ElevationGrid":
        """A grid where every cell is unknown."""
        return ElevationGrid(geometry, np.full(geometry.shape, np.nan),
                             np.full(geometry.shape, np.inf))

    @property
    def known(self) -> np.ndarray:
        """(nx, ny) bool: cells with a height estimate."""
        return np.isfinite(self.height_m)

    def copy(self) -> "ElevationGrid":
        return ElevationGrid(self.geometry, self.height_m.copy(), self.variance_m2.copy())

    def moved_to(self, geometry: GridGeometry) -> "ElevationGrid":
        """This grid's estimates in another window: shared cells kept, new cells unknown."""
        if geometry == self.geometry:
            return self
        moved = ElevationGrid.unknown(geometry)
        shared = geometry.overlap(self.geometry)
        if shared is not None:
            new_slices, old_slices = shared
            moved.height_m[new_slices] = self.height_m[old_slices]
            moved.variance_m2[new_slices] = self.variance_m2[old_slices]
        return moved


@dc.dataclass
class CostmapQuery:
    """The costmap's answer for n query points; points outside the window are unknown."""
    known: np.ndarray       # (n,) bool
    unsafe: np.ndarray      # (n,) bool
    distance_m: np.ndarray  # (n,) metres to the nearest unsafe cell; 0 on unsafe cells
    height_m: np.ndarray    # (n,) NaN where unknown


@dc.dataclass
class FootCostmap:
    """Where a foot may land: unsafe cells and every cell's distance to the nearest one.

    Args:
        geometry: the window.
        height_m: (nx, ny) height (m); NaN = unknown.
        known: (nx, ny) bool, cells with a height.
        unsafe: (nx, ny) bool; unknown cells are unsafe.
        distance_m: (nx, ny) metres from the cell's centre to the nearest unsafe cell's
            centre; 0 on unsafe cells.
    """
    geometry: GridGeometry
    height_m: np.ndarray
    known: np.ndarray
    unsafe: np.ndarray
    distance_m: np.ndarray

    def query(self, xy) -> CostmapQuery:
        """Vectorised look-up of (n, 2) world xy points (a single (2,) point also works).

        Points outside the window (or NaN): known False, unsafe True, distance 0, height NaN.
        """
        ix, iy, inside = self.geometry.index_of(xy)
        return CostmapQuery(
            known=self.known[ix, iy] & inside,
            unsafe=self.unsafe[ix, iy] | ~inside,
            distance_m=np.where(inside, self.distance_m[ix, iy], 0.0),
            height_m=np.where(inside, self.height_m[ix, iy], np.nan))


def build_costmap(grid: ElevationGrid, config) -> FootCostmap:
    """The foot costmap of an elevation grid (see quadstep.perception.costmap)."""
    from quadstep.perception.costmap import build_costmap as _build
    return _build(grid, config)


def truth_elevation_grid(height_fn, center_xy, config) -> ElevationGrid:
    """The ground-truth grid around center_xy (see quadstep.perception.truth_map)."""
    from quadstep.perception.truth_map import truth_elevation_grid as _truth
    return _truth(height_fn, center_xy, config)
