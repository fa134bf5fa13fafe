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
    parser.add_argument("--closed-loop", action="store_true",
                        help="also time `quadstep map`'s 3 s controller walk, truth vs camera map")
    args = parser.parse_args()
    import os

    from pydrake.math import RigidTransform
    from pydrake.systems.framework import DiagramBuilder

    from quadstep.perception.camera import AddDepthCamera, DepthProjector
    from quadstep.perception.costmap import build_costmap
    from quadstep.perception.elevation_map import map_depth_frame, window_geometry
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
    projector = DepthProjector(scenario.camera, map_config.self_filter_box, decimation=(
        map_config.points_per_cell, map_config.resolution, map_config.floor_below_trunk))
    grid = ElevationGrid.unknown(window_geometry((0, 0), 0, map_config), track_view=True)
    render_ms, update_ms, costmap_ms, cpu_ms, points = [], [], [], [], []
    camera.GetOutputPort("depth_image_32f").Eval(camera_context)  # the first render is slow
    for k in range(args.frames):
        t = k / scenario.camera.rate_hz
        X_WB = RigidTransform(X_WB0.rotation(), X_WB0.translation() + [0.3 * t, 0.0, 0.0])
        world.plant.SetFreeBodyPose(plant_context, trunk, X_WB)
        start = time.perf_counter()
        image = camera.GetOutputPort("depth_image_32f").Eval(camera_context)
        render_ms.append(1e3 * (time.perf_counter() - start))
        start, cpu = time.perf_counter(), time.process_time()
        depth = np.asarray(image.data).reshape(image.height(), image.width())
        grid = map_depth_frame(grid, projector, depth, X_WB.GetAsMatrix4(), map_config)
        update_ms.append(1e3 * (time.perf_counter() - start))
        middle = time.perf_counter()
        build_costmap(grid, costmap_config)
        costmap_ms.append(1e3 * (time.perf_counter() - middle))
        cpu_ms.append(1e3 * (time.process_time() - cpu))
        points.append(len(projector.valid_depths(depth)[0]))

    total = np.add(update_ms, costmap_ms)
    nx, ny = grid.geometry.shape
    print(f"scenario {args.scenario}: {args.frames} frames of {scenario.camera.width} x "
          f"{scenario.camera.height} depth at {scenario.camera.rate_hz:g} Hz, "
          f"{int(np.median(points))} points per frame (median)")
    print(f"grid {nx} x {ny} cells = {nx * ny} ({map_config.length_x:g} m x "
          f"{map_config.length_y:g} m at {map_config.resolution:g} m)")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (other users' jobs "
          f"inflate wall times; the CPU time of this process is given too)")
    for name, values in (("render (simulator)", render_ms), ("map update", update_ms),
                         ("costmap", costmap_ms), ("map update + costmap", total),
                         ("  ... its CPU time", cpu_ms)):
        print(f"  {name:22s} median {np.median(values):6.2f} ms   p95 "
              f"{np.percentile(values, 95):6.2f} ms   max {np.max(values):6.2f} ms")
    budget_ms = 10.0
    print(f"map update + costmap p95 {'within' if np.percentile(total, 95) <= budget_ms else 'OVER'} "
          f"the {budget_ms:g} ms budget")
    if args.closed_loop:
        from quadstep.evaluation.map_run import map_run
        print("closed loop: `quadstep map` (controller walk, 3 s simulated, plant at "
              f"{scenario.plant.time_step * 1e3:g} ms)")
        for source in ("truth", "camera"):
            result = map_run(scenario, source=source, seed=0, motion="auto")
            print(f"  {source:6s} map: {result.wall_time_s:.2f} s wall, real-time factor "
                  f"{result.sim_time_s / result.wall_time_s:.2f} ({result.motion}); "
                  f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
