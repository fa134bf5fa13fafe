"""Synthetic stand-ins with the interfaces of MotionModelSet and FootCostmap (tests, benches).

`SyntheticMotionModels` is an exactly known linear model: per footstep the CoM moves
`step_period_s * v_ref` and the swinging feet `foot_gain * step_period_s * v_ref`, and the
CoM velocity at the next touchdown is `v_ref` (a controller that tracks at once).
`GridFootCostmap` is a foot costmap from an `unsafe` grid, with the `.query` of
quadstep.perception.grid.FootCostmap. Both duck-type the real classes so that the planner
can be tested on answers that are known by hand.
"""

import dataclasses as dc
import typing

import numpy as np


@dc.dataclass
class Prediction:
    """What MotionModelSet.predict returns (the fields the planner reads)."""
    com_displacement_B: np.ndarray   # (n, 3)
    foot_displacement_B: np.ndarray  # (n, 2)
    com_velocity_B: np.ndarray       # (n, 3)


@dc.dataclass
class SyntheticMotionModels:
    """A linear motion model with a known answer (see the module docstring)."""
    step_period_s: float = 0.3
    foot_gain: float = 2.0

    def predict(self, v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B) -> Prediction:
        arrays = [np.atleast_2d(np.asarray(a, float)) for a in
                  (v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B)]
        n = max(len(a) for a in arrays)
        v_ref = np.broadcast_to(arrays[2], (n, 3))
        com = self.step_period_s * v_ref
        return Prediction(com_displacement_B=com.copy(),
                          foot_displacement_B=self.foot_gain * com[:, :2],
                          com_velocity_B=v_ref.copy())


@dc.dataclass
class CostmapQuery:
    known: np.ndarray
    unsafe: np.ndarray
    distance_m: np.ndarray
    height_m: np.ndarray


class GridFootCostmap:
    """A foot costmap over a regular grid (the FootCostmap interface, numpy only).

    Args:
        origin_xy: world x, y of the centre of cell (0, 0).
        resolution: cell size (m).
        unsafe: (nx, ny) bool, True on unsafe cells.
        known: (nx, ny) bool or None (all known).
        height_m: (nx, ny) float or None (all 0).
    """
    # distance_m > 0 exactly on known safe cells (the planner relies on it).
    distance_implies_safe = True

    def __init__(self, origin_xy, resolution: float, unsafe, known=None, height_m=None):
        from scipy import ndimage
        self.origin_xy = np.asarray(origin_xy, float)
        self.resolution = float(resolution)
        self.unsafe = np.asarray(unsafe, bool)
        self.shape = self.unsafe.shape
        self.known = np.ones(self.shape, bool) if known is None else np.asarray(known, bool)
        self.height_m = np.zeros(self.shape) if height_m is None else np.asarray(height_m, float)
        # As in FootCostmap: unknown cells are unsafe, distance 0 on unsafe cells.
        self.unsafe = self.unsafe | ~self.known
        if self.unsafe.any():
            self.distance_m = ndimage.distance_transform_edt(~self.unsafe) * self.resolution
        else:
            self.distance_m = np.full(self.shape, np.inf)

    @classmethod
    def from_function(cls, unsafe_fn: typing.Callable, x_range, y_range, resolution=0.01,
                      height_fn: typing.Optional[typing.Callable] = None) -> "GridFootCostmap":
        """Samples `unsafe_fn(x, y) -> bool array` at the cell centres of a window."""
        xs = np.arange(x_range[0], x_range[1] + 1e-9, resolution)
        ys = np.arange(y_range[0], y_range[1] + 1e-9, resolution)
        x, y = np.meshgrid(xs, ys, indexing="ij")
        height = None if height_fn is None else height_fn(x, y)
        return cls((xs[0], ys[0]), resolution, unsafe_fn(x, y), height_m=height)

    def query(self, xy) -> CostmapQuery:
        xy = np.asarray(xy, float).reshape(-1, 2)
        index = np.rint((xy - self.origin_xy) / self.resolution).astype(np.int64)
        inside = np.all((index >= 0) & (index < np.asarray(self.shape)), axis=1)
        ix = np.where(inside, index[:, 0], 0)
        iy = np.where(inside, index[:, 1], 0)
        return CostmapQuery(
            known=self.known[ix, iy] & inside,
            unsafe=self.unsafe[ix, iy] | ~inside,
            distance_m=np.where(inside, self.distance_m[ix, iy], 0.0),
            height_m=np.where(inside, self.height_m[ix, iy], np.nan))
