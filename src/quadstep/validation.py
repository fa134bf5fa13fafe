"""Every check of a scenario's values and of the commands' numeric flags, as tables of rules.

A scenario is checked in three passes, each naming the field by its path
(`planner.forward_speed_step_mps`, `terrain.features[1]`):

1. `RawTypeProblems`, on the YAML before it is typed: a value of the wrong kind
   (`horizon: five`, a list where a number belongs, an unknown feature tag), so that the
   message names the field instead of quoting a conversion error.
2. `FIELD_RULES`, one rule per field path: its type and range (`Number`, `Integer`,
   `Vector`, `NumberList`, `Choice`, `Flag`, `Nullable`). Every field of every configuration section
   has a rule (tests/test_validation.py checks that none is missing).
3. `RELATIONS`: rules between fields (a minimum not above its maximum, an action set the
   search can hold, a grid that fits in memory), then the terrain's features and where the
   start and the goal stand (on the walkway, on its floor: not over a gap).

`ScenarioProblems(scenario)` runs passes 2 and 3 (scenario.ValidateScenario is it); the
loaders in scenario.py run pass 1 first. `ArgumentProblems(command, args)` checks the
command line's numeric flags against `ARGUMENT_RULES` (cli.main calls it before a
command runs). A message reads `<path> must be <rule>, got <value>`.
"""

import dataclasses as dc
import math
import typing

# The motion-model variants of the paper's Table I that PlannerConfig.model_variant names
# (motion_models/features.py builds each one's inputs; the fitter writes every one).
VARIANTS = ("full", "no_history", "no_feet", "poly2", "bayes", "hinged")
# FootholdRulesConfig.step_up_margin_feet's values.
STEP_UP_MARGIN_FEET = ("both", "any")

# The planner's deepest search (footsteps). The paper plans 3 to 7; beyond 20 the time
# budget always ends the search long before the horizon.
MAX_HORIZON = 20
# The compiled search's action index has 9 bits (planning/astar.py's MAX_ACTIONS).
MAX_ACTIONS = 1 << 9
# Elevation-map cells, and ground-truth samples per map, beyond which a window is a mistake.
MAX_MAP_CELLS = 1_000_000
# The feature tags of a scenario file, in the order that the Feature union lists them.
FEATURE_TAGS = ("!Gap", "!Step", "!Box")


def _show(value) -> str:
    """A value as a message shows it: 0 for 0.0, 'five' for a string."""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(map(_show, value)) + "]"
    return str(value)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _bound(value: float) -> str:
    return "pi" if value == math.pi else f"{value:g}"


@dc.dataclass(frozen=True)
class Number:
    """A real number within [low, high] (either end open, either infinite); NaN never."""
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    # Whether +inf itself is allowed (a "no limit" default such as `.inf`).
    infinity: bool = False

    def accepts(self, value) -> bool:
        if not _is_number(value) or math.isnan(value):
            return False
        if math.isinf(value) and not (self.infinity and value > 0):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and (below or (self.infinity and value == math.inf))

    def describe(self) -> str:
        low = ("> " if self.low_open else ">= ") + _bound(self.low)
        high = ("< " if self.high_open else "<= ") + _bound(self.high)
        if self.low > -math.inf and self.high < math.inf:
            text = (f"in {'(' if self.low_open else '['}{_bound(self.low)}, "
                    f"{_bound(self.high)}{')' if self.high_open else ']'}")
        elif self.low > -math.inf:
            text = low
        elif self.high < math.inf:
            text = high
        else:
            text = "a finite number"
        return text + (" (or .inf)" if self.infinity else "")


@dc.dataclass(frozen=True)
class Integer:
    """A whole number within [low, high]."""
    low: int
    high: int

    def accepts(self, value) -> bool:
        return (isinstance(value, int) and not isinstance(value, bool)
                and self.low <= value <= self.high)

    def describe(self) -> str:
        return f"an integer in [{self.low}, {self.high}]"


