"""The terrain of a scenario as solid boxes: one description for geometry and ground truth.

`Terrain3D.from_scenario(scenario)` turns the walkway, its gaps, steps and boxes
into a list of axis-aligned boxes. The same list is registered as collision and
visual geometry in the MultibodyPlant (world.py) and answers the exact
ground-truth height `height_at(x, y)` and the contract's unsafe-foothold test,
so the simulator and the metrics can never disagree.
"""

import dataclasses as dc
import typing

import numpy as np

from quadstep.scenario import Box, Gap, Scenario, Step

# The pit floor under the whole walkway has its top here: a foot in a gap falls 0.30 m.
PIT_TOP_Z = -0.30
# Thickness of the floor slabs and the pit floor (their tops are what matters).
SLAB_THICKNESS_M = 0.10
# Half-size of the floor of open ground (a flat floor with no edges within reach of any run).
OPEN_GROUND_HALF_SIZE_M = 100.0
# Height reported where there is no ground at all (beyond the walkway's ends and sides).
NO_GROUND = -np.inf
# The contract's ground-truth unsafe foothold: within this distance of an edge ...
UNSAFE_EDGE_DISTANCE_M = 0.02
# ... whose height jump is at least this.
UNSAFE_EDGE_JUMP_M = 0.03
_EDGE_SLACK_M = 1e-9


@dc.dataclass(frozen=True)
class TerrainBox:
    """A solid axis-aligned box in the world frame."""
    name: str
    center: np.ndarray  # (3,) m
    size: np.ndarray  # (3,) full extents, m

    @property
    def lower(self) -> np.ndarray:
        return self.center - self.size / 2

    @property
    def upper(self) -> np.ndarray:
        return self.center + self.size / 2

    @property
    def top_z(self) -> float:
        return float(self.center[2] + self.size[2] / 2)


def _box_from_bounds(name, x0, x1, y0, y1, z0, z1) -> TerrainBox:
    lower = np.array([x0, y0, z0], dtype=float)
    upper = np.array([x1, y1, z1], dtype=float)
    return TerrainBox(name=name, center=(lower + upper) / 2, size=upper - lower)


def _lateral_range(feature: typing.Union[Gap, Step], half_width: float):
    y_min = -half_width if feature.y_min is None else max(feature.y_min, -half_width)
    y_max = half_width if feature.y_max is None else min(feature.y_max, half_width)
    return y_min, y_max


def _floor_boxes(x_min, x_max, half_width, gaps) -> typing.List[TerrainBox]:
    """The walkway floor (top z = 0) as boxes, with the gaps' rectangles removed.

    The floor is cut into lateral strips at every gap's y bounds; within each
    strip, the x intervals not covered by a gap that spans the strip are solid.
    """
    y_cuts = {-half_width, half_width}
    rectangles = []
    for gap in gaps:
        y0, y1 = _lateral_range(gap, half_width)
        if y1 <= y0:
            continue
        rectangles.append((gap.x, gap.x + gap.width, y0, y1))
        y_cuts.update((y0, y1))
    y_cuts = sorted(y for y in y_cuts if -half_width <= y <= half_width)
    boxes = []
    for y0, y1 in zip(y_cuts[:-1], y_cuts[1:]):
        y_mid = (y0 + y1) / 2
        holes = sorted((gx0, gx1) for gx0, gx1, gy0, gy1 in rectangles if gy0 <= y_mid <= gy1)
        x = x_min
        solid = []
        for hole_x0, hole_x1 in holes:
            if hole_x0 > x:
                solid.append((x, min(hole_x0, x_max)))
            x = max(x, hole_x1)
        if x < x_max:
            solid.append((x, x_max))
        for sx0, sx1 in solid:
            if sx1 - sx0 > 1e-9:
                boxes.append(_box_from_bounds(
                    f"floor_{len(boxes)}", sx0, sx1, y0, y1, -SLAB_THICKNESS_M, 0.0))
    return boxes


