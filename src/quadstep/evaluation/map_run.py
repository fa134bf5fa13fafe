"""`quadstep map`: build the elevation map and foot costmap during a short blind walk.

The robot walks blind from the scenario's start at 0.3 m/s for 2 s, then stands for
1 s, while the map (camera or ground truth) follows it; at the end the map is compared
with the ground truth over the cells it observed (docs/cli.md, `map`).

The walk uses the controller surrogate (quadstep.controller.robot.AddBlindRobot) when
it is installed. Without it, `--motion kinematic` (the fallback of `--motion auto`)
carries the trunk along the same scripted path (stand pose, pose set every camera
frame): the camera then sees exactly what it would from a perfectly steady walk.
This command is a whole-program run, like `simulate`, so it lives in evaluation/:
perception/ never imports controller/.
"""

import dataclasses as dc
import time
import typing

import numpy as np

from quadstep.errors import UsageError
from quadstep.files import JsonOutput, Output, check_output_file, write_outputs
from quadstep.files import write_atomically  # noqa: F401 (analysis/costmaps.py imports it from here)

WALK_SPEED_MPS = 0.3
WALK_DURATION_S = 2.0
STAND_DURATION_S = 1.0


def add_arguments(parser):
    parser.add_argument("--scenario-file", default=None, metavar="F",
                        help="scenario YAML file (default: the packaged scenarios/paper.yaml)")
    parser.add_argument("--scenario", default="scenario_1", metavar="NAME",
                        help="scenario name (default: scenario_1)")
    parser.add_argument("--source", choices=("camera", "truth"), default="camera",
                        help="elevation map from the depth camera or the ground truth "
                             "(default: camera)")
    parser.add_argument("--json", metavar="OUT.json", default=None,
                        help="write the comparison as JSON (default: none)")
    parser.add_argument("--png", metavar="OUT.png", default=None,
                        help="draw the map's foot costmap (and the truth's) to a PNG "
                             "(default: none)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the depth noise (default 0)")
    parser.add_argument("--depth-noise", type=float, default=None, metavar="COEF",
                        help="override the scenario's camera.depth_noise_coefficient "
                             "(std = COEF * depth^2; a D435 is about 0.002; default: the "
                             "scenario's)")
    parser.add_argument("--motion", choices=("auto", "controller", "kinematic"), default="auto",
                        help="walk with the controller surrogate, or carry the trunk along the "
                             "scripted path (default: auto, the controller when installed)")


@dc.dataclass
class MapRun:
    """What a map run produced."""
    grid: typing.Any           # ElevationGrid: the map at the end
    truth: typing.Any          # ElevationGrid: the ground truth on the same window
    costmap: typing.Any        # FootCostmap of grid
    truth_costmap: typing.Any  # FootCostmap of truth
    metrics: dict
    motion: str                # "controller" or "kinematic"
    p_WB_end: np.ndarray       # trunk position at the end (m)
    sim_time_s: float
    wall_time_s: float


def _controller_available() -> bool:
    try:
        from quadstep.controller.robot import AddBlindRobot  # noqa: F401
    except ImportError:
        return False
    return True


