"""Times perception per camera frame: depth -> points -> map update, and the foot costmap.

    python analysis/bench_perception.py [--scenario scenario_1] [--frames 90]

Renders the scenario's terrain with the trunk-mounted RgbdSensor while the trunk moves
forward at 0.3 m/s (kinematically, stand pose), then times, per frame, the elevation
map update (depth image -> world points -> window move -> Kalman fusion) and the
costmap build (unsafe mask + distance transform), on the default grid. Rendering is
timed too but is the simulator's cost, not the map's.
"""

import argparse
import time

import numpy as np


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="scenario_1")
    parser.add_argument("--frames", type=int, default=90)
    args = parser.parse_args()

    from pydrake.math import RigidTransform
    from pydrake.systems.framework import DiagramBuilder

    from quadstep.perception.camera import AddDepthCamera, DepthProjector, depth_to_points_W
    from quadstep.perception.costmap import build_costmap
    from quadstep.perception.elevation_map import update_elevation_map, window_geometry
    from quadstep.perception.grid import ElevationGrid
    from quadstep.scenario import LoadScenario
    from quadstep.world import MakeWorld

    scenario = LoadScenario(None, args.scenario)
    builder = DiagramBuilder()
    world = MakeWorld(builder, scenario)
    camera = AddDepthCamera(builder, world.scene_graph, world.plant, "trunk", scenario.camera,
                            world.robot)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = world.plant.GetMyContextFromRoot(context)
    camera_context = camera.GetMyContextFromRoot(context)
    trunk = world.plant.GetBodyByName("trunk", world.robot)
    X_WB0 = world.plant.EvalBodyPoseInWorld(plant_context, trunk)

    map_config, costmap_config = scenario.elevation_map, scenario.costmap
    projector = DepthProjector(scenario.camera, map_config.self_filter_box)
    grid = ElevationGrid.unknown(window_geometry((0, 0), 0, map_config))
    render_ms, update_ms, costmap_ms, points = [], [], [], []
    camera.GetOutputPort("depth_image_32f").Eval(camera_context)  # the first render is slow
    for k in range(args.frames):
        t = k / scenario.camera.rate_hz
        X_WB = RigidTransform(X_WB0.rotation(), X_WB0.translation() + [0.3 * t, 0.0, 0.0])
        world.plant.SetFreeBodyPose(plant_context, trunk, X_WB)
        start = time.perf_counter()
        image = camera.GetOutputPort("depth_image_32f").Eval(camera_context)
        render_ms.append(1e3 * (time.perf_counter() - start))
        start = time.perf_counter()
        depth = np.asarray(image.data).reshape(image.height(), image.width())
        X = X_WB.GetAsMatrix4()
        p_W, variance = depth_to_points_W(projector, depth, X, map_config.point_noise_floor)
        yaw = float(np.arctan2(X[1, 0], X[0, 0]))
        grid = update_elevation_map(grid, p_W, variance, X[:2, 3], yaw, map_config)
        update_ms.append(1e3 * (time.perf_counter() - start))
        start = time.perf_counter()
        build_costmap(grid, costmap_config)
        costmap_ms.append(1e3 * (time.perf_counter() - start))
        points.append(len(p_W))

    total = np.add(update_ms, costmap_ms)
    nx, ny = grid.geometry.shape
    print(f"scenario {args.scenario}: {args.frames} frames of {scenario.camera.width} x "
          f"{scenario.camera.height} depth at {scenario.camera.rate_hz:g} Hz, "
          f"{int(np.median(points))} points per frame (median)")
    print(f"grid {nx} x {ny} cells = {nx * ny} ({map_config.length_x:g} m x "
          f"{map_config.length_y:g} m at {map_config.resolution:g} m)")
    for name, values in (("render (simulator)", render_ms), ("map update", update_ms),
                         ("costmap", costmap_ms), ("map update + costmap", total)):
        print(f"  {name:22s} median {np.median(values):6.2f} ms   p95 "
              f"{np.percentile(values, 95):6.2f} ms   max {np.max(values):6.2f} ms")
    budget_ms = 10.0
    print(f"map update + costmap p95 {'within' if np.percentile(total, 95) <= budget_ms else 'OVER'} "
          f"the {budget_ms:g} ms budget")


if __name__ == "__main__":
    main()
