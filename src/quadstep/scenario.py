"""Typed scenario dataclasses and their loading: the only configuration of quadstep.

A scenario file is a YAML mapping from scenario name to `Scenario`
(contract: ../shared/contracts.md, section 1). It is loaded strictly with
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


@dc.dataclass
class Pose2:
    """A planar pose in the world frame."""
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dc.dataclass
class Point2:
    """A planar point in the world frame."""
    x: float = 3.0
    y: float = 0.0


@dc.dataclass
class Gap:
    """The walkway floor removed for x in [x, x + width] (and y in [y_min, y_max])."""
    x: float = 1.0
    width: float = 0.1
    # Lateral extent; None means the walkway's edge. Only one set: an asymmetric gap.
    y_min: typing.Optional[float] = None
    y_max: typing.Optional[float] = None


@dc.dataclass
class Step:
    """A solid block standing on the floor, its top at the absolute height `height`."""
    x: float = 1.0
    length: float = 0.3
    height: float = 0.05
    y_min: typing.Optional[float] = None
    y_max: typing.Optional[float] = None


@dc.dataclass
class Box:
    """Any solid axis-aligned box, given by its centre and full size (x, y, z)."""
    center: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    size: typing.List[float] = dc.field(default_factory=lambda: [0.1, 0.1, 0.1])


Feature = typing.Union[Gap, Step, Box]


@dc.dataclass
class Terrain:
    """A walkway along +x with its floor's top at z = 0 and a pit floor at z = -0.30."""
    # The walkway starts here along +x.
    x_min: float = -1.0
    # Walkway length along +x.
    length: float = 5.5
    # The walkway spans y in [-width/2, +width/2].
    width: float = 1.2
    # Gaps, steps and boxes, in any order.
    features: typing.List[Feature] = dc.field(default_factory=list)
    # Open ground instead of a walkway: a flat floor with no edges (features still apply).
    open_ground: bool = False


@dc.dataclass
class PlantConfig:
    """The MultibodyPlant: discrete, point contact, SAP."""
    # Discrete time step of the plant. 2 ms tracks as well as 1 ms (analysis/results/
    # tracking_dt2ms.md against tracking.md) at about 1.4 times the speed.
    time_step: float = 0.002
    # "point" or "hydroelastic_with_fallback".
    contact_model: str = "point"
    # "sap", "lagged", "similar" or "tamsi" (deprecated).
    discrete_contact_approximation: str = "sap"
    # Coulomb friction of the terrain and the feet (Gazebo uses 0.6 for Aliengo's feet).
    friction: float = 0.8
    # Joint PD gains of the plant's actuators (stand and swing tracking).
    joint_kp: float = 180.0
    joint_kd: float = 4.0


