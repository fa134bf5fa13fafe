"""Typed scenario dataclasses and their loading: the only configuration of quadstep.

A scenario file is a YAML mapping from scenario name to `Scenario`
(format: docs/scenario-format.md). It is loaded strictly with
pydrake's `yaml_load_typed`: an unknown or misspelled field is an error that
names the file, the scenario and the field. All defaults live here, so
`flat: {}` is a complete scenario.

Every length is in metres, every angle in radians, every time in seconds.
"""

import dataclasses as dc
import math
import os
import re
import typing

from quadstep import resource_path
from quadstep.errors import UsageError
# The rules (and the names they allow) live in validation.py, which imports nothing of ours.
from quadstep.validation import (STEP_UP_MARGIN_FEET, VARIANTS, RawTypeProblems,  # noqa: F401
                                 ScenarioProblems)


@dc.dataclass
class Pose2:
    """A planar pose in the world frame."""
    # Position along world x (m).
    x: float = 0.0
    # Position along world y (m).
    y: float = 0.0
    # Heading about world z, counter-clockwise from +x (rad).
    yaw: float = 0.0


@dc.dataclass
class Point2:
    """A planar point in the world frame."""
    # Position along world x (m).
    x: float = 3.0
    # Position along world y (m).
    y: float = 0.0


@dc.dataclass
class Gap:
    """The walkway floor removed for x in [x, x + width] (and y in [y_min, y_max])."""
    # The gap's near edge along world x (m).
    x: float = 1.0
    # The gap's extent along world x (m).
    width: float = 0.1
    # Lower bound of the gap in world y (m); None: the walkway's right edge.
    y_min: typing.Optional[float] = None
    # Upper bound of the gap in world y (m); None: the walkway's left edge.
    y_max: typing.Optional[float] = None


@dc.dataclass
class Step:
    """A solid block standing on the floor, its top at the absolute height `height`."""
    # The block's near edge along world x (m).
    x: float = 1.0
    # The block's extent along world x (m).
    length: float = 0.3
    # Height of the block's top above the floor, z = 0 (m).
    height: float = 0.05
    # Lower bound of the block in world y (m); None: the walkway's right edge.
    y_min: typing.Optional[float] = None
    # Upper bound of the block in world y (m); None: the walkway's left edge.
    y_max: typing.Optional[float] = None


@dc.dataclass
class Box:
    """Any solid axis-aligned box, given by its centre and full size (x, y, z)."""
    # Centre of the box in the world frame (m).
    center: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Full size of the box along world x, y and z (m).
    size: typing.List[float] = dc.field(default_factory=lambda: [0.1, 0.1, 0.1])


Feature = typing.Union[Gap, Step, Box]


@dc.dataclass
class Terrain:
    """A walkway along +x with its floor's top at z = 0 and a pit floor at z = -0.30."""
    # Where the walkway starts along world x (m).
    x_min: float = -1.0
    # Walkway length along +x (m).
    length: float = 5.5
    # Walkway width: it spans y in [-width/2, +width/2] (m).
    width: float = 1.2
    # Gaps, steps and boxes, in any order.
    features: typing.List[Feature] = dc.field(default_factory=list)
    # A flat floor with no edges instead of the walkway (features still apply).
    open_ground: bool = False


@dc.dataclass
class PlantConfig:
    """The MultibodyPlant: discrete, point contact, SAP."""
    # Discrete time step of the plant (s).
    time_step: float = 0.002
    # Contact model: "point" or "hydroelastic_with_fallback".
    contact_model: str = "point"
    # Discrete contact solver: "sap", "lagged", "similar" or "tamsi" (deprecated).
    discrete_contact_approximation: str = "sap"
    # Coulomb friction coefficient of the terrain and the feet (-).
    friction: float = 0.8
    # Proportional gain of the joint actuators' PD (N m/rad).
    joint_kp: float = 180.0
    # Derivative gain of the joint actuators' PD (N m s/rad).
    joint_kd: float = 4.0