@dc.dataclass
class Terrain3D:
    """A scenario's terrain: solid boxes, plus where the walkway is."""
    boxes: typing.List[TerrainBox]
    x_min: float
    x_max: float
    half_width: float
    open_ground: bool

    @staticmethod
    def from_scenario(scenario: Scenario) -> "Terrain3D":
        terrain = scenario.terrain
        features = terrain.features
        boxes = []
        if terrain.open_ground:
            s = OPEN_GROUND_HALF_SIZE_M
            boxes.append(_box_from_bounds("ground", -s, s, -s, s, -SLAB_THICKNESS_M, 0.0))
            x_min, x_max, half_width = -s, s, s
        else:
            x_min = terrain.x_min
            x_max = terrain.x_min + terrain.length
            half_width = terrain.width / 2
            boxes += _floor_boxes(x_min, x_max, half_width,
                                  [f for f in features if isinstance(f, Gap)])
            boxes.append(_box_from_bounds("pit_floor", x_min, x_max, -half_width, half_width,
                                          PIT_TOP_Z - SLAB_THICKNESS_M, PIT_TOP_Z))
        for i, feature in enumerate(features):
            if isinstance(feature, Step):
                y0, y1 = _lateral_range(feature, half_width)
                # A step stands on the floor; it reaches down to the floor slab's bottom so
                # that a step over a gap bridges it.
                boxes.append(_box_from_bounds(
                    f"step_{i}", feature.x, feature.x + feature.length, y0, y1,
                    -SLAB_THICKNESS_M, feature.height))
            elif isinstance(feature, Box):
                boxes.append(TerrainBox(name=f"box_{i}",
                                        center=np.asarray(feature.center, dtype=float),
                                        size=np.asarray(feature.size, dtype=float)))
        return Terrain3D(boxes=boxes, x_min=x_min, x_max=x_max, half_width=half_width,
                         open_ground=terrain.open_ground)

    @property
    def top_z(self) -> float:
        """The highest top of any terrain box (no terrain surface lies above it)."""
        return max(box.top_z for box in self.boxes)

    def height_at(self, x, y) -> np.ndarray:
        """The exact height of the terrain's top surface at world (x, y), vectorised.

        Floor 0, steps and boxes at their tops, gaps at the pit floor (-0.30), and
        NO_GROUND (-inf) beyond the walkway. Points on a box's boundary count as
        on the box (the higher surface wins at an edge).
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        x, y = np.broadcast_arrays(x, y)
        height = np.full(x.shape, NO_GROUND)
        for box in self.boxes:
            # A nanometre of slack, so that an edge written as x + width in the scenario
            # is on the box despite floating-point rounding.
            lower, upper = box.lower - _EDGE_SLACK_M, box.upper + _EDGE_SLACK_M
            inside = (x >= lower[0]) & (x <= upper[0]) & (y >= lower[1]) & (y <= upper[1])
            height = np.where(inside, np.maximum(height, box.top_z), height)
        return height

    def is_unsafe_foothold(self, x, y) -> np.ndarray:
        """The contract's ground-truth test of a touchdown point, vectorised.

        Unsafe: inside a gap or off the terrain (below the floor's level by more than
        the jump), or within 0.02 m of an edge whose height jump is at least 0.03 m.
        The edge test compares the height at the point with the heights 0.02 m away
        in eight directions, which is exact for the axis-aligned edges of the boxes.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        x, y = np.broadcast_arrays(x, y)
        center = self.height_at(x, y)
        unsafe = ~np.isfinite(center) | (center <= PIT_TOP_Z + 1e-9)
        r = UNSAFE_EDGE_DISTANCE_M
        d = r / np.sqrt(2.0)
        for dx, dy in ((r, 0), (-r, 0), (0, r), (0, -r), (d, d), (d, -d), (-d, d), (-d, -d)):
            neighbour = self.height_at(x + dx, y + dy)
            with np.errstate(invalid="ignore"):
                jump = np.abs(neighbour - center)
            unsafe |= ~np.isfinite(jump) | (jump >= UNSAFE_EDGE_JUMP_M)
        return unsafe

