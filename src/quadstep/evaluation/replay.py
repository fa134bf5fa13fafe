"""Overlays of a run's Meshcat replay: the foot costmap, each replan's planned footholds and
the executed footholds, drawn into the recording so that the HTML file shows them."""

import numpy as np

# Colours (RGBA): executed footholds, planned footholds, unsafe cells.
EXECUTED_RGBA = (0.1, 0.8, 0.2, 1.0)
PLANNED_RGBA = (0.2, 0.5, 1.0, 0.9)
UNSAFE_RGBA = (0.9, 0.1, 0.1, 1.0)
FOOTHOLD_RADIUS_M = 0.015


def _sphere(meshcat, path, p_W, radius, rgba):
    from pydrake.geometry import Rgba, Sphere
    from pydrake.math import RigidTransform
    meshcat.SetObject(path, Sphere(radius), Rgba(*rgba))
    meshcat.SetTransform(path, RigidTransform(np.asarray(p_W, dtype=float)))


def _ground_z(terrain, xy):
    z = terrain.height_at(xy[..., 0], xy[..., 1])
    return np.where(np.isfinite(z), z, -0.30)


def AddCostmapCloud(meshcat, costmap, path="/quadstep/costmap_unsafe"):
    """The costmap's unsafe cells as red points at their height (unknown cells at z = 0)."""
    from pydrake.geometry import Rgba
    from pydrake.perception import BaseField, Fields, PointCloud
    centers = costmap.geometry.cell_centers()
    mask = costmap.unsafe & costmap.known
    xy = centers[mask]
    if len(xy) == 0:
        return
    z = np.nan_to_num(costmap.height_m[mask], nan=0.0) + 0.005
    cloud = PointCloud(len(xy), Fields(BaseField.kXYZs))
    cloud.mutable_xyzs()[:] = np.vstack([xy.T, z])
    meshcat.SetObject(path, cloud, point_size=0.012, rgba=Rgba(*UNSAFE_RGBA))


def AddReplayOverlays(meshcat, outcome):
    """Adds the executed footholds, the plans' footholds and the last costmap to `meshcat`."""
    from quadstep.evaluation.logging import touchdown_footholds_W
    terrain = outcome.traversal.world.terrain
    footholds = touchdown_footholds_W(outcome.records).reshape(-1, 2)
    z = _ground_z(terrain, footholds)
    for i, (xy, height) in enumerate(zip(footholds, z)):
        _sphere(meshcat, f"/quadstep/executed_footholds/{i}", [xy[0], xy[1], height],
                FOOTHOLD_RADIUS_M, EXECUTED_RGBA)
    for k, plan in enumerate(outcome.plans):
        planned = np.asarray(plan.footholds_W, dtype=float).reshape(-1, 2)
        heights = _ground_z(terrain, planned)
        for j, (xy, height) in enumerate(zip(planned, heights)):
            _sphere(meshcat, f"/quadstep/plans/{k:03d}/{j}", [xy[0], xy[1], height + 0.01],
                    0.6 * FOOTHOLD_RADIUS_M, PLANNED_RGBA)
    costmap_builder = outcome.traversal.costmap_builder
    if costmap_builder is not None and getattr(outcome, "last_costmap", None) is not None:
        AddCostmapCloud(meshcat, outcome.last_costmap)