@dc.dataclass
class ControllerConfig:
    """The black-box trot controller surrogate (see controller/)."""
    # Trunk height above the ground while trotting.
    stand_height: float = 0.38
    # Period of the controller's update (s); the plant's PD actuators run every plant step.
    control_period_s: float = 0.005
    # Gait: duration of one diagonal's swing (s).
    swing_duration_s: float = 0.28
    # Gait: the full-stance phase between two diagonal swings (s), all four feet down.
    full_stance_duration_s: float = 0.04
    # A swing that has not touched down by its end keeps descending for at most this long (s).
    max_swing_extension_s: float = 0.10
    # Swing apex above the higher of lift-off and expected ground (m): the paper's Aliengo
    # collected its data with a 10 cm step height (0.08 until the models of 2026-12-12).
    swing_clearance_m: float = 0.10
    # The swing aims this far below the expected ground, so early or late touchdowns hold (m).
    swing_target_below_ground_m: float = 0.03
    # Raibert foothold feedback gain on the velocity error (s).
    raibert_gain_s: float = 0.10
    # A swing foot counts as down at or above this normal force (N) (after half its swing).
    touchdown_force_n: float = 10.0
    # Response model (like Aliengo's sport mode): first-order lag plus acceleration limit.
    response_model: bool = True
    # Time constant of the first-order lag on the command (s). 0.1 s and 3 m/s^2 are the fit to
    # the real Aliengo's forward steps (analysis/results/response_model_real.md).
    response_time_constant_s: float = 0.1
    # Acceleration limit of the reference (vx m/s^2, vy m/s^2, yaw rad/s^2); vy and yaw: ours.
    response_acceleration_limit: typing.List[float] = dc.field(
        default_factory=lambda: [3.0, 1.5, 3.0])
    # Steady-state gain on the command (vx, vy, yaw_rate), applied after clamping: 1 tracks the
    # command; about 0.95 on vx reproduces the real robot's steady-state under-tracking.
    command_gain: typing.List[float] = dc.field(default_factory=lambda: [1.0, 1.0, 1.0])
    # Command range (vx, vy, yaw_rate); commands outside are clamped (and flagged).
    command_lower: typing.List[float] = dc.field(default_factory=lambda: [-0.5, -0.3, -0.6])
    command_upper: typing.List[float] = dc.field(default_factory=lambda: [1.0, 0.3, 0.6])
    # Trunk PD (accelerations per unit error): horizontal position (integral on velocity).
    position_kp: float = 40.0
    # Fraction of the reference's acceleration fed forward to the trunk (0: feedback only).
    acceleration_feedforward: float = 1.0
    velocity_kd: float = 10.0
    # Anti-windup: the integrated position reference stays within this of the trunk (m).
    position_error_limit_m: float = 0.10
    height_kp: float = 300.0
    height_kd: float = 30.0
    orientation_kp: float = 300.0
    orientation_kd: float = 30.0
    # Force distribution: weight of the rotational rows relative to the linear ones.
    rotational_weight: float = 20.0
    # Force distribution: Tikhonov regularisation of the foot forces.
    force_regularisation: float = 1e-4
    # Friction coefficient that the controller assumes (the force cone it clips to).
    friction_coefficient: float = 0.6
    # Smallest normal force that a stance foot is asked for (N).
    min_normal_force_n: float = 25.0


@dc.dataclass
class SensingConfig:
    """The robot's high-level state as its API reports it (see sensing/)."""
    # Standard deviation of additive noise on the CoM velocity (m/s); 0 switches it off.
    velocity_noise_std: float = 0.0
    # Standard deviation of additive noise on the CoM position (m); 0 switches it off.
    position_noise_std: float = 0.0
    # Stance detector: a foot lifts off at or below this normal force (N) ...
    liftoff_force_n: float = 5.0
    # ... and touches down at or above this one (N) (the paper authors' thresholds).
    touchdown_force_n: float = 10.0
    # Stance detector: the full-stance flag changes only after this long unchanged (s).
    stance_hold_s: float = 0.010
    # Period of the stance detector's and the high-level state's update (s).
    sensing_period_s: float = 0.005
    # Seed of the measurement noise (the run's seed is added to it).
    noise_seed: int = 0


@dc.dataclass
class CameraConfig:
    """The top-mounted depth camera, like a RealSense D435's depth stream (see perception/)."""
    # Image size: the D435's 424 x 240 depth mode (87 x 58 degree field of view).
    width: int = 424
    height: int = 240
    # Vertical field of view (D435 depth: about 58 degrees).
    fov_y: float = 1.01
    # Frame rate of the depth stream.
    rate_hz: float = 30.0
    # Downward pitch of the optical axis below the horizontal: sees the floor about
    # 0.3 m to 2.5 m ahead of the trunk from the stand height.
    pitch: float = 0.70
    # Mount position in the trunk frame.
    mount_xyz: typing.List[float] = dc.field(default_factory=lambda: [0.30, 0.0, 0.10])
    # Depths outside [near, far] (m) are not reported.
    depth_range: typing.List[float] = dc.field(default_factory=lambda: [0.1, 4.0])
    # Depth noise standard deviation = depth_noise_coefficient * depth^2 (m); 0: off.
    # (A D435 at 2 m is about 0.002 * 2^2 = 8 mm.)
    depth_noise_coefficient: float = 0.0


