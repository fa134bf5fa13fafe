"""How well a (camera) elevation map matches the ground truth: plain numpy.

Everything is measured over the cells that the map observed (its known cells that are
not assumed, before the costmap fills sampling holes), as `quadstep map` reports it
(docs/cli.md, `map --json`).
"""

import numpy as np

from quadstep.perception.costmap import build_costmap
from quadstep.perception.grid import ElevationGrid


def gap_edge_offsets(map_costmap, truth_costmap, observed: np.ndarray, gaps, half_width: float,
                     search_m: float = 0.10):
    """Per gap edge and map row, how many cells the map's unsafe band starts from the truth's.

    For each edge (a gap's near edge scanned along +x from search_m before it, its far
    edge scanned along -x from search_m beyond it) and each row inside the gap's lateral
    range (one cell clear of its corners), the first unsafe cell of each costmap is found;
    rows where the map did not observe the scan's start are skipped.

    Returns:
        (n_rows,) integer offsets in cells (map minus truth along the scan); a row where the
        map finds no unsafe cell within the scan counts as a large offset (99).
    """
    geometry = map_costmap.geometry
    res = geometry.resolution
    x = geometry.origin_xy[0] + res * np.arange(geometry.shape[0])
    y = geometry.origin_xy[1] + res * np.arange(geometry.shape[1])
    offsets = []
    for gap in gaps:
        y_min = -half_width if gap.y_min is None else max(gap.y_min, -half_width)
        y_max = half_width if gap.y_max is None else min(gap.y_max, half_width)
        rows = np.flatnonzero((y > y_min + res) & (y < y_max - res))
        for edge_x, direction in ((gap.x, +1), (gap.x + gap.width, -1)):
            start_x, stop_x = edge_x - direction * search_m, edge_x + direction * 0.5 * gap.width
            lo, hi = sorted((start_x, stop_x))
            cols = np.flatnonzero((x >= lo) & (x <= hi))
            if cols.size < 2:
                continue
            if direction < 0:
                cols = cols[::-1]
            for row in rows:
                if not observed[cols[0], row]:
                    continue
                truth_hits = np.flatnonzero(truth_costmap.unsafe[cols, row])
                map_hits = np.flatnonzero(map_costmap.unsafe[cols, row])
                if not truth_hits.size:
                    continue
                offsets.append(int(map_hits[0] - truth_hits[0]) if map_hits.size else 99)
    return np.asarray(offsets, dtype=int)


def compare_to_truth(grid: ElevationGrid, truth: ElevationGrid, costmap_config, gaps=(),
                     half_width: float = np.inf) -> dict:
    """The contract's `map --json` figures of `grid` against `truth` (same geometry).

    Args:
        grid: the map under test.
        truth: the ground truth on the same window.
        costmap_config: builds both costmaps.
        gaps: the scenario's Gap features (for the edge test).
        half_width: the walkway's half width (gaps without y bounds span it).
    """
    if grid.geometry != truth.geometry:
        raise ValueError("compare_to_truth: the grids must share their geometry")
    observed = grid.observed
    both = observed & np.isfinite(truth.height_m)
    error = np.abs(grid.height_m[both] - truth.height_m[both])
    map_costmap = build_costmap(grid, costmap_config)
    truth_costmap = build_costmap(truth, costmap_config)
    a, b = map_costmap.unsafe & observed, truth_costmap.unsafe & observed
    union = np.count_nonzero(a | b)
    offsets = gap_edge_offsets(map_costmap, truth_costmap, observed, gaps, half_width)
    return {
        "cells_observed": int(observed.sum()),
        "height_error_m": {
            "median": float(np.median(error)) if error.size else None,
            "p95": float(np.percentile(error, 95)) if error.size else None,
        },
        "fraction_within_1cm": float(np.mean(error <= 0.01)) if error.size else None,
        "unsafe_iou": float(np.count_nonzero(a & b) / union) if union else 1.0,
        "cells_observed_without_ground": int(np.count_nonzero(observed & ~np.isfinite(truth.height_m))),
        "unsafe_cells": {"map": int(a.sum()), "truth": int(b.sum()), "both": int((a & b).sum())},
        "gap_edges": {
            "rows": int(offsets.size),
            "fraction_within_one_cell": float(np.mean(np.abs(offsets) <= 1)) if offsets.size else None,
            "max_offset_cells": int(np.max(np.abs(offsets))) if offsets.size else None,
        },
    }
