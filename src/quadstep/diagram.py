"""MakeTraversalDiagram: the paper's receding-horizon loop as one Drake Diagram.

    station (quadstep.station: the robot, behind its ports)
      --high_level_state, touchdown_count--------------------> planner
      --trunk_pose, depth_image--> elevation map -> costmap ---> planner
    planner --velocity_command--> station

Everything the metrics need is flattened into one vector and sampled by a
VectorLogSink (evaluation/logging.py). The loop reads the robot only through the
station's ports; only the controller surrogate, inside the station, reads the plant.
"""

import dataclasses as dc
import typing

import numpy as np

from quadstep.scenario import Scenario

PLANNERS = ("astar", "blind")
MAP_SOURCES = ("truth", "camera")


@dc.dataclass
class Traversal:
    """The diagram and the systems that a run reads."""
    diagram: typing.Any
    station: typing.Any  # quadstep.station.RobotStation
    planner: typing.Any
    log_sink: typing.Any  # evaluation.logging.RunLogSinks
    models: typing.Any = None  # the MotionModelSet that the planner uses
    mapper: typing.Any = None
    costmap_builder: typing.Any = None

    @property
    def world(self):
        """The station's World (plant, scene graph, robot, terrain, visualizer)."""
        return self.station.world

    @property
    def camera(self):
        """The station's RgbdSensor, or None."""
        return self.station.camera


def _plan_stats(plan):
    """(replans, planning_time_ms, first_step_cost, status code, expansions) of the planner's
    output."""
    if plan is None:
        return (0.0, 0.0, 0.0, 0.0, 0.0)
    return (float(getattr(plan, "replan_index", 0)), float(plan.planning_time_ms),
            float(plan.first_step_cost), float(getattr(plan, "status_code", 0)),
            float(getattr(plan, "expansions", 0)))


def MakeTraversalDiagram(scenario: Scenario, *, planner: str = "astar",
                         horizon: typing.Optional[int] = None, map_source: str = "truth",
                         models=None, blind_speed: float = 0.5, seed: int = 0,
                         meshcat=None) -> Traversal:
    """Builds the closed loop of a scenario: station + perception + planner + log.

    Args:
        scenario: terrain, start, goal and every subsystem's configuration.
        planner: "astar" (the paper's planner) or "blind" (constant forward command).
        horizon: the planner's horizon in footsteps (default: scenario.planner.horizon).
        map_source: "truth" (the exact terrain heights) or "camera" (the depth camera's
            elevation map).
        models: a MotionModelSet or a model-set folder (default:
            quadstep.motion_models.default_model_set_dir(), the surrogate's).
        blind_speed: the blind baseline's forward command (m/s).
        seed: the run's seed (measurement and depth noise).
        meshcat: a Meshcat to visualise in, or None.
    """
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from quadstep.interfaces import HighLevelState
    from quadstep.station import MakeRobotStation

    if planner not in PLANNERS:
        raise ValueError(f"planner must be one of {PLANNERS}, got {planner!r}")
    if map_source not in MAP_SOURCES:
        raise ValueError(f"map_source must be one of {MAP_SOURCES}, got {map_source!r}")
    builder = DiagramBuilder()
    station = MakeRobotStation(scenario, camera=(planner == "astar" and map_source == "camera"),
                               seed=seed, meshcat=meshcat)
    robot = builder.AddSystem(station.diagram)
    goal = builder.AddNamedSystem(
        "goal", ConstantVectorSource(np.array([scenario.goal.x, scenario.goal.y])))

    traversal = Traversal(diagram=None, station=station, planner=None, log_sink=None)
    if planner == "blind":
        from quadstep.planning.blind import BlindPlannerSystem
        system = builder.AddNamedSystem("planner", BlindPlannerSystem(
            blind_speed, scenario.goal_tolerance, state_type=HighLevelState()))
    else:
        system = _add_perceptive_planner(
            builder, traversal, scenario, robot, horizon, map_source, models, seed)
    builder.Connect(robot.GetOutputPort("high_level_state"),
                    system.GetInputPort("high_level_state"))
    # Both planners decide at full-stance touchdowns (when the count rises).
    builder.Connect(robot.GetOutputPort("touchdown_count"), system.GetInputPort("touchdown_count"))
    builder.Connect(goal.get_output_port(), system.GetInputPort("goal"))
    builder.Connect(system.GetOutputPort("velocity_command"), robot.GetInputPort("velocity_command"))
    traversal.planner = system

    plan_port = system.GetOutputPort("plan") if planner == "astar" else None
    traversal.log_sink = AddRunLog(builder, robot, system.GetOutputPort("velocity_command"),
                                   scenario, plan_port=plan_port)
    traversal.diagram = builder.Build()
    traversal.diagram.set_name("traversal")
    return traversal