@dc.dataclass
class ControllerConfig:
    """The black-box trot controller surrogate (see controller/)."""
    # Trunk height above the ground while trotting (m).
    stand_height: float = 0.38
    # Period of the controller's update (s); the plant's PD actuators run every plant step.
    control_period_s: float = 0.005
    # Duration of one diagonal's swing (s).
    swing_duration_s: float = 0.28
    # Duration of the full-stance phase between two diagonal swings, all four feet down (s).
    full_stance_duration_s: float = 0.04
    # Longest that a swing not yet touched down keeps descending past its end (s).
    max_swing_extension_s: float = 0.10
    # Late-contact handling: a swing foot not down at its planned touchdown keeps reaching down
    # at this speed (m/s); 0.9 is the nominal swing's mean descent speed (its 10 cm clearance
    # over the last 40 % of a 0.28 s swing), so the foot does not slow down to search.
    late_descent_speed_mps: float = 0.9
    # Swing apex above the higher of lift-off and expected ground (m).
    swing_clearance_m: float = 0.10
    # The swing aims this far below the expected ground, so early or late touchdowns hold (m).
    swing_target_below_ground_m: float = 0.03
    # Raibert foothold feedback gain on the velocity error (s).
    raibert_gain_s: float = 0.10
    # How far ahead the footholds lead the hips by the reference velocity (s); None: half the
    # stance (the swing plus two full stances, halved: 0.18 s with the defaults).
    raibert_feedforward_s: typing.Optional[float] = None
    # Nominal footholds moved, in the trunk frame: [along x (all feet), front feet outward,
    # rear feet outward] (m); zeros: under the stand pose's feet.
    foothold_offset_m: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # The same offsets per m/s of the reference's forward speed |vx| (m per m/s = s).
    foothold_offset_per_speed_s: typing.List[float] = dc.field(
        default_factory=lambda: [0.0, 0.0, 0.0])
    # Nominal footholds moved apart along x: front feet forward, rear feet back, by this (m).
    stance_length_offset_m: float = 0.0
    # Normal force at or above which a swing foot counts as down after half its swing (N).
    touchdown_force_n: float = 10.0
    # Whether the command passes the response model (lag and acceleration limit, as sport mode).
    response_model: bool = True
    # Time constant of the response model's first-order lag on the command (s).
    response_time_constant_s: float = 0.1
    # Acceleration limit of the reference (vx m/s^2, vy m/s^2, yaw rad/s^2).
    response_acceleration_limit: typing.List[float] = dc.field(
        default_factory=lambda: [3.0, 1.5, 3.0])
    # Steady-state gain on the clamped command (vx, vy, yaw_rate) (-); 1 tracks the command.
    command_gain: typing.List[float] = dc.field(default_factory=lambda: [1.0, 1.0, 1.0])
    # Forward gain by speed: |vx| command points (m/s, increasing) of a piecewise-linear
    # factor on command_gain's vx (held beyond the ends), as the real robot's steady speed is
    # 0.84-0.96 of the command depending on speed (`quadstep calibrate`); empty: no factor.
    forward_gain_speeds_mps: typing.List[float] = dc.field(default_factory=list)
    # That factor at each of forward_gain_speeds_mps (-), as many values as speeds.
    forward_gain_values: typing.List[float] = dc.field(default_factory=list)
    # Lower end of the command range (vx m/s, vy m/s, yaw_rate rad/s); beyond it: clamped.
    command_lower: typing.List[float] = dc.field(default_factory=lambda: [-0.5, -0.3, -0.6])
    # Upper end of the command range (vx m/s, vy m/s, yaw_rate rad/s); beyond it: clamped.
    command_upper: typing.List[float] = dc.field(default_factory=lambda: [1.0, 0.3, 0.6])
    # Trunk horizontal position gain, on the integrated velocity reference (1/s^2).
    position_kp: float = 40.0
    # Fraction of the reference's acceleration fed forward to the trunk (-); 0: feedback only.
    acceleration_feedforward: float = 1.0
    # Trunk horizontal velocity gain (1/s).
    velocity_kd: float = 10.0
    # Anti-windup: how far the integrated position reference may lead the trunk (m).
    position_error_limit_m: float = 0.10
    # Trunk height gain (1/s^2).
    height_kp: float = 300.0
    # Trunk vertical velocity gain (1/s).
    height_kd: float = 30.0
    # Trunk orientation gain (1/s^2).
    orientation_kp: float = 300.0
    # Trunk angular velocity gain (1/s).
    orientation_kd: float = 30.0
    # Force distribution: weight of the moment rows against the force rows' 1 (-).
    rotational_weight: float = 20.0
    # Force distribution: Tikhonov regularisation of the foot forces (-).
    force_regularisation: float = 1e-4
    # Friction coefficient that the controller assumes: the cone of its stance forces (-).
    friction_coefficient: float = 0.6
    # Smallest normal force that a stance foot is asked for (N).
    min_normal_force_n: float = 25.0
    # Stance forces by least squares bounded by that normal force, as a QP force distribution
    # solves them, instead of solved and then clipped (which pushes the trunk up) (-).
    force_distribution_bounded: bool = True
    # Stance forces with the friction cone as a constraint of that solve too (an inscribed
    # pyramid, non-negative least squares; implies the normal-force bound), instead of
    # clipped into the cone afterwards, which loses the moment that large tangential forces
    # were to make (controller/stance.py) (-).
    force_distribution_friction_cone: bool = True


