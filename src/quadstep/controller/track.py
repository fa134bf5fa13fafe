"""`quadstep track`: the blind controller alone, holding one command (or a schedule).

    quadstep track --vx 0.5 [--vy 0] [--yaw-rate 0] [--duration 20]
                   [--scenario-file F --scenario NAME] [--json OUT.json] [--log OUT.npz]

Default terrain: open ground (a flat floor with no edges). With --scenario-file or
--scenario the terrain (and start) of that scenario is used instead. The JSON keys follow
docs/cli.md; the mean and error are over the second half of the run, base frame.
"""

import dataclasses as dc
import math
import time
import typing

import numpy as np

from quadstep.files import JsonOutput, Output, check_output_file, write_atomically, write_outputs
from quadstep.errors import UsageError
from quadstep.interfaces import yaw_of_rotation

# The contract's fall: trunk lower than this above the terrain under it ...
FALL_HEIGHT_M = 0.15
# ... or roll or pitch beyond this.
FALL_TILT_RAD = math.radians(45.0)
LOG_PERIOD_S = 0.01


@dc.dataclass
class TrackingRun:
    """A tracking run's logs (LOG_PERIOD_S apart) and summary."""
    time_s: np.ndarray            # (n,)
    command: np.ndarray           # (n, 3) the command sent
    reference: np.ndarray         # (n, 3) after the response model
    velocity_B: np.ndarray        # (n, 3) measured vx, vy, yaw rate (base frame)
    p_WB: np.ndarray              # (n, 3)
    rpy: np.ndarray               # (n, 3) roll, pitch, yaw
    height_above_terrain_m: np.ndarray  # (n,)
    touchdown_count: np.ndarray   # (n,) the stance detector's count
    footsteps: np.ndarray         # (n,) the controller's completed swings
    gait_mode: np.ndarray         # (n,) 0 full stance, 1 swing
    fell: bool
    fall_time_s: typing.Optional[float]
    wall_time_s: float
    cpu_time_s: float
    error: str = ""


def _rpy(R):
    return np.array([math.atan2(R[2, 1], R[2, 2]), -math.asin(max(-1.0, min(1.0, R[2, 0]))),
                     float(yaw_of_rotation(R))])