@dc.dataclass
class ElevationMapConfig:
    """The 2.5D elevation grid that moves with the robot (see perception/)."""
    resolution: float = 0.02
    # Window size along world x and y, centred forward_offset ahead of the robot.
    length_x: float = 3.0
    length_y: float = 2.0
    # How far ahead of the trunk (along its heading) the window's centre lies (m).
    forward_offset: float = 1.0
    # Cell centres lie at (k + lattice_offset) * resolution. A quarter cell keeps edges
    # given in whole centimetres off the cell borders, where an edge would belong to
    # either cell depending on rounding.
    lattice_offset: float = 0.25
    # Height standard deviation of one depth point when the camera noise is off (m).
    point_noise_floor: float = 0.004
    # A cell's estimate and a new observation further apart than this many standard
    # deviations are not fused: a higher one replaces it, a lower one is ignored.
    mahalanobis_threshold: float = 3.0
    # ... but differences smaller than this (m) are always fused: depth noise, not a
    # change of the terrain.
    fuse_within: float = 0.02
    # Variance added to a cell each time a lower observation is ignored (m^2), so that
    # stale or spurious heights eventually give way (Fankhauser's multi-height noise).
    multi_height_noise: float = 4.0e-4
    # Within one frame, points this far below the cell's highest point are dropped (m):
    # walls and what is seen past an edge are not the cell's top surface.
    top_surface_band: float = 0.03
    # Lower bound of a cell's variance (m^2).
    min_variance: float = 1.0e-6
    # Near the robot a cell catches dozens of pixels: use only every s-th pixel there so
    # that about this many points fall in a level floor's cell (0: every pixel).
    points_per_cell: float = 3.0
    # Depth points inside this box in the trunk frame are the robot itself and dropped:
    # [x_min, x_max, y_min, y_max, z_min, z_max] (m).
    # It reaches 0.60 m fore and aft: a swing foot reaches 0.50 m ahead of the trunk at
    # 1 m/s, and a foot that the map took for terrain is a 5 cm bump that makes the cells
    # around it unsafe, so that the planner cannot step near its own feet (in closed loop
    # with 0.40 the robot stopped before scenario_3's first gap, and fell on scenario_2).
    self_filter_box: typing.List[float] = dc.field(
        default_factory=lambda: [-0.60, 0.60, -0.30, 0.30, -0.60, 0.25])
    # An unknown cell on which at least this many pixels would land were it level floor
    # counts as looked at: no ground there (a hole, or hidden behind an edge), so its
    # neighbours are at an edge. Unknown cells never looked at are merely unexplored.
    view_min_points: float = 0.5
    # ... judged at the height of the highest known cell within this radius (m).
    view_reference_radius: float = 0.06
    # ... and only for cells with a known cell within that radius (else the map's median).
    view_needs_known_neighbour: bool = True
    # Floor height below the trunk assumed for that test before any cell is known, and
    # for the footprint below (m).
    floor_below_trunk: float = 0.38
    # The robot stands on ground the camera cannot see: unknown cells inside this box
    # (trunk frame, [x_min, x_max, y_min, y_max], m) that were never in view are assumed
    # level at floor_below_trunk under the trunk, with this variance (m^2); the first
    # observation replaces them. None switches this off.
    footprint_box: typing.Optional[typing.List[float]] = dc.field(
        default_factory=lambda: [-0.50, 0.55, -0.35, 0.35])
    footprint_variance: float = 1.0e-3
    # Ground-truth map: the height of a cell is the highest of n x n samples over it.
    truth_subsamples: int = 4


@dc.dataclass
class CostmapConfig:
    """The foot costmap (see perception/); starting values from the original implementation."""
    # Height variation (max - min) within a cell's neighbourhood above which the cell is
    # unsafe (m). The original used 0.05 on a Prewitt gradient; 0.025 stays below the
    # contract's ground-truth edge jump of 0.03 m.
    gradient_threshold: float = 0.025
    # Distance beyond which a foothold costs nothing (m).
    d_max: float = 0.12
    # The neighbourhood is a square of (2 r + 1)^2 cells; 1: 3 x 3 as in the original.
    neighbourhood_radius_cells: int = 1
    # A cell this much lower than the highest cell within hole_radius is in a hole (a
    # gap's pit floor) and unsafe (m).
    hole_depth: float = 0.15
    hole_radius: float = 0.20
    # An unknown cell with at least this many known cells among its 8 neighbours is
    # filled with their mean (a sampling hole, not an occlusion); 9 switches filling off.
    fill_min_known_neighbours: int = 6