@dc.dataclass
class SensingConfig:
    """The robot's high-level state as its API reports it (see sensing/)."""
    # Standard deviation of additive noise on the CoM velocity (m/s); 0: off.
    velocity_noise_std: float = 0.0
    # Standard deviation of additive noise on the CoM position (m); 0: off.
    position_noise_std: float = 0.0
    # Stance detector: a foot lifts off at or below this normal force (N).
    liftoff_force_n: float = 5.0
    # Stance detector: a foot touches down at or above this normal force (N).
    touchdown_force_n: float = 10.0
    # Stance detector: the full-stance flag changes only after this long unchanged (s).
    stance_hold_s: float = 0.010
    # Period of the stance detector's and the high-level state's update (s).
    sensing_period_s: float = 0.005
    # Seed of the measurement noise; the run's seed is added to it.
    noise_seed: int = 0


@dc.dataclass
class CameraConfig:
    """The top-mounted depth camera, like a RealSense D435's depth stream (see perception/)."""
    # Image width (pixels).
    width: int = 424
    # Image height (pixels).
    height: int = 240
    # Vertical field of view (rad).
    fov_y: float = 1.01
    # Frame rate of the depth stream (Hz).
    rate_hz: float = 30.0
    # Downward pitch of the optical axis below the horizontal (rad).
    pitch: float = 0.70
    # Mount position in the trunk frame (m).
    mount_xyz: typing.List[float] = dc.field(default_factory=lambda: [0.30, 0.0, 0.10])
    # [near, far]: depths outside it are not reported (m).
    depth_range: typing.List[float] = dc.field(default_factory=lambda: [0.1, 4.0])
    # Depth noise standard deviation per squared depth (1/m: std = coefficient * depth^2); 0: off.
    depth_noise_coefficient: float = 0.0


@dc.dataclass
class ElevationMapConfig:
    """The 2.5D elevation grid that moves with the robot (see perception/)."""
    # Cell size (m).
    resolution: float = 0.02
    # Window size along world x (m).
    length_x: float = 3.0
    # Window size along world y (m).
    length_y: float = 2.0
    # How far ahead of the trunk, along its heading, the window's centre lies (m).
    forward_offset: float = 1.0
    # Cell centres lie at (k + lattice_offset) * resolution (cells).
    lattice_offset: float = 0.25
    # Height standard deviation of one depth point when the camera noise is off (m).
    point_noise_floor: float = 0.004
    # Standard deviations beyond which an observation is not fused: higher replaces, lower is ignored.
    mahalanobis_threshold: float = 3.0
    # Height differences below this are always fused: noise, not a change of the terrain (m).
    fuse_within: float = 0.02
    # Variance added to a cell each time a lower observation is ignored (m^2).
    multi_height_noise: float = 4.0e-4
    # Within one frame, points this far below the cell's highest point are dropped (m).
    top_surface_band: float = 0.03
    # Lower bound of a cell's variance (m^2).
    min_variance: float = 1.0e-6
    # Pixels kept per level-floor cell near the robot, by striding the image (-); 0: every pixel.
    points_per_cell: float = 3.0
    # The robot itself, dropped: trunk-frame box [x_min, x_max, y_min, y_max, z_min, z_max] (m).
    self_filter_box: typing.List[float] = dc.field(
        default_factory=lambda: [-0.60, 0.60, -0.30, 0.30, -0.60, 0.25])
    # Pixels that would land on an unknown cell, were it level floor, to count it looked at (-).
    view_min_points: float = 0.5
    # Radius of the known cells whose highest sets that level-floor test's height (m).
    view_reference_radius: float = 0.06
    # Whether that test needs a known cell within that radius (else it uses the map's median).
    view_needs_known_neighbour: bool = True
    # Floor height below the trunk assumed before any cell is known, and for the footprint (m).
    floor_below_trunk: float = 0.38
    # Never-seen cells in this trunk-frame [x_min, x_max, y_min, y_max] (m) are level floor; None: off.
    footprint_box: typing.Optional[typing.List[float]] = dc.field(
        default_factory=lambda: [-0.50, 0.55, -0.35, 0.35])
    # Variance of those assumed footprint cells, until observed (m^2).
    footprint_variance: float = 1.0e-3
    # Ground-truth map: a cell's height is the highest of n x n samples over it (samples per side).
    truth_subsamples: int = 4