def RunTracking(scenario, schedule, duration_s: float, seed: int = 0) -> TrackingRun:
    """Simulates the robot on `scenario`'s terrain under a piecewise-constant command.

    Args:
        scenario: a Scenario (its terrain, start, plant, controller and sensing sections).
        schedule: [(t_start_s, (vx, vy, yaw_rate)), ...] sorted by time, first at 0.
        duration_s: simulated time.
        seed: the run's seed.
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from quadstep.controller.robot import AddBlindRobot
    from quadstep.sensing.high_level_state import rotation_from_quaternion
    from quadstep.world import MakeWorld

    builder = DiagramBuilder()
    world = MakeWorld(builder, scenario)
    robot = AddBlindRobot(builder, world, scenario, seed=seed)
    times = [float(t) for t, _ in schedule] + [max(duration_s, schedule[-1][0]) + 1.0]
    values = np.array([list(v) for _, v in schedule] + [list(schedule[-1][1])], dtype=float).T
    command = builder.AddNamedSystem(
        "command_schedule", TrajectorySource(PiecewisePolynomial.ZeroOrderHold(times, values)))
    builder.Connect(command.get_output_port(), robot.velocity_command_input)
    logs = {
        "state": LogVectorOutput(world.plant.get_state_output_port(world.robot), builder,
                                 LOG_PERIOD_S),
        "reference": LogVectorOutput(robot.controller.GetOutputPort("reference_velocity"),
                                     builder, LOG_PERIOD_S),
        "command": LogVectorOutput(command.get_output_port(), builder, LOG_PERIOD_S),
        "count": LogVectorOutput(robot.stance_detector.GetOutputPort("touchdown_count"),
                                 builder, LOG_PERIOD_S),
        "gait": LogVectorOutput(robot.controller.GetOutputPort("gait_state"), builder,
                                LOG_PERIOD_S),
    }
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    error = ""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    try:
        simulator.AdvanceTo(duration_s)
    except RuntimeError as e:  # a solver failure after a fall: keep what was logged
        error = " ".join(str(e).split())[:200]
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    context = simulator.get_context()
    data = {k: log.FindLog(context) for k, log in logs.items()}
    t = data["state"].sample_times()
    x = data["state"].data()
    from quadstep.controller.trot import StateIndices
    i = StateIndices.from_plant(world.plant, world.robot)
    n = len(t)
    velocity_B = np.empty((n, 3))
    rpy = np.empty((n, 3))
    for k in range(n):
        R = rotation_from_quaternion(x[i.quaternion, k])
        v_B = R.T @ x[i.linear, k]
        w_B = R.T @ x[i.angular, k]
        velocity_B[k] = (v_B[0], v_B[1], w_B[2])
        rpy[k] = _rpy(R)
    p = x[i.position].T
    ground = world.terrain.height_at(p[:, 0], p[:, 1])
    ground = np.where(np.isfinite(ground), ground, 0.0)
    height = p[:, 2] - ground
    bad = (height < FALL_HEIGHT_M) | (np.abs(rpy[:, 0]) > FALL_TILT_RAD) | \
        (np.abs(rpy[:, 1]) > FALL_TILT_RAD) | ~np.all(np.isfinite(x), axis=0)
    fell = bool(np.any(bad)) or bool(error)
    fall_time = float(t[np.argmax(bad)]) if np.any(bad) else (float(t[-1]) if error else None)
    return TrackingRun(
        time_s=t, command=data["command"].data().T, reference=data["reference"].data().T,
        velocity_B=velocity_B, p_WB=p, rpy=np.unwrap(rpy, axis=0), height_above_terrain_m=height,
        touchdown_count=data["count"].data()[0], footsteps=data["gait"].data()[3],
        gait_mode=data["gait"].data()[0], fell=fell,
        fall_time_s=fall_time, wall_time_s=wall, cpu_time_s=cpu, error=error)


def Summarise(run: TrackingRun, command, duration_s: float) -> dict:
    """The contract's `track --json` document (plus a few extra keys)."""
    command = np.asarray(command, dtype=float)
    t = run.time_s
    half = t >= 0.5 * duration_s
    mean_velocity = run.velocity_B[half].mean(axis=0) if np.any(half) else np.full(3, np.nan)
    error = mean_velocity - command
    # Drift against the reference path (the integrated reference twist, in the start frame).
    yaw0 = run.rpy[0, 2]
    dt = np.diff(t, prepend=t[0])
    yaw_ref = yaw0 + np.cumsum(run.reference[:, 2] * dt)
    c, s = np.cos(yaw_ref), np.sin(yaw_ref)
    v_ref_W = np.stack([c * run.reference[:, 0] - s * run.reference[:, 1],
                        s * run.reference[:, 0] + c * run.reference[:, 1]], axis=1)
    p_ref = run.p_WB[0, :2] + np.cumsum(v_ref_W * dt[:, None], axis=0)
    offset = run.p_WB[-1, :2] - p_ref[-1]
    heading = yaw_ref[-1]
    lateral_drift = float(-math.sin(heading) * offset[0] + math.cos(heading) * offset[1])
    heading_drift = float(run.rpy[-1, 2] - yaw_ref[-1])
    sim_time = float(t[-1]) if len(t) else 0.0
    edges = edges_per_footstep(run)
    return {
        "command": [float(v) for v in command],
        "duration_s": float(duration_s),
        "fell": bool(run.fell),
        "mean_velocity": [float(v) for v in mean_velocity],
        "tracking_error": [float(v) for v in error],
        "touchdowns": int(run.footsteps[-1]) if len(t) else 0,
        "full_stance_events": int(run.touchdown_count[-1]) if len(t) else 0,
        "realtime_factor": sim_time / run.wall_time_s if run.wall_time_s > 0 else None,
        # Extras (not in the contract).
        "realtime_factor_cpu": sim_time / run.cpu_time_s if run.cpu_time_s > 0 else None,
        "fall_time_s": run.fall_time_s,
        "lateral_drift_m": lateral_drift,
        "heading_drift_rad": heading_drift,
        "full_stance_edges_per_footstep": {
            "footsteps": len(edges), "min": int(edges.min()) if len(edges) else None,
            "max": int(edges.max()) if len(edges) else None},
        "max_abs_roll_pitch_deg": float(np.degrees(np.max(np.abs(run.rpy[:, :2])))),
        "velocity_rms_error_second_half": [
            float(v) for v in np.sqrt(np.mean((run.velocity_B[half] - command) ** 2, axis=0))],
        "sim_time_s": sim_time,
        "wall_time_s": float(run.wall_time_s),
        "error": run.error,
    }


