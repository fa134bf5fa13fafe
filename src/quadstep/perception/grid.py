"""The grid types that perception hands to planning: an elevation grid and a foot costmap.

Both live on a `GridGeometry`: an axis-aligned window of square cells in the world
xy plane. The window moves with the robot, but its cells stay on one global lattice
(cell centres at (k + lattice_offset) * resolution), so overlapping cells of two
windows are the same cells. Everything here is plain numpy; LeafSystem ports carry these
objects as AbstractValue.
"""

import dataclasses as dc
import functools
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
    def centered(center_xy, resolution: float, length_x: float, length_y: float,
                 lattice_offset: float = 0.5) -> "GridGeometry":
        """The window of about length_x by length_y around center_xy, snapped to the lattice.

        Cell centres lie at (k + lattice_offset) * resolution for integers k, so windows
        centred anywhere share cells.
        """
        nx = max(1, int(round(length_x / resolution)))
        ny = max(1, int(round(length_y / resolution)))
        # Lattice index of the first cell: the window's low corner rounded to the lattice.
        kx = int(round((center_xy[0] - 0.5 * (nx - 1) * resolution) / resolution - lattice_offset))
        ky = int(round((center_xy[1] - 0.5 * (ny - 1) * resolution) / resolution - lattice_offset))
        return GridGeometry(((kx + lattice_offset) * resolution, (ky + lattice_offset) * resolution),
                            resolution, (nx, ny))

    def _lattice(self) -> typing.Tuple[typing.Tuple[int, int], typing.Tuple[float, float]]:
        """(lattice index of cell (0, 0), lattice offset in cells) per axis."""
        index, offset = [], []
        for o in self.origin_xy:
            u = o / self.resolution
            k = math.floor(u + 1e-9)
            index.append(int(k))
            offset.append(u - k if u - k > 1e-9 else 0.0)
        return tuple(index), tuple(offset)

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
        (ax, ay), offset_a = self._lattice()
        (bx, by), offset_b = other._lattice()
        if not all(math.isclose(a, b, abs_tol=1e-6) for a, b in zip(offset_a, offset_b)):
            return None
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
        in_view: (nx, ny) bool or None. A camera map marks the cells that the camera
            has looked at closely enough to have seen a floor there: an unknown cell
            in view is a hole or an occlusion (no ground that the camera could see),
            one never in view is merely unexplored. None (ground truth): every unknown
            cell has no ground.
        assumed: (nx, ny) bool or None: cells whose height is assumed, not observed (the
            ground the robot stands on before the camera has seen it); the first
            observation replaces them.
        looked_at: (nx, ny) bool or None: cells that were ever in the camera's view at
            the map's ground height (a superset of in_view): only cells never looked at
            may be assumed.
    """
    geometry: GridGeometry
    height_m: np.ndarray
    variance_m2: np.ndarray
    in_view: typing.Optional[np.ndarray] = None
    assumed: typing.Optional[np.ndarray] = None
    looked_at: typing.Optional[np.ndarray] = None

    @staticmethod
    def unknown(geometry: GridGeometry, track_view: bool = False) -> "ElevationGrid":
        """A grid where every cell is unknown (and, with track_view, none yet in view)."""
        return ElevationGrid(geometry, np.full(geometry.shape, np.nan),
                             np.full(geometry.shape, np.inf),
                             np.zeros(geometry.shape, dtype=bool) if track_view else None,
                             np.zeros(geometry.shape, dtype=bool) if track_view else None,
                             np.zeros(geometry.shape, dtype=bool) if track_view else None)

    @property
    def observed(self) -> np.ndarray:
        """(nx, ny) bool: cells with a height from an observation (not assumed)."""
        known = np.isfinite(self.height_m)
        return known if self.assumed is None else known & ~self.assumed

    @property
    def known(self) -> np.ndarray:
        """(nx, ny) bool: cells with a height estimate."""
        return np.isfinite(self.height_m)

    def no_ground(self) -> np.ndarray:
        """(nx, ny) bool: unknown cells that count as having no ground (see in_view)."""
        unknown = ~np.isfinite(self.height_m)
        return unknown if self.in_view is None else unknown & self.in_view

    def copy(self) -> "ElevationGrid":
        return ElevationGrid(self.geometry, self.height_m.copy(), self.variance_m2.copy(),
                             None if self.in_view is None else self.in_view.copy(),
                             None if self.assumed is None else self.assumed.copy(),
                             None if self.looked_at is None else self.looked_at.copy())

    def __deepcopy__(self, memo) -> "ElevationGrid":
        # A deep copy (the geometry is immutable): Drake clones a map held as abstract
        # state twice at every update of its system, and copy.deepcopy's generic walk of
        # the dataclass cost ten times these array copies.
        return self.copy()

    def moved_to(self, geometry: GridGeometry) -> "ElevationGrid":
        """This grid's estimates in another window: shared cells kept, new cells unknown."""
        if geometry == self.geometry:
            return self
        moved = ElevationGrid.unknown(geometry, track_view=self.in_view is not None)
        shared = geometry.overlap(self.geometry)
        if shared is not None:
            new_slices, old_slices = shared
            moved.height_m[new_slices] = self.height_m[old_slices]
            moved.variance_m2[new_slices] = self.variance_m2[old_slices]
            if self.in_view is not None:
                moved.in_view[new_slices] = self.in_view[old_slices]
            if self.assumed is not None:
                moved.assumed[new_slices] = self.assumed[old_slices]
            if self.looked_at is not None:
                moved.looked_at[new_slices] = self.looked_at[old_slices]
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

    A costmap is a value: its arrays are not changed after it is made (`usable_distance_m`
    is derived from them once).
    """
    geometry: GridGeometry
    height_m: np.ndarray
    known: np.ndarray
    unsafe: np.ndarray
    distance_m: np.ndarray

    @functools.cached_property
    def usable_distance_m(self) -> np.ndarray:
        """(nx, ny) what a foot may use: the distance to the nearest unsafe cell on known safe
        cells, 0 elsewhere. That is distance_m itself, 0 on unsafe cells, unknown cells
        being unsafe (build_costmap's invariant, tested), as a C-contiguous float array."""
        return np.ascontiguousarray(self.distance_m, dtype=float)

    def height_at(self, x: float, y: float) -> float:
        """One point's height (NaN outside the window or on an unknown cell)."""
        ix = math.floor((x - self.geometry.origin_xy[0]) / self.geometry.resolution + 0.5)
        iy = math.floor((y - self.geometry.origin_xy[1]) / self.geometry.resolution + 0.5)
        if 0 <= ix < self.geometry.shape[0] and 0 <= iy < self.geometry.shape[1]:
            return float(self.height_m[ix, iy])
        return math.nan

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