@dc.dataclass
class CostmapConfig:
    """The foot costmap (see perception/); starting values from the original implementation."""
    # Height variation (max - min) in a cell's neighbourhood above which the cell is unsafe (m).
    gradient_threshold: float = 0.025
    # Distance to the nearest unsafe cell beyond which a foothold costs nothing (m).
    d_max: float = 0.12
    # Radius r of the (2 r + 1)^2 neighbourhood of the gradient test (cells).
    neighbourhood_radius_cells: int = 1
    # A cell this much lower than the highest cell within hole_radius is in a hole: unsafe (m).
    hole_depth: float = 0.15
    # Radius of the hole test (m).
    hole_radius: float = 0.20
    # Known cells among its 8 neighbours that fill an unknown cell with their mean (-); 9: off.
    fill_min_known_neighbours: int = 6


# VARIANTS (PlannerConfig.model_variant's values) and STEP_UP_MARGIN_FEET
# (FootholdRulesConfig.step_up_margin_feet's) are defined beside the rules that check them,
# in validation.py, and imported above.


@dc.dataclass
class FootholdRulesConfig:
    """The planner's optional foothold rules, beyond "known, safe and min_foot_clearance_m
    clear" (see planning/astar.py); every default switches its rule off."""
    # Largest level change of a swing foot from where it was (m); inf: no check.
    max_foot_height_change_m: float = math.inf
    # Extra clearance per m/s between a step's forward command and the CoM's forward speed (s).
    clearance_per_speed_change_s: float = 0.0
    # Level change of a swing foot above which it steps up (rising) or changes level (either way) (m).
    step_up_height_m: float = 0.03
    # Distance behind a stepping-up foothold, along the heading, that must be usable too (m); 0: off.
    step_up_margin_m: float = 0.0
    # Which footsteps the step-up margin applies to: "both" swing feet step up, or "any" does.
    step_up_margin_feet: str = "both"
    # Largest |forward command - CoM forward speed| where a swing foot changes level (m/s); inf: none.
    level_change_max_speed_change_mps: float = math.inf
    # k: a foothold must also be k times the model set's foothold error (foothold_error.json) clear (-); 0: off.
    error_margin_sigmas: float = 0.0