def edges_per_footstep(run: TrackingRun) -> np.ndarray:
    """Full-stance rising edges between consecutive lift-offs, per completed footstep.

    Each footstep's full stance lies between its diagonal's lift-off and the next one's, so
    exactly one edge in each such interval is "one per footstep, no chatter, none missed".
    """
    mode = run.gait_mode
    liftoffs = np.flatnonzero((mode[1:] == 1) & (mode[:-1] == 0)) + 1
    counts = run.touchdown_count
    return np.array([counts[b] - counts[a] for a, b in zip(liftoffs[:-1], liftoffs[1:])],
                    dtype=int)


def add_arguments(parser):
    parser.add_argument("--vx", type=float, required=True, help="forward speed (m/s)")
    parser.add_argument("--vy", type=float, default=0.0, help="lateral speed (m/s) (default: 0)")
    parser.add_argument("--yaw-rate", type=float, default=0.0,
                        help="yaw rate (rad/s) (default: 0)")
    parser.add_argument("--duration", type=float, default=20.0,
                        help="simulated seconds (default: 20)")
    parser.add_argument("--scenario-file", default=None, metavar="F",
                        help="take the terrain and start from this scenario file (default: "
                             "the packaged scenarios/paper.yaml when --scenario is given)")
    parser.add_argument("--scenario", default=None, metavar="NAME",
                        help="take the terrain and start from this scenario (default: "
                             "none, open ground; scenario_1 when only --scenario-file is given)")
    parser.add_argument("--seed", type=int, default=0, help="the run's seed (default: 0)")
    parser.add_argument("--time-step", type=float, default=None, metavar="DT",
                        help="plant time step (s) (default: the scenario's plant.time_step)")
    parser.add_argument("--json", default=None, metavar="OUT.json",
                        help="write the summary (default: none)")
    parser.add_argument("--log", default=None, metavar="OUT.npz",
                        help="write the time series (time, command, reference, velocity, ...) "
                             "(default: none)")


def LoadTrackScenario(scenario_file, scenario_name):
    from quadstep.scenario import LoadScenario, OpenGroundScenario
    if scenario_file is None and scenario_name is None:
        return OpenGroundScenario()
    return LoadScenario(scenario_file, scenario_name or "scenario_1")


def run(args) -> int:
    if args.seed < 0:
        raise UsageError(f"--seed must be non-negative, got {args.seed}")
    for name in ("vx", "vy", "yaw_rate", "duration"):
        if not math.isfinite(getattr(args, name)):
            raise UsageError(f"--{name.replace('_', '-')} must be a finite number")
    if args.duration <= 0:
        raise UsageError(f"--duration must be positive, got {args.duration}")
    for flag, path in (("--json", args.json), ("--log", args.log)):
        if path is not None:
            check_output_file(path, flag)
    scenario = LoadTrackScenario(args.scenario_file, args.scenario)  # validated as it loads
    if args.time_step is not None:
        if not (math.isfinite(args.time_step) and 0 < args.time_step <= 0.01):
            raise UsageError(f"--time-step must be in (0, 0.01] s, got {args.time_step}")
        scenario.plant.time_step = args.time_step
    command = (args.vx, args.vy, args.yaw_rate)
    tracking = RunTracking(scenario, [(0.0, command)], args.duration, seed=args.seed)
    summary = Summarise(tracking, command, args.duration)
    e = summary["tracking_error"]
    print(f"track {command}: fell={summary['fell']} mean velocity "
          f"{np.round(summary['mean_velocity'], 3).tolist()} error {np.round(e, 3).tolist()} "
          f"lateral drift {summary['lateral_drift_m']:.3f} m heading drift "
          f"{math.degrees(summary['heading_drift_rad']):.2f} deg touchdowns "
          f"{summary['touchdowns']} full-stance events {summary['full_stance_events']} "
          f"realtime factor {summary['realtime_factor']:.2f}")
    outputs = [JsonOutput("--json", args.json, summary)] if args.json else []
    if args.log:
        def save(tmp):
            with open(tmp, "wb") as f:
                np.savez(f, time_s=tracking.time_s, command=tracking.command,
                         reference=tracking.reference, velocity_B=tracking.velocity_B,
                         p_WB=tracking.p_WB, rpy=tracking.rpy,
                         touchdown_count=tracking.touchdown_count, footsteps=tracking.footsteps)
        outputs.append(Output("--log", args.log, lambda path: write_atomically(path, save)))
    write_outputs(outputs)
    return 1 if summary["fell"] else 0