def _add_perceptive_planner(builder, traversal, scenario, station, horizon,
                            map_source, models, seed):
    """Adds the map, the costmap builder and the A* planner; returns the planner."""
    from quadstep.motion_models import MotionModelSet, default_model_set_dir
    from quadstep.perception.systems import AddMapping
    from quadstep.planning.system import PlannerSystem

    if models is None or isinstance(models, str):
        models = MotionModelSet.load(models or default_model_set_dir(),
                                     scenario.planner.model_variant)
    planner_config = dc.replace(scenario.planner)
    if horizon is not None:
        planner_config.horizon = int(horizon)
    depth_image = station.GetOutputPort("depth_image") if map_source == "camera" else None
    perception = AddMapping(builder, scenario, traversal.world.terrain,
                            station.GetOutputPort("trunk_pose"), depth_image,
                            source=map_source, seed=seed)
    system = builder.AddNamedSystem("planner", PlannerSystem(
        models, planner_config, goal_tolerance_m=scenario.goal_tolerance,
        d_max_m=scenario.costmap.d_max))
    builder.Connect(perception["costmap"].GetOutputPort("foot_costmap"),
                    system.GetInputPort("foot_costmap"))
    traversal.models = models
    traversal.mapper = perception["mapper"]
    traversal.costmap_builder = perception["costmap"]
    return system


def AddRunLog(builder, station, command_port, scenario: Scenario, plan_port=None):
    """Logs what a run's metrics need (evaluation/logging.py) at the sensing period.

    The run log's sink samples the station's touchdown_count and full_stance, the command
    and the planner's statistics; the robot's states come from the station's own log
    (station.py's "robot_state_log"), sampled at the same instants. Nothing in either is
    Python per sample.

    Args:
        builder: the DiagramBuilder.
        station: the station's Diagram (its touchdown_count and full_stance ports, and its
            "robot_state_log" and "high_level_state" systems).
        command_port: the output port of the velocity command sent to the robot.
        scenario: its sensing period is the log's period.
        plan_port: the planner's "plan" output, or None.
    Returns:
        The RunLogSinks (logging.RunLog.from_sink reads the run's log from them).
    """
    from pydrake.systems.primitives import ConstantVectorSource, Multiplexer, VectorLogSink

    from quadstep.evaluation.logging import PLAN_FIELDS, PlanStatistics, RunLogSinks

    if plan_port is not None:
        statistics = builder.AddNamedSystem("plan_statistics", PlanStatistics(
            plan_port.Allocate().get_value(), _plan_stats)).get_output_port()
        builder.Connect(plan_port, statistics.get_system().get_input_port())
    else:
        statistics = builder.AddNamedSystem("plan_statistics", ConstantVectorSource(
            np.array(_plan_stats(None), dtype=float))).get_output_port()
    # EVENT_FIELDS' order.
    sources = [station.GetOutputPort("touchdown_count"), station.GetOutputPort("full_stance"),
               command_port, statistics]
    mux = builder.AddNamedSystem("run_log", Multiplexer([port.size() for port in sources]))
    for k, port in enumerate(sources):
        builder.Connect(port, mux.get_input_port(k))
    sink = builder.AddNamedSystem(
        "log", VectorLogSink(mux.get_output_port().size(), scenario.sensing.sensing_period_s))
    builder.Connect(mux.get_output_port(), sink.get_input_port())
    assert len(PLAN_FIELDS) == statistics.size()
    return RunLogSinks(events=sink, robot_states=station.GetSubsystemByName("robot_state_log"),
                       high_level_state=station.GetSubsystemByName("high_level_state"))