@dc.dataclass
class PlannerConfig:
    """The A* planner over velocity commands (see planning/)."""
    # Planning horizon (footsteps).
    horizon: int = 5
    # The motion-model variant the planner predicts with (one of VARIANTS). "hinged": the
    # paper's linear model plus a saturating response to the forward speed change (a lagged,
    # acceleration-limited black box); held out it predicts better (surrogate CDM 0.0041 m
    # against 0.0065), and in closed loop its footholds land nearer their prediction (tuning
    # seeds 0-59: median error 2.4 cm against 2.6, 12 % beyond 5 cm against 15 %), with the
    # same successes (98 and 99 of 120): analysis/README.md.
    model_variant: str = "hinged"
    # Smallest forward speed of the action set (m/s); below 0: backward commands near rest.
    # The defaults add to the paper's set (forward 0.0-1.0 m/s) the moves that undo: backward
    # -0.1 and -0.2 m/s and lateral +-0.1 m/s, both near rest only, so that a robot past or
    # beside the goal steps into it and one stopped before a dead end can back out of it
    # (chosen on the random-terrain benchmark's tuning seeds 0-29,
    # analysis/results/planner_defaults_late_contact.md).
    forward_speed_min_mps: float = -0.2
    # Largest forward speed of the action set (m/s).
    forward_speed_max_mps: float = 1.0
    # Step between the action set's forward speeds (m/s).
    forward_speed_step_mps: float = 0.1
    # Lateral speeds added to the action set as forward x ({0} + lateral) x ({0} + yaw) (m/s).
    lateral_speeds_mps: typing.List[float] = dc.field(default_factory=lambda: [-0.1, 0.1])
    # Largest forward speed (magnitude) that a lateral speed is combined with (m/s): lateral
    # steps are for stepping sideways into the goal, near rest.
    lateral_max_forward_speed_mps: float = 0.3
    # Yaw rates added to the action set, as for the lateral speeds (rad/s).
    yaw_rates_radps: typing.List[float] = dc.field(default_factory=list)
    # Whether predicted footsteps get the model set's learned terrain correction, if it has one.
    terrain_correction: bool = False
    # Apply the model set's learned attitude correction (attitude.json) to the first footstep:
    # the CoM and the feet bent by the trunk's roll and pitch at the touchdown.
    attitude_correction: bool = True
    # Apply the model set's learned start correction (start.json) to the footstep from the
    # run's first touchdown, which the models' data never hold (motion_models/start.py).
    start_correction: bool = True
    # Whether the command after a zero one is at most one action step in each component.
    limit_start_from_rest: bool = False
    # Largest CoM forward speed at which a backward command is a successor (m/s).
    reverse_max_speed_mps: float = 0.3
    # Duplicate detection: size of the CoM cells (m).
    com_resolution_m: float = 0.01
    # Duplicate detection: size of the yaw cells (rad); 0: yaw is not in the key.
    yaw_resolution_rad: float = 0.0
    # Least distance from a swing foothold (known and safe) to the nearest unsafe cell (m).
    min_foot_clearance_m: float = 0.05
    # The optional foothold rules.
    foothold_rules: FootholdRulesConfig = dc.field(default_factory=FootholdRulesConfig)
    # Cost g per footstep (-).
    step_cost: float = 1.0
    # Weight of the heuristic h = goal_weight_per_m * |CoM - goal| (1/m).
    goal_weight_per_m: float = 100.0
    # Cost g per swing foot of max(0, d_max - d), d its distance to an unsafe cell (1/m).
    foot_weight_per_m: float = 5.0
    # Cost g per footstep of its probability of an unsafe foothold: each swing foot's error,
    # with the model set's foothold error (foothold_error.json) there, reaching the nearest
    # unsafe cell, and its shortfall against the speed change (if the model has one)
    # reaching the first unsafe cell that way (-); 0: off. A model set without a foothold
    # error model has no risk to price: the term is then off. (Chosen on the random-terrain
    # benchmark's tuning seeds 0-29: analysis/results/planner_defaults_tilt.md.)
    unsafe_risk_weight: float = 50.0
    # Cost g per footstep of the falls per footstep that the model set's fall risk table
    # (fall_risk.json: by the deeper swing foot's step down and the CoM's speed, measured in
    # closed loop) gives it (-); 0: off; a model set without one: off. The same price as the
    # unsafe-foothold risk's: either ends the run.
    fall_risk_weight: float = 50.0
    # With yaw-rate actions, h adds this times |bearing to the goal - heading| (1/rad); 0: off.
    heading_weight_per_rad: float = 20.0
    # Distance before the goal over which that heading term fades in (m).
    heading_ramp_m: float = 0.5
    # Cost g per footstep whose command has a lateral or yaw-rate component (-); 0: off.
    steer_cost: float = 0.3
    # Cost g per footstep whose command differs from the one the previous plan had for it:
    # a replan keeps to the plan it is executing unless another is better by more, so a
    # run-up or an acceleration that the plan put off is carried out instead of being
    # replanned away (-); 0: off. Off: 2 gains on the tuning seeds but loses Table II runs
    # (analysis/README.md, "the dead ends traced again").
    plan_consistency_cost: float = 0.0
    # Wall-clock time after which the search returns the best plan found so far (s): a guard
    # behind expansion_budget, which binds first unless the machine is several times slower
    # than this project's. On a robot: the time its loop can give a replan.
    time_budget_s: float = 0.05
    # Expansions after which the search returns the best plan found so far; 0: none (the
    # time budget alone). A count does not depend on the machine or its load, so a run
    # gives the same record on any worker. 1000: about what the earlier 8 ms budget bought
    # at this project's machine's median cost per expansion during a sweep (8-11 us,
    # analysis/results/search_budgets_time.md); one run at a time, a call at the cap took
    # 10.7 ms (search_budgets_alone.md).
    expansion_budget: int = 1000
    # Goal reach across the heading, goal_tolerance along it (m); None: inf if forward-only, else 0.
    goal_lateral_tolerance_m: typing.Optional[float] = None
    # Period at which the planner system checks the touchdown count for a new touchdown (s).
    poll_period_s: float = 0.005
    # Progress check: when the CoM has come no_progress_distance_m nearer the goal than it
    # ever was for this long, the planner stops and reports "no_progress" (s); 0: off.
    no_progress_timeout_s: float = 10.0
    # The progress that resets that clock (m).
    no_progress_distance_m: float = 0.15
    # The escape from a dead end: when that clock has run this long, each replan is the
    # escape search, escape_horizon footsteps deep within escape_time_budget_s, in which a
    # node that steps in place no longer ends the search (the robot stopped before a gap it
    # cannot cross from rest sees a run-up: backing off, then crossing) (s); 0: off.
    escape_after_s: float = 3.0
    # The escape search's horizon (footsteps).
    escape_horizon: int = 12
    # The escape search's wall-clock guard (s), as time_budget_s's.
    escape_time_budget_s: float = 1.0
    # The escape search's expansion budget, as expansion_budget's (the robot steps in place
    # meanwhile); 0: none. 7000: what 0.1 s buys at the median cost per expansion under a
    # sweep's load (14 us, the same measurement).
    escape_expansion_budget: int = 7000
    # The escape search's plan_consistency_cost: while escaping, a replan keeps to the
    # escape plan it is executing (a run-up backs off before it crosses, and a replan from
    # scratch at each footstep can undo it) (-); 0: off.
    escape_consistency_cost: float = 0.0