def map_run(scenario, source: str = "camera", seed: int = 0, motion: str = "auto") -> MapRun:
    """Walks (0.3 m/s for 2 s, then stands 1 s), mapping; compares with the ground truth."""
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from quadstep.perception.costmap import build_costmap
    from quadstep.perception.map_metrics import compare_to_truth
    from quadstep.perception.systems import AddPerception
    from quadstep.perception.truth_map import truth_elevation_grid
    from quadstep.scenario import Gap
    from quadstep.world import MakeWorld, StandDesiredState

    if motion == "auto":
        motion = "controller" if _controller_available() else "kinematic"
    if motion == "controller" and not _controller_available():
        raise UsageError("--motion controller: the controller surrogate "
                         "(quadstep.controller.robot) is not installed")
    builder = DiagramBuilder()
    world = MakeWorld(builder, scenario)
    plant = world.plant
    end_s = WALK_DURATION_S + STAND_DURATION_S
    if motion == "controller":
        from quadstep.controller.robot import AddBlindRobot
        robot = AddBlindRobot(builder, world, scenario, seed)
        commands = np.array([[WALK_SPEED_MPS, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]).T
        schedule = builder.AddNamedSystem("walk_schedule", TrajectorySource(
            PiecewisePolynomial.ZeroOrderHold([0.0, WALK_DURATION_S, end_s], commands)))
        builder.Connect(schedule.get_output_port(), robot.velocity_command_input)
    else:
        stand = builder.AddNamedSystem("stand_pose", ConstantVectorSource(
            StandDesiredState(plant, world.robot)))
        builder.Connect(stand.get_output_port(), plant.get_desired_state_input_port(world.robot))
    perception = AddPerception(builder, world, scenario, source=source, seed=seed)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(context)
    trunk = plant.GetBodyByName("trunk", world.robot)
    X_WB0 = plant.EvalBodyPoseInWorld(plant_context, trunk)
    heading = X_WB0.rotation().matrix()[:, 0] * np.array([1.0, 1.0, 0.0])
    heading /= max(np.linalg.norm(heading), 1e-12)

    start = time.perf_counter()
    if motion == "controller":
        simulator.Initialize()
        simulator.AdvanceTo(end_s)
    else:
        # The camera frame at t_k is taken at the start of the step that leaves t_k, so the
        # pose set after AdvanceTo(t_k) is the one it sees.
        q0 = plant.GetPositions(plant_context).copy()
        period_s = 1.0 / scenario.camera.rate_hz

        def carry(t):
            plant.SetPositions(plant_context, q0)
            plant.SetVelocities(plant_context, np.zeros(plant.num_velocities()))
            distance = WALK_SPEED_MPS * min(t, WALK_DURATION_S)
            plant.SetFreeBodyPose(plant_context, trunk, RigidTransform(
                X_WB0.rotation(), X_WB0.translation() + distance * heading))

        carry(0.0)
        simulator.Initialize()
        for k in range(1, int(round(end_s / period_s)) + 1):
            simulator.AdvanceTo(k * period_s)
            carry(k * period_s)
        simulator.AdvanceTo(end_s + 1e-6)
    wall_time_s = time.perf_counter() - start

    mapper = perception["mapper"]
    grid = mapper.GetOutputPort("elevation_map").Eval(mapper.GetMyContextFromRoot(context))
    terrain = world.terrain
    truth = truth_elevation_grid(terrain.height_at, None, scenario.elevation_map,
                                 geometry=grid.geometry)
    gaps = [f for f in scenario.terrain.features if isinstance(f, Gap)]
    metrics = compare_to_truth(grid, truth, scenario.costmap, gaps, terrain.half_width)
    p_WB_end = plant.EvalBodyPoseInWorld(plant_context, trunk).translation().copy()
    return MapRun(grid=grid, truth=truth, costmap=build_costmap(grid, scenario.costmap),
                  truth_costmap=build_costmap(truth, scenario.costmap), metrics=metrics,
                  motion=motion, p_WB_end=p_WB_end, sim_time_s=float(context.get_time()),
                  wall_time_s=wall_time_s)


# Colours of the paper's Fig. 4: unsafe red, traversable black; unknown a darker red.
COSTMAP_COLOURS = {"safe": (0.0, 0.0, 0.0), "unsafe": (0.85, 0.1, 0.1), "unknown": (0.4, 0.05, 0.05)}


def costmap_rgb(costmap) -> np.ndarray:
    """(ny, nx, 3) image of a costmap, rows along +y (for imshow with origin="lower")."""
    rgb = np.empty(costmap.unsafe.shape + (3,))
    rgb[...] = COSTMAP_COLOURS["safe"]
    rgb[costmap.unsafe] = COSTMAP_COLOURS["unsafe"]
    rgb[~costmap.known] = COSTMAP_COLOURS["unknown"]
    return np.transpose(rgb, (1, 0, 2))


def draw_costmap(ax, costmap, title: str = ""):
    """Draws a costmap on a matplotlib axis in world coordinates (m)."""
    x0, x1, y0, y1 = costmap.geometry.extent_xy
    ax.imshow(costmap_rgb(costmap), origin="lower", extent=(x0, x1, y0, y1),
              interpolation="nearest")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title, fontsize=9)


