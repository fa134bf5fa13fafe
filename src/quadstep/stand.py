"""Standing under the plant's joint PD: the foundation's check of the model and terrain.

`quadstep stand` holds the stand pose on a scenario's start and reports how the
trunk settled (height above the ground, tilt) and how far the feet slid;
`--html` writes a self-contained Meshcat replay.
"""

import dataclasses as dc
import time

import numpy as np

from quadstep import aliengo
from quadstep.cli_common import add_scenario_arguments, load_scenario_from_args
from quadstep.errors import UsageError
from quadstep.files import JsonOutput, Output, check_output_file, write_outputs, write_text_atomic


@dc.dataclass
class StandingReport:
    scenario: str
    duration_s: float
    trunk_height_m: float  # final trunk height above the ground under the start
    stand_height_m: float  # the model's documented stand height
    tilt_deg: float  # final angle between the trunk's z axis and the world's
    max_foot_slide_m: float  # largest horizontal foot displacement over the run
    realtime_factor: float


def FootPositions(plant, plant_context, robot) -> np.ndarray:
    """(4, 3) world positions of the foot frames FL, FR, RL, RR."""
    return np.array([
        plant.GetFrameByName(f"{leg}_foot", robot).CalcPoseInWorld(plant_context).translation()
        for leg in aliengo.LEG_NAMES])


def RunStanding(scenario, name: str = "", duration_s: float = 3.0, meshcat=None) -> StandingReport:
    from pydrake.systems.analysis import Simulator
    from quadstep.world import MakeStandingDiagram

    diagram, world = MakeStandingDiagram(scenario, meshcat=meshcat)
    plant, robot = world.plant, world.robot
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(context)
    feet_start = FootPositions(plant, plant_context, robot)
    if world.visualizer is not None:
        world.visualizer.StartRecording()
    simulator.Initialize()
    max_slide = 0.0
    wall_start = time.perf_counter()
    steps = max(1, int(round(duration_s / 0.05)))
    for k in range(1, steps + 1):
        simulator.AdvanceTo(k * duration_s / steps)
        feet = FootPositions(plant, plant_context, robot)
        max_slide = max(max_slide, float(np.max(np.linalg.norm((feet - feet_start)[:, :2], axis=1))))
    wall_s = time.perf_counter() - wall_start
    if world.visualizer is not None:
        world.visualizer.StopRecording()
        world.visualizer.PublishRecording()
    X_WB = plant.GetBodyByName("trunk", robot).EvalPoseInWorld(plant_context)
    ground_z = float(world.terrain.height_at(scenario.start.x, scenario.start.y))
    z_axis = X_WB.rotation().matrix()[:, 2]
    return StandingReport(
        scenario=name,
        duration_s=duration_s,
        trunk_height_m=float(X_WB.translation()[2] - ground_z),
        stand_height_m=aliengo.STAND_TRUNK_HEIGHT_M,
        tilt_deg=float(np.degrees(np.arccos(np.clip(z_axis[2], -1.0, 1.0)))),
        max_foot_slide_m=max_slide,
        realtime_factor=duration_s / wall_s)


def add_arguments(parser):
    add_scenario_arguments(parser)
    parser.add_argument("--duration", type=float, default=3.0, metavar="T",
                        help="simulated seconds (default: 3)")
    parser.add_argument("--html", default=None, metavar="OUT.html",
                        help="write a self-contained Meshcat replay")
    parser.add_argument("--json", default=None, metavar="OUT.json", help="write the report")


def run(args):
    if not args.duration > 0:
        raise UsageError(f"--duration must be positive, got {args.duration}")
    scenario = load_scenario_from_args(args)
    for flag, path in (("--html", args.html), ("--json", args.json)):
        if path is not None:
            check_output_file(path, flag)
    meshcat = None
    if args.html:
        from quadstep.cli_common import StartMeshcatFor
        meshcat = StartMeshcatFor(live=False)
    report = RunStanding(scenario, args.scenario, args.duration, meshcat)
    print(f"{args.scenario}: stood {report.duration_s:.1f} s: trunk {report.trunk_height_m:.3f} m "
          f"above the ground (stand height {report.stand_height_m:.3f} m), tilt "
          f"{report.tilt_deg:.2f} deg, feet slid at most {100 * report.max_foot_slide_m:.2f} cm, "
          f"real-time factor {report.realtime_factor:.1f}")
    outputs = [JsonOutput("--json", args.json, dc.asdict(report))] if args.json else []
    if args.html:
        outputs.append(Output("--html", args.html,
                              lambda path: write_text_atomic(path, meshcat.StaticHtml())))
    write_outputs(outputs)
    if args.html:
        print(f"wrote {args.html}")
    return 0