@dc.dataclass
class Scenario:
    """One closed-loop task: terrain, start, goal and every subsystem's configuration."""
    # One line for people: what the scenario is.
    description: str = ""
    # Initial CoM position and heading in the world frame.
    start: Pose2 = dc.field(default_factory=Pose2)
    # CoM goal in the world frame.
    goal: Point2 = dc.field(default_factory=Point2)
    # Success radius around the goal (m).
    goal_tolerance: float = 0.05
    # Simulated time before the run fails (s).
    time_limit: float = 40.0
    # The walkway and its features.
    terrain: Terrain = dc.field(default_factory=Terrain)
    # The MultibodyPlant.
    plant: PlantConfig = dc.field(default_factory=PlantConfig)
    # The controller surrogate.
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    # The stance detector and the high-level state.
    sensing: SensingConfig = dc.field(default_factory=SensingConfig)
    # The depth camera.
    camera: CameraConfig = dc.field(default_factory=CameraConfig)
    # The elevation map.
    elevation_map: ElevationMapConfig = dc.field(default_factory=ElevationMapConfig)
    # The foot costmap.
    costmap: CostmapConfig = dc.field(default_factory=CostmapConfig)
    # The A* planner.
    planner: PlannerConfig = dc.field(default_factory=PlannerConfig)


def default_scenario_file() -> str:
    """The packaged scenarios/paper.yaml."""
    return resource_path("scenarios", "paper.yaml")


def _one_line(text: str) -> str:
    return re.sub(r"\s+", " ", str(text)).strip()


def _raw_document(filename: typing.Optional[str] = None, text: typing.Optional[str] = None,
                  label: str = "<string>") -> dict:
    """A scenario file's mapping from name to untyped scenario (yaml_load's dicts and lists)."""
    from pydrake.common.yaml import yaml_load
    try:
        document = yaml_load(filename=filename) if filename else yaml_load(data=text)
    except Exception as e:
        hint = ""
        if "'bool' object" in str(e):
            # A key such as off, on, yes or no, unquoted, is a YAML 1.1 boolean.
            hint = " (a scenario named off, on, yes or no must be quoted: \"off\":)"
        raise UsageError(f"{label}: not a readable YAML file: {_one_line(e)}{hint}") from None
    if not isinstance(document, dict):
        raise UsageError(f"{label}: expected a mapping from scenario name to scenario")
    return document