# The motion-model variants of the paper's Table I that PlannerConfig.model_variant names
# (motion_models/features.py builds each one's inputs; the fitter writes every one).
VARIANTS = ("full", "no_history", "no_feet", "poly2", "bayes")

# PlannerConfig.step_up_margin_feet's values.
STEP_UP_MARGIN_FEET = ("both", "any")


@dc.dataclass
class PlannerConfig:
    """The A* planner over velocity commands (see planning/)."""
    # Planning horizon in footsteps.
    horizon: int = 5
    # The motion-model variant the planner predicts with (motion_models.features.VARIANTS):
    # "full" is the paper's linear regression; "poly2" adds second-order terms.
    model_variant: str = "full"
    # Forward speeds of the action set: min..max in steps of step (the paper: 0.0..1.0 by 0.1).
    forward_speed_min_mps: float = 0.0
    forward_speed_max_mps: float = 1.0
    forward_speed_step_mps: float = 0.1
    # Extra lateral speeds (m/s) and yaw rates (rad/s); the action set is
    # forward x ({0} + lateral) x ({0} + yaw). Both empty: the paper's forward-only set.
    lateral_speeds_mps: typing.List[float] = dc.field(default_factory=list)
    yaw_rates_radps: typing.List[float] = dc.field(default_factory=list)
    # Apply the model set's learned terrain correction (motion_models/terrain.py:
    # terrain.json beside cdm/fdm/cvm.json) to every predicted footstep, from the level
    # changes that the elevation map shows under the predicted footholds (no effect when the
    # model set has none). Off by default: it halves the held-out foothold error of feet that
    # step up, but closed loop on scenario_1..3 (9 seeds, N = 5) it gave 15 + 22 of 27
    # successes (truth + camera) against 26 + 22 without (analysis/results/terrain_correction.md).
    terrain_correction: bool = False
    # The original implementation's rule: from a zero command the next one is at most one
    # action step in each component (0.1 m/s forward).
    limit_start_from_rest: bool = False
    # A backward command (forward_speed_min_mps < 0) is a successor only while the CoM's
    # forward speed is at most this (m/s): the models learned no backward walking, and their
    # extrapolation from speed is far off.
    reverse_max_speed_mps: float = 0.3
    # Duplicate detection: CoM cell size, and yaw cell size (0: yaw not in the key, the paper).
    com_resolution_m: float = 0.01
    yaw_resolution_rad: float = 0.0
    # A swing foothold must be known, safe, at least this far from an unsafe cell ...
    # 0.05 m, not the paper's 0.025: on the 0.02 m grid distances come in steps of a cell,
    # so 0.025 admits a foot 0.04 m from an unsafe cell, about 0.05 m from the true edge,
    # and the models' foothold error at speed changes and steps is often more than the
    # 0.03 m left before the contract's 0.02 m band. Closed loop, 9 seeds x scenario_1..3
    # at N = 5: 22 + 20 of 27 successes (truth + camera map) at 0.025, 26 + 22 at 0.05,
    # 22 + 19 at 0.07 (analysis/results/planner_tuning.md).
    min_foot_clearance_m: float = 0.05
    # ... and at most this much higher or lower than where that foot was. Default inf: no
    # check (the paper has none: the costmap's edges bound height changes; the original
    # implementation checked 0.05 m).
    max_foot_height_change_m: float = math.inf
    # The clearance grows by this much (m per m/s, i.e. s) of difference between a step's
    # forward command and the CoM's forward velocity: the models' foothold error grows with
    # the speed change (FDM x RMSE 0.006 m below 0.1 m/s of change, 0.02 m at 0.3-0.5 m/s,
    # 0.03 m above 0.7; analysis/results/table1.md's figure). 0 (default): a fixed
    # clearance; 0.05 s traded scenario_3's steps for scenario_2's in our closed-loop tests.
    clearance_per_speed_change_s: float = 0.0
    # Where a swing foot steps up by more than step_up_height_m, it must also be usable
    # (known, safe, min_foot_clearance_m clear) step_up_margin_m behind its foothold along
    # the heading (0: off): stepping up, the swing pair lands short of the flat-ground
    # models' prediction, onto the step's edge. step_up_margin_feet says which footsteps:
    # "both" (default), only those whose two swing feet both step up, where the trunk lifts
    # onto the step and the pair lands short (8.0 cm on average held out in
    # analysis/results/terrain_correction.md, 7 cm on scenario_2's step: analysis/trace_run.py);
    # "any", every foot that steps up (a foot that steps up alone lands short too, by 3 cm
    # front and 14 cm rear in terrain_correction.md, but requiring the margin there cost
    # scenario_3's 0.4 m steps: analysis/results/planner_tuning.md).
    step_up_height_m: float = 0.03
    step_up_margin_m: float = 0.0
    step_up_margin_feet: str = "both"
    # A footstep in which a swing foot changes level (by more than step_up_height_m, up or
    # down) is a successor only if its forward command is within this of the CoM's forward
    # speed (m/s; inf, the default: no limit). The models' foothold error grows with the
    # speed change and at level changes, and the two together put feet on edges: commanding
    # 1.0 m/s from 0.1 on scenario_2's step, the front feet stepping down off its far end
    # landed 13-14 cm short, on the edge. scenarios/paper.yaml sets 0.7
    # (analysis/results/planner_tuning.md).
    level_change_max_speed_change_mps: float = math.inf
    # Cost weights: g adds step_cost per footstep plus foot_weight * sum over the swing feet
    # of max(0, d_max - d); h = goal_weight * |CoM - goal| (the original's 1 and 100).
    # The original's foot weight of 500 (which its final experiments switched off) makes a
    # foothold near an edge cost as much as 0.47 m of progress: the planner then creeps up
    # to a gap and stops where no step can cross it (2 of 9 successes at N = 5). A weight of
    # 5 keeps the margin as a tie-breaker (30 raised no success rate with the clearance of
    # 0.05: analysis/results/planner_tuning.md).
    step_cost: float = 1.0
    goal_weight_per_m: float = 100.0
    foot_weight_per_m: float = 5.0
    # With yaw-rate actions, h also adds heading_weight_per_rad * |bearing to the goal -
    # heading|, faded in over the last heading_ramp_m before the goal, so that the robot
    # keeps facing the goal instead of drifting sideways from a small heading error: the
    # Euclidean h alone barely sees a sideways offset far from the goal (0: off). No effect
    # on a forward-only action set (the paper's).
    heading_weight_per_rad: float = 20.0
    heading_ramp_m: float = 0.5
    # g adds this per footstep whose command has a lateral or yaw-rate component, so that
    # the greedy search steers only where that pays: without it, model noise of a few mm
    # decides between turning and not (0: off; no effect on a forward-only action set).
    steer_cost: float = 0.3
    # The search returns the best plan found so far after this wall-clock time.
    time_budget_s: float = 0.008
    # > 0: the goal also counts as reached within the goal tolerance along the heading and
    # this far across it. 0: the goal tolerance's disc only. < 0 (default): automatic,
    # infinite for a forward-only action set (which cannot undo a sideways offset; the
    # original implementation tested x only) and 0 otherwise.
    goal_lateral_tolerance_m: float = -1.0
    # How often the planner system checks its full-stance input for a rising edge: the
    # stance detector's period (SensingConfig.sensing_period_s), since its count changes
    # no more often. Each check is an unrestricted update, which copies the plan held in
    # the Context: at 1 ms those copies took a fifth of a traversal's time.
    poll_period_s: float = 0.005