@dc.dataclass(frozen=True)
class Vector:
    """A list of `length` numbers, each accepted by `element`."""
    length: int
    element: Number = Number()

    def accepts(self, value) -> bool:
        return (isinstance(value, (list, tuple)) and len(value) == self.length
                and all(map(self.element.accepts, value)))

    def describe(self) -> str:
        each = self.element.describe()
        return f"{self.length} numbers" + ("" if each == "a finite number" else f", each {each}")


@dc.dataclass(frozen=True)
class NumberList:
    """A list of any length (empty too) of numbers, each accepted by `element`."""
    element: Number = Number()

    def accepts(self, value) -> bool:
        return isinstance(value, (list, tuple)) and all(map(self.element.accepts, value))

    def describe(self) -> str:
        return f"a list of numbers, each {self.element.describe()}"


@dc.dataclass(frozen=True)
class Choice:
    """One of a few names."""
    values: typing.Tuple[str, ...]

    def accepts(self, value) -> bool:
        return value in self.values

    def describe(self) -> str:
        return "one of " + ", ".join(self.values)


@dc.dataclass(frozen=True)
class Flag:
    """true or false."""

    def accepts(self, value) -> bool:
        return isinstance(value, bool)

    def describe(self) -> str:
        return "true or false"


@dc.dataclass(frozen=True)
class Nullable:
    """null, or what `rule` accepts."""
    rule: typing.Any
    meaning: str = ""

    def accepts(self, value) -> bool:
        return value is None or self.rule.accepts(value)

    def describe(self) -> str:
        return f"{self.rule.describe()}, or null{self.meaning}"


def _problem(path: str, rule, value) -> typing.Optional[str]:
    return None if rule.accepts(value) else f"{path} must be {rule.describe()}, got {_show(value)}"


POSITIVE = Number(0.0, low_open=True)
NON_NEGATIVE = Number(0.0)
FINITE = Number()
UNBOUNDED = Number(0.0, infinity=True)    # >= 0, .inf for "no limit"
FRACTION = Number(0.0, 1.0)


def _period(high_s: float) -> Number:
    return Number(0.0, high_s, low_open=True)


