"""Terrain perception: elevation maps (depth camera or ground truth) and the foot costmap.

Plain numpy/scipy algorithms (grid, costmap, elevation_map, truth_map, camera,
map_metrics) and the thin LeafSystems that wrap them (systems). Nothing here imports
controller/: `quadstep map`, which walks the robot with the controller surrogate, is a
whole-program run and lives in evaluation/map_run.py.
"""

from quadstep.perception.grid import (CostmapQuery, ElevationGrid, FootCostmap,  # noqa: F401
                                      GridGeometry)
from quadstep.perception.costmap import build_costmap  # noqa: F401
from quadstep.perception.truth_map import truth_elevation_grid  # noqa: F401

__all__ = ["CostmapQuery", "ElevationGrid", "FootCostmap", "GridGeometry", "build_costmap",
           "truth_elevation_grid"]