@dc.dataclass
class Scenario:
    """One closed-loop task: terrain, start, goal and every subsystem's configuration."""
    description: str = ""
    # Initial CoM position and heading in the world frame.
    start: Pose2 = dc.field(default_factory=Pose2)
    # CoM goal in the world frame.
    goal: Point2 = dc.field(default_factory=Point2)
    # Success radius around the goal.
    goal_tolerance: float = 0.05
    # Simulated seconds before the run fails.
    time_limit: float = 40.0
    terrain: Terrain = dc.field(default_factory=Terrain)
    plant: PlantConfig = dc.field(default_factory=PlantConfig)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    sensing: SensingConfig = dc.field(default_factory=SensingConfig)
    camera: CameraConfig = dc.field(default_factory=CameraConfig)
    elevation_map: ElevationMapConfig = dc.field(default_factory=ElevationMapConfig)
    costmap: CostmapConfig = dc.field(default_factory=CostmapConfig)
    planner: PlannerConfig = dc.field(default_factory=PlannerConfig)


def default_scenario_file() -> str:
    """The packaged scenarios/paper.yaml."""
    return resource_path("scenarios", "paper.yaml")


def _one_line(text: str) -> str:
    return re.sub(r"\s+", " ", str(text)).strip()


def _scenario_names(filename: str) -> typing.List[str]:
    """The top-level keys of a scenario file (without typing the values)."""
    from pydrake.common.yaml import yaml_load
    try:
        document = yaml_load(filename=filename)
    except Exception as e:
        hint = ""
        if "'bool' object" in str(e):
            # A key such as off, on, yes or no, unquoted, is a YAML 1.1 boolean.
            hint = " (a scenario named off, on, yes or no must be quoted: \"off\":)"
        raise UsageError(f"{filename}: not a readable YAML file: {_one_line(e)}{hint}") from None
    if not isinstance(document, dict):
        raise UsageError(f"{filename}: expected a mapping from scenario name to scenario")
    return list(document.keys())