# Every field of a Scenario, by its path: the rule that its value must pass.
FIELD_RULES = {
    # The task.
    "start.x": FINITE,
    "start.y": FINITE,
    "start.yaw": Number(-2 * math.pi, 2 * math.pi),
    "goal.x": FINITE,
    "goal.y": FINITE,
    "goal_tolerance": Number(0.0, 1.0, low_open=True),
    "time_limit": Number(0.0, 3600.0, low_open=True),
    # The terrain (the features have FEATURE_RULES).
    "terrain.x_min": FINITE,
    "terrain.length": Number(0.0, 100.0, low_open=True),
    "terrain.width": Number(0.0, 100.0, low_open=True),
    "terrain.open_ground": Flag(),
    # The plant.
    "plant.time_step": _period(0.01),
    "plant.contact_model": Choice(("point", "hydroelastic_with_fallback", "hydroelastic")),
    "plant.discrete_contact_approximation": Choice(("sap", "lagged", "similar", "tamsi")),
    "plant.friction": Number(0.0, 10.0, low_open=True),
    "plant.joint_kp": NON_NEGATIVE,
    "plant.joint_kd": NON_NEGATIVE,
    # The controller surrogate.
    "controller.stand_height": Number(0.0, 1.0, low_open=True),
    "controller.control_period_s": _period(0.1),
    "controller.swing_duration_s": _period(2.0),
    "controller.full_stance_duration_s": Number(0.0, 2.0),
    "controller.max_swing_extension_s": Number(0.0, 2.0),
    "controller.late_descent_speed_mps": Number(0.0, 5.0),
    "controller.swing_clearance_m": Number(0.0, 0.5, low_open=True),
    "controller.swing_target_below_ground_m": Number(-0.2, 0.2),
    "controller.raibert_gain_s": NON_NEGATIVE,
    "controller.raibert_feedforward_s": Nullable(Number(0.0, 2.0), ": half the stance"),
    "controller.foothold_offset_m": Vector(3, Number(-0.2, 0.2)),
    "controller.foothold_offset_per_speed_s": Vector(3, Number(-0.5, 0.5)),
    "controller.stance_length_offset_m": Number(-0.1, 0.1),
    "controller.touchdown_force_n": NON_NEGATIVE,
    "controller.response_model": Flag(),
    "controller.response_time_constant_s": _period(10.0),
    "controller.response_acceleration_limit": Vector(3, POSITIVE),
    "controller.command_gain": Vector(3, NON_NEGATIVE),
    "controller.forward_gain_speeds_mps": NumberList(Number(0.0, 10.0)),
    "controller.forward_gain_values": NumberList(Number(0.0, 2.0)),
    "controller.command_lower": Vector(3),
    "controller.command_upper": Vector(3),
    "controller.position_kp": NON_NEGATIVE,
    "controller.acceleration_feedforward": FRACTION,
    "controller.velocity_kd": NON_NEGATIVE,
    "controller.position_error_limit_m": POSITIVE,
    "controller.height_kp": NON_NEGATIVE,
    "controller.height_kd": NON_NEGATIVE,
    "controller.orientation_kp": NON_NEGATIVE,
    "controller.orientation_kd": NON_NEGATIVE,
    "controller.rotational_weight": NON_NEGATIVE,
    "controller.force_regularisation": NON_NEGATIVE,
    "controller.friction_coefficient": Number(0.0, 10.0, low_open=True),
    "controller.min_normal_force_n": NON_NEGATIVE,
    "controller.force_distribution_bounded": Flag(),
    "controller.force_distribution_friction_cone": Flag(),
    # Sensing.
    "sensing.velocity_noise_std": NON_NEGATIVE,
    "sensing.position_noise_std": NON_NEGATIVE,
    "sensing.liftoff_force_n": NON_NEGATIVE,
    "sensing.touchdown_force_n": NON_NEGATIVE,
    "sensing.stance_hold_s": Number(0.0, 1.0),
    "sensing.sensing_period_s": _period(0.05),
    "sensing.noise_seed": Integer(0, 2**31 - 1),
    # The depth camera.
    "camera.width": Integer(1, 4096),
    "camera.height": Integer(1, 4096),
    "camera.fov_y": Number(0.0, math.pi, low_open=True, high_open=True),
    "camera.rate_hz": Number(0.0, 1000.0, low_open=True),
    "camera.pitch": Number(-math.pi / 2, math.pi / 2),
    "camera.mount_xyz": Vector(3),
    "camera.depth_range": Vector(2, POSITIVE),
    "camera.depth_noise_coefficient": NON_NEGATIVE,
    # The elevation map.
    "elevation_map.resolution": Number(0.0, 0.5, low_open=True),
    "elevation_map.length_x": Number(0.0, 50.0, low_open=True),
    "elevation_map.length_y": Number(0.0, 50.0, low_open=True),
    "elevation_map.forward_offset": FINITE,
    "elevation_map.lattice_offset": Number(0.0, 1.0, high_open=True),
    "elevation_map.point_noise_floor": POSITIVE,
    "elevation_map.mahalanobis_threshold": POSITIVE,
    "elevation_map.fuse_within": NON_NEGATIVE,
    "elevation_map.multi_height_noise": NON_NEGATIVE,
    "elevation_map.top_surface_band": NON_NEGATIVE,
    "elevation_map.min_variance": POSITIVE,
    "elevation_map.points_per_cell": NON_NEGATIVE,
    "elevation_map.self_filter_box": Vector(6),
    "elevation_map.view_min_points": NON_NEGATIVE,
    "elevation_map.view_reference_radius": NON_NEGATIVE,
    "elevation_map.view_needs_known_neighbour": Flag(),
    "elevation_map.floor_below_trunk": Number(0.0, 2.0),
    "elevation_map.footprint_box": Nullable(Vector(4), " (no footprint)"),
    "elevation_map.footprint_variance": POSITIVE,
    "elevation_map.truth_subsamples": Integer(1, 16),
    # The foot costmap.
    "costmap.gradient_threshold": POSITIVE,
    "costmap.d_max": Number(0.0, 1.0, low_open=True),
    "costmap.neighbourhood_radius_cells": Integer(0, 10),
    "costmap.hole_depth": POSITIVE,
    "costmap.hole_radius": Number(0.0, 2.0),
    "costmap.fill_min_known_neighbours": Integer(1, 9),
    # The planner.
    "planner.horizon": Integer(1, MAX_HORIZON),
    "planner.model_variant": Choice(VARIANTS),
    "planner.forward_speed_min_mps": Number(-2.0, 2.0),
    "planner.forward_speed_max_mps": Number(-2.0, 2.0),
    "planner.forward_speed_step_mps": Number(0.0, 2.0, low_open=True),
    "planner.lateral_speeds_mps": NumberList(Number(-1.0, 1.0)),
    "planner.lateral_max_forward_speed_mps": Number(0.0, 2.0),
    "planner.yaw_rates_radps": NumberList(Number(-2.0, 2.0)),
    "planner.terrain_correction": Flag(),
    "planner.attitude_correction": Flag(),
    "planner.start_correction": Flag(),
    "planner.limit_start_from_rest": Flag(),
    "planner.reverse_max_speed_mps": NON_NEGATIVE,
    # Duplicate keys hold 2^19 CoM cells either side of the origin.
    "planner.com_resolution_m": Number(0.001, 1.0),
    "planner.yaw_resolution_rad": Number(0.0, math.pi),
    "planner.min_foot_clearance_m": Number(0.0, 0.5),
    "planner.foothold_rules.max_foot_height_change_m": UNBOUNDED,
    "planner.foothold_rules.clearance_per_speed_change_s": NON_NEGATIVE,
    "planner.foothold_rules.step_up_height_m": Number(0.0, 0.5),
    "planner.foothold_rules.step_up_margin_m": Number(0.0, 0.5),
    "planner.foothold_rules.step_up_margin_feet": Choice(STEP_UP_MARGIN_FEET),
    "planner.foothold_rules.level_change_max_speed_change_mps": UNBOUNDED,
    "planner.foothold_rules.error_margin_sigmas": NON_NEGATIVE,
    "planner.step_cost": NON_NEGATIVE,
    "planner.goal_weight_per_m": NON_NEGATIVE,
    "planner.foot_weight_per_m": NON_NEGATIVE,
    "planner.unsafe_risk_weight": NON_NEGATIVE,
    "planner.fall_risk_weight": NON_NEGATIVE,
    "planner.heading_weight_per_rad": NON_NEGATIVE,
    "planner.heading_ramp_m": NON_NEGATIVE,
    "planner.steer_cost": NON_NEGATIVE,
    "planner.time_budget_s": Number(0.0, 60.0, low_open=True),
    "planner.goal_lateral_tolerance_m": Nullable(UNBOUNDED, " (automatic)"),
    "planner.poll_period_s": _period(0.1),
    "planner.no_progress_timeout_s": Number(0.0, 3600.0),
    "planner.no_progress_distance_m": Number(0.0, 10.0, low_open=True),
    "planner.escape_after_s": Number(0.0, 3600.0),
    "planner.escape_horizon": Integer(1, MAX_HORIZON),
    "planner.escape_time_budget_s": Number(0.0, 60.0, low_open=True),
    "planner.expansion_budget": Integer(0, 10_000_000),
    "planner.plan_consistency_cost": NON_NEGATIVE,
    "planner.escape_consistency_cost": NON_NEGATIVE,
    "planner.escape_expansion_budget": Integer(0, 10_000_000),
}