def _png(result: MapRun, scenario_name: str, source: str, path: str) -> None:
    """Draws the map's costmap beside the truth's into the PNG file `path`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.2), constrained_layout=True)
    draw_costmap(axes[0], result.costmap, f"{scenario_name}: {source} map's foot costmap")
    draw_costmap(axes[1], result.truth_costmap, f"{scenario_name}: ground truth, same window")
    for ax in axes:
        ax.plot(*result.p_WB_end[:2], marker="+", color="w", markersize=10)
    write_atomically(path, lambda temp: fig.savefig(temp, dpi=130, format="png"))
    plt.close(fig)


def run(args) -> int:
    from quadstep.scenario import LoadScenario

    for flag, path in (("--json", args.json), ("--png", args.png)):
        if path is not None:
            check_output_file(path, flag)
    scenario = LoadScenario(args.scenario_file, args.scenario)
    if args.depth_noise is not None:
        if not (np.isfinite(args.depth_noise) and args.depth_noise >= 0):
            raise UsageError(f"--depth-noise must be a non-negative number, got {args.depth_noise}")
        scenario.camera.depth_noise_coefficient = args.depth_noise
    result = map_run(scenario, source=args.source, seed=args.seed, motion=args.motion)
    m = result.metrics
    nx, ny = result.grid.geometry.shape
    print(f"quadstep map: {args.scenario}, {args.source} map, robot {result.motion}-driven "
          f"(0.3 m/s for 2 s, then standing 1 s); trunk ends at "
          f"x = {result.p_WB_end[0]:.3f} m, y = {result.p_WB_end[1]:.3f} m")
    print(f"  grid {nx} x {ny} at {result.grid.geometry.resolution:g} m; "
          f"{m['cells_observed']} cells observed")
    if m["height_error_m"]["median"] is not None:
        print(f"  height error vs truth: median {1e3 * m['height_error_m']['median']:.2f} mm, "
              f"p95 {1e3 * m['height_error_m']['p95']:.2f} mm; within 1 cm: "
              f"{100 * m['fraction_within_1cm']:.1f} %")
    print(f"  unsafe IoU over observed cells: {m['unsafe_iou']:.3f} "
          f"(map {m['unsafe_cells']['map']}, truth {m['unsafe_cells']['truth']}, "
          f"both {m['unsafe_cells']['both']})")
    edges = m["gap_edges"]
    if edges["rows"]:
        print(f"  gap edges: {edges['rows']} rows, {100 * edges['fraction_within_one_cell']:.1f} % "
              f"within one cell of the truth (max offset {edges['max_offset_cells']} cells)")
    print(f"  {result.sim_time_s:.2f} s simulated in {result.wall_time_s:.2f} s "
          f"(real-time factor {result.sim_time_s / max(result.wall_time_s, 1e-9):.2f})")
    outputs = []
    if args.json:
        document = dict(m, scenario=args.scenario, source=args.source, motion=result.motion,
                        seed=args.seed,
                        depth_noise_coefficient=scenario.camera.depth_noise_coefficient,
                        sim_time_s=result.sim_time_s,
                        wall_time_s=result.wall_time_s,
                        grid={"shape": [nx, ny], "resolution_m": result.grid.geometry.resolution})
        outputs.append(JsonOutput("--json", args.json, document))
    if args.png:
        outputs.append(Output("--png", args.png,
                              lambda path: _png(result, args.scenario, args.source, path)))
    write_outputs(outputs)
    return 0