def LoadScenario(filename: typing.Optional[str] = None, name: str = "scenario_1") -> Scenario:
    """Loads and validates scenario `name` from `filename` (default: scenarios/paper.yaml).

    Raises:
        UsageError: a missing file or scenario, an unknown field, a value of the wrong
            type or out of range; the message names the file, the scenario and the field.
    """
    from pydrake.common.yaml import yaml_load_typed
    filename = filename or default_scenario_file()
    if not os.path.isfile(filename):
        raise UsageError(f"{filename}: scenario file not found")
    names = _scenario_names(filename)
    if name not in names:
        raise UsageError(
            f"{filename}: no scenario '{name}' (the file has: {', '.join(map(str, names))})")
    try:
        scenario = yaml_load_typed(schema=Scenario, filename=filename, child_name=name,
                                   defaults=Scenario(), allow_yaml_with_no_schema=False)
    except Exception as e:
        raise UsageError(f"{filename}: scenario '{name}': {_describe_yaml_error(e)}") from None
    problems = ValidateScenario(scenario)
    if problems:
        raise UsageError(f"{filename}: scenario '{name}': {problems[0]}")
    return scenario


def LoadScenarioFromString(text: str, name: str) -> Scenario:
    """Like LoadScenario, from YAML text (for tests and inline scenarios)."""
    from pydrake.common.yaml import yaml_load_typed
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text, child_name=name,
                                   defaults=Scenario(), allow_yaml_with_no_schema=False)
    except Exception as e:
        raise UsageError(f"<string>: scenario '{name}': {_describe_yaml_error(e)}") from None
    problems = ValidateScenario(scenario)
    if problems:
        raise UsageError(f"<string>: scenario '{name}': {problems[0]}")
    return scenario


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


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def ValidateScenario(scenario: Scenario) -> typing.List[str]:
    """Every problem with a scenario's values, each naming its field; empty when valid."""
    problems = []
    terrain = scenario.terrain

    def positive(field, value):
        if not _finite(value) or value <= 0:
            problems.append(f"field '{field}' must be a positive number, got {value}")

    def finite(field, value):
        if not _finite(value):
            problems.append(f"field '{field}' must be a finite number, got {value}")

    positive("terrain.length", terrain.length)
    positive("terrain.width", terrain.width)
    finite("terrain.x_min", terrain.x_min)
    for field in ("x", "y", "yaw"):
        finite(f"start.{field}", getattr(scenario.start, field))
    for field in ("x", "y"):
        finite(f"goal.{field}", getattr(scenario.goal, field))
    positive("goal_tolerance", scenario.goal_tolerance)
    positive("time_limit", scenario.time_limit)
    positive("plant.time_step", scenario.plant.time_step)
    if scenario.plant.contact_model not in ("point", "hydroelastic_with_fallback", "hydroelastic"):
        problems.append(f"field 'plant.contact_model' is not a contact model: "
                        f"'{scenario.plant.contact_model}'")
    if scenario.plant.discrete_contact_approximation not in ("sap", "lagged", "similar", "tamsi"):
        problems.append(f"field 'plant.discrete_contact_approximation' is not known: "
                        f"'{scenario.plant.discrete_contact_approximation}'")
    positive("plant.friction", scenario.plant.friction)
    half_width = terrain.width / 2 if _finite(terrain.width) else 0.0
    for i, feature in enumerate(terrain.features):
        kind = type(feature).__name__
        prefix = f"terrain.features[{i}] ({kind})"
        if isinstance(feature, Gap):
            finite(f"{prefix}.x", feature.x)
            positive(f"{prefix}.width", feature.width)
        elif isinstance(feature, Step):
            finite(f"{prefix}.x", feature.x)
            positive(f"{prefix}.length", feature.length)
            positive(f"{prefix}.height", feature.height)
        elif isinstance(feature, Box):
            if len(feature.center) != 3 or not all(map(_finite, feature.center)):
                problems.append(f"field '{prefix}.center' must be three numbers, got {feature.center}")
            if len(feature.size) != 3 or not all(_finite(s) and s > 0 for s in feature.size):
                problems.append(f"field '{prefix}.size' must be three positive numbers, "
                                f"got {feature.size}")
        if isinstance(feature, (Gap, Step)):
            y_min = -half_width if feature.y_min is None else feature.y_min
            y_max = half_width if feature.y_max is None else feature.y_max
            if not (_finite(y_min) and _finite(y_max)) or y_min >= y_max:
                problems.append(f"field '{prefix}.y_min/y_max' is an empty range: "
                                f"[{y_min}, {y_max}]")
    reverse_speed = scenario.planner.reverse_max_speed_mps
    if not (_finite(reverse_speed) and reverse_speed >= 0):
        problems.append(f"field 'planner.reverse_max_speed_mps' must be a non-negative number, "
                        f"got {reverse_speed}")
    level_change_dv = scenario.planner.level_change_max_speed_change_mps
    if not (isinstance(level_change_dv, (int, float)) and level_change_dv >= 0):
        problems.append(f"field 'planner.level_change_max_speed_change_mps' must be a "
                        f"non-negative number (or .inf), got {level_change_dv}")
    if scenario.planner.step_up_margin_feet not in STEP_UP_MARGIN_FEET:
        problems.append(f"field 'planner.step_up_margin_feet' must be one of "
                        f"{', '.join(STEP_UP_MARGIN_FEET)}, got "
                        f"'{scenario.planner.step_up_margin_feet}'")
    if scenario.planner.model_variant not in VARIANTS:
        problems.append(f"field 'planner.model_variant' is not a model variant: "
                        f"'{scenario.planner.model_variant}' (known: {', '.join(VARIANTS)})")
    if not terrain.open_ground and not problems:
        x_max = terrain.x_min + terrain.length
        for field, point in (("goal", scenario.goal), ("start", scenario.start)):
            if not (terrain.x_min <= point.x <= x_max and abs(point.y) <= half_width):
                problems.append(
                    f"field '{field}' ({point.x}, {point.y}) is outside the walkway "
                    f"(x in [{terrain.x_min}, {x_max}], |y| <= {half_width})")
    return problems


def OpenGroundScenario(base: typing.Optional[Scenario] = None) -> Scenario:
    """A copy of `base` (default: the defaults) on open ground with no features."""
    scenario = dc.replace(base) if base is not None else Scenario()
    scenario.terrain = Terrain(open_ground=True)
    scenario.description = "open ground"
    return scenario
