"""The camera map's frame update is pinned: for recorded frames, its output is that of the
numpy update before parts of it were compiled (commit f1be0bd), bit for bit.

tests/data/map_frames.npz holds three frames of camera-map A* runs (N = 5) recorded with
that commit: scenario_1 seed 1 at its first frame (an unknown map: the footprint is
assumed) and at frame 70 (the first gap in view), and scenario_3 seed 2 at frame 140 (the
stairs); per frame the map before, the depth image (m), the trunk pose, and the map after,
with the camera and map configurations they ran with.
"""

import json
import pathlib

import numpy as np
import pytest

from quadstep.perception.camera import DepthProjector
from quadstep.perception.elevation_map import map_depth_frame
from quadstep.perception.grid import ElevationGrid, GridGeometry
from quadstep.scenario import CameraConfig, ElevationMapConfig

DATA = pathlib.Path(__file__).parent / "data" / "map_frames.npz"
FIELDS = ("height_m", "variance_m2", "in_view", "assumed", "looked_at")


def _grid(data, k, tag):
    geometry = GridGeometry(tuple(data[f"{k}_{tag}_origin"]), float(data[f"{k}_{tag}_resolution"]),
                            tuple(data[f"{k}_{tag}_shape"]))
    return ElevationGrid(geometry, *(data[f"{k}_{tag}_{f}"].copy() for f in FIELDS))


@pytest.fixture(scope="module")
def frames():
    data = np.load(DATA)
    camera = CameraConfig(**json.loads(str(data["camera"])))
    map_config = ElevationMapConfig(**json.loads(str(data["map"])))
    projector = DepthProjector(camera, map_config.self_filter_box, decimation=(
        map_config.points_per_cell, map_config.resolution, map_config.floor_below_trunk))
    return data, projector, map_config


def test_map_update_equals_the_pinned_outputs(frames):
    data, projector, map_config = frames
    for k in range(int(data["count"])):
        before, expected = _grid(data, k, "in"), _grid(data, k, "out")
        got = map_depth_frame(before, projector, data[f"{k}_depth"], data[f"{k}_X_WT"],
                              map_config)
        assert got.geometry == expected.geometry
        for field in FIELDS:
            # Bit for bit (NaN where NaN): the same operations in the same order.
            np.testing.assert_array_equal(getattr(got, field), getattr(expected, field),
                                          err_msg=f"frame {k}: {field}")
        # The input map is not modified.
        for field in FIELDS:
            np.testing.assert_array_equal(getattr(before, field), data[f"{k}_in_{field}"])


def test_pinned_frames_exercise_every_step(frames):
    # Each step of the update changes something in some frame: fusion (heights), view
    # marking (in_view, looked_at) and the footprint (assumed).
    data, _, _ = frames
    changed = {field: False for field in FIELDS}
    for k in range(int(data["count"])):
        for field in FIELDS:
            a, b = data[f"{k}_in_{field}"], data[f"{k}_out_{field}"]
            if a.shape != b.shape or a.tobytes() != b.tobytes():
                changed[field] = True
    assert all(changed.values()), changed