# Every field of each feature kind (a feature's path is terrain.features[i] (Kind)).
FEATURE_RULES = {
    "Gap": {"x": FINITE, "width": POSITIVE, "y_min": Nullable(FINITE), "y_max": Nullable(FINITE)},
    "Step": {"x": FINITE, "length": POSITIVE, "height": POSITIVE,
             "y_min": Nullable(FINITE), "y_max": Nullable(FINITE)},
    "Box": {"center": Vector(3), "size": Vector(3, POSITIVE)},
}


def _get(scenario, path: str):
    value = scenario
    for name in path.split("."):
        value = getattr(value, name)
    return value


def _ordered(scenario, low_path: str, high_path: str, strict: bool = False, low_index=None,
             high_index=None) -> typing.Optional[str]:
    """`low_path` <= (or <) `high_path`; elementwise for lists (or index by index)."""
    low, high = _get(scenario, low_path), _get(scenario, high_path)
    if low_index is not None:
        low, high = low[low_index], high[high_index]
    pairs = zip(low, high) if isinstance(low, (list, tuple)) else [(low, high)]
    if all(a < b if strict else a <= b for a, b in pairs):
        return None
    name = lambda path, index: path if index is None else f"{path}[{index}]"  # noqa: E731
    return (f"{name(low_path, low_index)} must be {'<' if strict else '<='} "
            f"{name(high_path, high_index)}, got {_show(low)} and {_show(high)}")


