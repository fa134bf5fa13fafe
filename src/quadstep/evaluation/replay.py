"""A run's self-contained Meshcat replay: the terrain and the robot (the visualizer's
recording), plus the foot costmap and the planned footholds of each replan, each shown
while its plan was in force, and the executed footholds, each shown from its touchdown on.

Colours: executed footholds green, planned footholds blue, unsafe (or unknown) cells red.
"""

import numpy as np

EXECUTED_RGBA = (0.1, 0.8, 0.2, 1.0)
PLANNED_RGBA = (0.2, 0.5, 1.0, 0.9)
UNSAFE_RGBA = (0.9, 0.1, 0.1, 1.0)
FOOTHOLD_RADIUS_M = 0.015


def _ground_z(terrain, xy):
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    z = terrain.height_at(xy[:, 0], xy[:, 1])
    return np.where(np.isfinite(z), z, -0.30)


def _sphere(meshcat, path, p_W, radius, rgba):
    from pydrake.geometry import Rgba, Sphere
    from pydrake.math import RigidTransform
    meshcat.SetObject(path, Sphere(radius), Rgba(*rgba))
    meshcat.SetTransform(path, RigidTransform(np.asarray(p_W, dtype=float)))


def _costmap_cloud(meshcat, path, costmap):
    """The costmap's unsafe cells as red points at their height (unknown cells at z = 0)."""
    from pydrake.geometry import Rgba
    from pydrake.perception import BaseField, Fields, PointCloud
    centers = costmap.geometry.cell_centers()
    mask = costmap.unsafe
    xy = centers[mask]
    if len(xy) == 0:
        return False
    z = np.nan_to_num(np.where(costmap.known[mask], costmap.height_m[mask], 0.0), nan=0.0)
    z = np.maximum(z, -0.30) + 0.004
    cloud = PointCloud(len(xy), Fields(BaseField.kXYZs))
    cloud.mutable_xyzs()[:] = np.vstack([xy.T, z]).astype(np.float32)
    meshcat.SetObject(path, cloud, point_size=0.015, rgba=Rgba(*UNSAFE_RGBA))
    return True


def _show_between(animation, path, t_on, t_off):
    """Keyframes: hidden at the start, visible from t_on, hidden again from t_off (or never)."""
    animation.SetProperty(animation.frame(animation.start_time()), path, "visible", False)
    animation.SetProperty(animation.frame(max(t_on, animation.start_time())), path, "visible", True)
    if t_off is not None:
        animation.SetProperty(animation.frame(t_off), path, "visible", False)


def AddReplayOverlays(meshcat, visualizer, outcome):
    """Adds the overlays to the recording and publishes it; `meshcat.StaticHtml()` is then
    the replay (`quadstep simulate --html` writes it)."""
    from quadstep.evaluation.logging import touchdown_footholds_W
    animation = visualizer.get_mutable_recording()
    terrain = outcome.traversal.world.terrain
    records = [r for r in outcome.records if r.swing_diagonal in (0, 1)]
    footholds = touchdown_footholds_W(records)
    for i, (record, pair) in enumerate(zip(records, footholds)):
        for j, (xy, z) in enumerate(zip(pair, _ground_z(terrain, pair))):
            path = f"/quadstep/executed_footholds/{i:03d}_{j}"
            _sphere(meshcat, path, [xy[0], xy[1], z], FOOTHOLD_RADIUS_M, EXECUTED_RGBA)
            _show_between(animation, path, record.time_s, None)
    times = [plan.time_s for plan in outcome.plans] + [None]
    for k, plan in enumerate(outcome.plans):
        planned = np.asarray(plan.footholds_W, dtype=float).reshape(-1, 2)
        group = f"/quadstep/plans/{k:03d}"
        for j, (xy, z) in enumerate(zip(planned, _ground_z(terrain, planned))):
            _sphere(meshcat, f"{group}/{j:02d}", [xy[0], xy[1], z + 0.01],
                    0.6 * FOOTHOLD_RADIUS_M, PLANNED_RGBA)
        if len(planned):
            _show_between(animation, group, plan.time_s, times[k + 1])
        if k < len(outcome.costmaps) and outcome.costmaps[k] is not None:
            path = f"/quadstep/costmap/{k:03d}"
            if _costmap_cloud(meshcat, path, outcome.costmaps[k]):
                _show_between(animation, path, plan.time_s, times[k + 1])
    visualizer.PublishRecording()