def _load_typed(label: str, name: str, document: dict, **source) -> Scenario:
    """Scenario `name` of a raw `document` typed (yaml_load_typed on `source`) and validated:
    its kinds first (validation.RawTypeProblems, naming the field), then its values."""
    from pydrake.common.yaml import yaml_load_typed
    raw = document[name]
    if raw is not None and not isinstance(raw, dict):
        raise UsageError(f"{label}: scenario '{name}' must be a mapping of fields, got {raw!r}")
    problem = RawTypeProblems(raw or {}, Scenario)
    if problem:
        raise UsageError(f"{label}: scenario '{name}': {problem}")
    try:
        scenario = yaml_load_typed(schema=Scenario, child_name=name, defaults=Scenario(),
                                   allow_yaml_with_no_schema=False, **source)
    except Exception as e:
        raise UsageError(f"{label}: scenario '{name}': {_describe_yaml_error(e)}") from None
    problems = ValidateScenario(scenario)
    if problems:
        raise UsageError(f"{label}: scenario '{name}': {problems[0]}")
    return scenario


def LoadScenario(filename: typing.Optional[str] = None, name: str = "scenario_1") -> Scenario:
    """Loads and validates scenario `name` from `filename` (default: scenarios/paper.yaml).

    Raises:
        UsageError: a missing file or scenario, an unknown field, a value of the wrong
            type or out of range; the message names the file, the scenario and the field.
    """
    filename = filename or default_scenario_file()
    if not os.path.isfile(filename):
        raise UsageError(f"{filename}: scenario file not found")
    document = _raw_document(filename=filename, label=filename)
    if name not in document:
        raise UsageError(f"{filename}: no scenario '{name}' (the file has: "
                         f"{', '.join(map(str, document))})")
    return _load_typed(filename, name, document, filename=filename)


def LoadScenarioFromString(text: str, name: str) -> Scenario:
    """Like LoadScenario, from YAML text (for tests and inline scenarios)."""
    document = _raw_document(text=text)
    if name not in document:
        raise UsageError(f"<string>: no scenario '{name}' (the text has: "
                         f"{', '.join(map(str, document))})")
    return _load_typed("<string>", name, document, data=text)


def _describe_yaml_error(e: Exception) -> str:
    text = _one_line(e)
    # Drake says e.g.: "YAML node of type Mapping (with size 3 and keys {a, b, c}) key 'wdith'
    # did not match any visited value entry for <root> while accepting YAML node ...".
    match = re.search(r"key '([^']+)' did not match any visited value entry for ([^ ]+)", text)
    if match:
        where = match.group(2)
        where = "" if where in ("<root>", "root") else f" in {where}"
        return f"unknown field '{match.group(1)}'{where}"
    return text


def ValidateScenario(scenario: Scenario) -> typing.List[str]:
    """Every problem with a scenario's values, each naming its field by its path; empty when
    valid. The rules are tables in quadstep/validation.py (docs/scenario-format.md)."""
    return ScenarioProblems(scenario)


def OpenGroundScenario(base: typing.Optional[Scenario] = None) -> Scenario:
    """A copy of `base` (default: the defaults) on open ground with no features."""
    scenario = dc.replace(base) if base is not None else Scenario()
    scenario.terrain = Terrain(open_ground=True)
    scenario.description = "open ground"
    return scenario


def DumpScenario(scenario: Scenario, name: str, comment: str = "") -> str:
    """A scenario file's text holding `scenario` as `name`; LoadScenario reads it back equal.

    Only the fields that differ from the defaults are written, and every feature carries
    its tag (`!Gap`, `!Step`, `!Box`). `comment` (any lines) heads the file as # lines.
    """
    from pydrake.common.yaml import yaml_dump, yaml_dump_typed, yaml_load
    text = yaml_dump_typed(scenario, schema=Scenario, defaults=Scenario())
    tree = yaml_load(data=text, private=True) or {}
    features = tree.get("terrain", {}).get("features", [])
    for item, feature in zip(features, scenario.terrain.features):
        # yaml_dump_typed leaves out the tag of the union's first member; a reader wants it.
        item["_tag"] = f"!{type(feature).__name__}"
    header = "".join(f"# {line}".rstrip() + "\n" for line in comment.splitlines())
    return header + yaml_dump({name: tree})