def _bounds_in_order(scenario, path: str) -> typing.Optional[str]:
    """A box written as [min, max, min, max, ...] has each min below its max."""
    values = _get(scenario, path)
    if values is None:
        return None
    for axis, k in zip("xyz", range(0, len(values), 2)):
        if not values[k] < values[k + 1]:
            return (f"{path} must have each minimum below its maximum ({axis}: "
                    f"[{_show(values[k])}, {_show(values[k + 1])}]), got {_show(values)}")
    return None


def _action_count(planner) -> int:
    """The size of the action set that a PlannerConfig describes (planning/actions.py)."""
    low, high, step = (planner.forward_speed_min_mps, planner.forward_speed_max_mps,
                       planner.forward_speed_step_mps)
    forward = int(math.floor((high - low) / step + 1e-9)) + 1
    lateral = len(set(planner.lateral_speeds_mps) - {0.0}) + 1
    yaw = len(set(planner.yaw_rates_radps) - {0.0}) + 1
    return forward * lateral * yaw


def _actions_fit(scenario) -> typing.Optional[str]:
    count = _action_count(scenario.planner)
    if count <= MAX_ACTIONS:
        return None
    return (f"planner.forward_speed_*, lateral_speeds_mps and yaw_rates_radps make "
            f"{count} actions, at most {MAX_ACTIONS}")


def _map_fits(scenario) -> typing.Optional[str]:
    m = scenario.elevation_map
    cells = (m.length_x / m.resolution) * (m.length_y / m.resolution)
    samples = cells * m.truth_subsamples ** 2
    if cells <= MAX_MAP_CELLS and samples <= 16 * MAX_MAP_CELLS:
        return None
    return (f"elevation_map.resolution {_show(m.resolution)} m makes {cells:.0f} cells of "
            f"{_show(m.length_x)} x {_show(m.length_y)} m ({samples:.0f} truth samples); at "
            f"most {MAX_MAP_CELLS} cells and {16 * MAX_MAP_CELLS} samples")


def _control_period_fits(scenario) -> typing.Optional[str]:
    c = scenario.controller
    if c.control_period_s <= c.swing_duration_s / 4:
        return None
    return (f"controller.control_period_s must be <= controller.swing_duration_s / 4, got "
            f"{_show(c.control_period_s)} and {_show(c.swing_duration_s)}")


def _forward_gain_table_fits(scenario) -> typing.Optional[str]:
    c = scenario.controller
    speeds, values = c.forward_gain_speeds_mps, c.forward_gain_values
    if len(speeds) != len(values):
        return (f"controller.forward_gain_values must have one value per "
                f"controller.forward_gain_speeds_mps, got {len(values)} values and "
                f"{len(speeds)} speeds")
    if any(b <= a for a, b in zip(speeds, speeds[1:])):
        return (f"controller.forward_gain_speeds_mps must be increasing, got {_show(speeds)}")
    return None


# Rules between fields: (the fields they read, the check). Each check runs only when every
# field it reads passed its own rule.
RELATIONS = (
    (("planner.forward_speed_min_mps", "planner.forward_speed_max_mps"),
     lambda s: _ordered(s, "planner.forward_speed_min_mps", "planner.forward_speed_max_mps")),
    (("planner.forward_speed_min_mps", "planner.forward_speed_max_mps",
      "planner.forward_speed_step_mps", "planner.lateral_speeds_mps", "planner.yaw_rates_radps"),
     _actions_fit),
    (("controller.command_lower", "controller.command_upper"),
     lambda s: _ordered(s, "controller.command_lower", "controller.command_upper")),
    (("controller.control_period_s", "controller.swing_duration_s"), _control_period_fits),
    (("controller.forward_gain_speeds_mps", "controller.forward_gain_values"),
     _forward_gain_table_fits),
    (("sensing.liftoff_force_n", "sensing.touchdown_force_n"),
     lambda s: _ordered(s, "sensing.liftoff_force_n", "sensing.touchdown_force_n")),
    (("camera.depth_range",),
     lambda s: _ordered(s, "camera.depth_range", "camera.depth_range", strict=True,
                        low_index=0, high_index=1)),
    (("elevation_map.self_filter_box",),
     lambda s: _bounds_in_order(s, "elevation_map.self_filter_box")),
    (("elevation_map.footprint_box",),
     lambda s: _bounds_in_order(s, "elevation_map.footprint_box")),
    (("elevation_map.resolution", "elevation_map.length_x", "elevation_map.length_y",
      "elevation_map.truth_subsamples"), _map_fits),
)


def _feature_problems(scenario) -> typing.List[str]:
    problems = []
    half_width = scenario.terrain.width / 2
    for i, feature in enumerate(scenario.terrain.features):
        kind = type(feature).__name__
        prefix = f"terrain.features[{i}] ({kind})"
        own = [p for name, rule in FEATURE_RULES[kind].items()
               if (p := _problem(f"{prefix}.{name}", rule, getattr(feature, name)))]
        problems += own
        if not own and kind != "Box":
            y_min, y_max = _lateral_range(feature, half_width)
            if not y_min < y_max:
                problems.append(f"{prefix}.y_min/y_max is an empty range on the walkway: "
                                f"[{_show(y_min)}, {_show(y_max)}]")
    return problems


def _lateral_range(feature, half_width: float):
    """A gap's or step's y range, clipped to the walkway (as terrain.py cuts the floor)."""
    y_min = -half_width if feature.y_min is None else max(feature.y_min, -half_width)
    y_max = half_width if feature.y_max is None else min(feature.y_max, half_width)
    return y_min, y_max


def _floor_under(scenario, x: float, y: float) -> typing.Optional[str]:
    """None where (x, y) has floor or a solid feature under it; else what is there instead
    (the gap's description), naming the feature."""
    terrain = scenario.terrain
    half_width = terrain.width / 2
    gap = None
    for i, feature in enumerate(terrain.features):
        kind = type(feature).__name__
        if kind == "Box":
            lower = [c - s / 2 for c, s in zip(feature.center, feature.size)]
            upper = [c + s / 2 for c, s in zip(feature.center, feature.size)]
            if lower[0] <= x <= upper[0] and lower[1] <= y <= upper[1]:
                return None
            continue
        y_min, y_max = _lateral_range(feature, half_width)
        inside_x = feature.x <= x <= feature.x + (feature.width if kind == "Gap"
                                                  else feature.length)
        if kind == "Step" and inside_x and y_min <= y <= y_max:
            return None   # a step bridges any gap under it
        if (kind == "Gap" and gap is None and feature.x < x < feature.x + feature.width
                and y_min < y < y_max):
            gap = (f"inside terrain.features[{i}] (Gap) (x {_show(feature.x)} to "
                   f"{_show(round(feature.x + feature.width, 9))}, y {_show(y_min)} to "
                   f"{_show(y_max)}), over the pit")
    return gap


def _placement_problems(scenario) -> typing.List[str]:
    """The start and the goal lie on the walkway, on its floor (not over a gap)."""
    terrain = scenario.terrain
    if terrain.open_ground:
        return []
    problems = []
    half_width = terrain.width / 2
    x_max = terrain.x_min + terrain.length
    for field, point in (("goal", scenario.goal), ("start", scenario.start)):
        where = f"{field} ({_show(point.x)}, {_show(point.y)})"
        if not (terrain.x_min <= point.x <= x_max and abs(point.y) <= half_width):
            problems.append(f"{where} is outside the walkway (x in [{_show(terrain.x_min)}, "
                            f"{_show(x_max)}], |y| <= {_show(half_width)})")
            continue
        no_floor = _floor_under(scenario, point.x, point.y)
        if no_floor:
            problems.append(f"{where} has no floor under it: it is {no_floor}")
    return problems


def ScenarioProblems(scenario) -> typing.List[str]:
    """Every problem with a typed scenario's values, each naming its field; empty when valid."""
    problems, bad = [], set()
    for path, rule in FIELD_RULES.items():
        problem = _problem(path, rule, _get(scenario, path))
        if problem:
            problems.append(problem)
            bad.add(path)
    for paths, check in RELATIONS:
        if not bad.intersection(paths):
            problem = check(scenario)
            if problem:
                problems.append(problem)
    feature_problems = _feature_problems(scenario)
    problems += feature_problems
    if not problems:
        problems += _placement_problems(scenario)
    return problems


def SectionProblems(section, name: str) -> typing.List[str]:
    """The rules of one configuration section alone (e.g. a ControllerConfig as
    "controller"): its fields' and the relations among them, for code that holds a section
    without its scenario."""
    import types
    holder = types.SimpleNamespace(**{name: section})
    prefix = name + "."
    problems, bad = [], set()
    for path, rule in FIELD_RULES.items():
        if path.startswith(prefix):
            problem = _problem(path, rule, _get(holder, path))
            if problem:
                problems.append(problem)
                bad.add(path)
    for paths, check in RELATIONS:
        if all(p.startswith(prefix) for p in paths) and not bad.intersection(paths):
            problem = check(holder)
            if problem:
                problems.append(problem)
    return problems


# ---- Pass 1: the YAML's kinds, before typing -------------------------------------------

def _kind_problem(path: str, value, annotation) -> typing.Optional[str]:
    """A raw YAML value against a dataclass field's annotation: the first mismatch."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Union and type(None) in args:
        if value is None:
            return None
        rest = [a for a in args if a is not type(None)]
        annotation = rest[0] if len(rest) == 1 else typing.Union[tuple(rest)]
        origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if dc.is_dataclass(annotation):
        if not isinstance(value, dict):
            return f"{path} must be a mapping of {annotation.__name__}'s fields, got {_show(value)}"
        return RawTypeProblems(value, annotation, path)
    if origin is list:
        if not isinstance(value, list):
            return f"{path} must be a list, got {_show(value)}"
        (item,) = args
        for i, element in enumerate(value):
            problem = _kind_problem(f"{path}[{i}]", element, item)
            if problem:
                return problem
        return None
    if origin is typing.Union:    # the terrain's features
        return _feature_kind_problem(path, value, args)
    if annotation is bool:
        return None if isinstance(value, bool) else f"{path} must be true or false, got {_show(value)}"
    if annotation is int:
        if _is_number(value) and float(value).is_integer():
            return None
        return f"{path} must be an integer, got {_show(value)}"
    if annotation is float:
        return None if _is_number(value) else f"{path} must be a number, got {_show(value)}"
    if annotation is str:
        return None if not isinstance(value, (dict, list)) else f"{path} must be a name, got {_show(value)}"
    return None


def _feature_kind_problem(path: str, value, kinds) -> typing.Optional[str]:
    if not isinstance(value, dict):
        return f"{path} must be a feature ({', '.join(FEATURE_TAGS)} {{...}}), got {_show(value)}"
    tag = value.get("_tag", f"!{kinds[0].__name__}")
    by_tag = {f"!{kind.__name__}": kind for kind in kinds}
    if tag not in by_tag:
        return f"{path} has an unknown tag {tag} (the tags are {', '.join(by_tag)})"
    fields = {k: v for k, v in value.items() if k != "_tag"}
    return RawTypeProblems(fields, by_tag[tag], f"{path} ({tag[1:]})")


def RawTypeProblems(document, schema, path: str = "") -> typing.Optional[str]:
    """The first value in a raw YAML mapping (yaml_load's dicts, lists and scalars, tags as
    "_tag") whose kind does not fit its field in `schema`, a dataclass; None if all fit.
    Keys that are not fields are left to the typed loader, which names them."""
    hints = typing.get_type_hints(schema)
    for key, value in document.items():
        if key not in hints:
            continue
        problem = _kind_problem(f"{path}.{key}" if path else str(key), value, hints[key])
        if problem:
            return problem
    return None


# ---- The command line's numeric flags ---------------------------------------------------

_HORIZON = Integer(1, MAX_HORIZON)
_WORKERS = Integer(1, 1024)
_SEED = Integer(0, 2**31 - 1)
_BLIND_SPEED = Number(0.0, 1.0, low_open=True)

# command -> argparse dest -> rule (a list-valued flag: every element). The range of a
# command (`track --vx`) is what the robot's velocity interface accepts.
ARGUMENT_RULES = {
    "simulate": {"horizon": _HORIZON, "seed": _SEED, "blind_speed": _BLIND_SPEED},
    "evaluate": {"horizons": _HORIZON, "attempts": Integer(1, 1000), "workers": _WORKERS,
                 "blind_speed": _BLIND_SPEED},
    "benchmark": {"horizon": _HORIZON, "terrains": Integer(1, 100_000), "first_seed": _SEED,
                  "workers": _WORKERS, "blind_speed": _BLIND_SPEED},
    "collect": {"workers": _WORKERS, "seed": _SEED},
    "track": {"vx": Number(-1.5, 1.5), "vy": Number(-1.0, 1.0), "yaw_rate": Number(-2.0, 2.0),
              "duration": Number(0.0, 3600.0, low_open=True), "seed": _SEED,
              "time_step": _period(0.01)},
    "stand": {"duration": Number(0.0, 3600.0, low_open=True)},
    "map": {"seed": _SEED, "depth_noise": NON_NEGATIVE},
    "fit": {"seed": _SEED, "test_fraction": Number(0.0, 1.0, low_open=True, high_open=True)},
    "bench": {"horizons": _HORIZON, "repeats": Integer(1, 1000),
              "step": Number(0.0, 1.0, low_open=True)},
}


def ArgumentProblems(command: str, args) -> typing.List[str]:
    """Every numeric flag of `command` in the parsed `args` (argparse.Namespace) outside its
    range, as `--flag must be ..., got ...`; flags left at None (their default) pass."""
    problems = []
    for dest, rule in ARGUMENT_RULES.get(command, {}).items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        flag = "--" + dest.replace("_", "-")
        for item in (value if isinstance(value, (list, tuple)) else [value]):
            problem = _problem(flag, rule, item)
            if problem:
                problems.append(problem)
                break
    return problems
