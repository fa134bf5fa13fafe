"""Random terrains from a distribution written in YAML: the benchmark's terrain suites.

A distribution file (format: docs/benchmark.md; the default is scenarios/random_terrain.yaml)
says which features a terrain may have (gaps, platforms, stairs), with their probabilities
and parameter ranges, how many there are and how far apart, the walkway, where the start
and the goal lie, the time limit, and optionally a base scenario whose other sections
(camera, costmap, planner, ...) every terrain copies. It is loaded strictly, like a scenario
file: an unknown field or a bad value is a UsageError that names the field.

`GenerateTerrain(distribution, seed, name)` draws one terrain from its own
`numpy.random.default_rng(seed)`: the same seed gives the same scenario, always. Each
terrain is a valid Scenario (ValidateScenario), and no feature comes within
START_MARGIN_M of the robot's feet at the start.
"""

import dataclasses as dc
import math
import os
import typing

import numpy as np

from quadstep.aliengo import FOOT_RADIUS_M, STAND_FEET_B
from quadstep.errors import UsageError
from quadstep.scenario import (Gap, LoadScenario, Point2, Pose2, Scenario, Step, Terrain,
                               ValidateScenario, _describe_yaml_error)

# Least clear floor between the robot's feet (their spheres, standing at the start) and any
# feature's edge (m).
START_MARGIN_M = 0.10
# How far a standing foot's sphere reaches from the CoM in any direction (m): whatever the
# start's heading, the feet stay within this of the start.
FOOT_REACH_M = float(np.max(np.hypot(STAND_FEET_B[:, 0], STAND_FEET_B[:, 1])) + FOOT_RADIUS_M)
# Drawn lengths and heights are rounded to this, so that dumped scenarios read well (m).
ROUND_M = 0.001
FEATURE_KINDS = ("gap", "platform", "stairs")


def _range(low, high):
    return dc.field(default_factory=lambda: [low, high])


@dc.dataclass
class GapDistribution:
    """Gaps: the walkway's floor removed across it, or under one side of a lateral split."""
    # Relative probability that a feature is a gap (-); 0: never.
    probability: float = 0.4
    # [min, max] of the width along x, drawn uniformly (m).
    width_m: typing.List[float] = _range(0.06, 0.15)
    # Probability that a gap is cut under one side only (-); the others span the walkway.
    one_sided_probability: float = 0.5
    # [min, max] of a one-sided gap's split in world y (m); the gap takes the left or the
    # right side of it, each with probability 1/2.
    split_y_m: typing.List[float] = _range(-0.10, 0.10)


@dc.dataclass
class PlatformDistribution:
    """Platforms: a block across the walkway, a step up and, at its end, a step down."""
    # Relative probability that a feature is a platform (-); 0: never.
    probability: float = 0.3
    # [min, max] of the platform's height above the floor (m).
    height_m: typing.List[float] = _range(0.03, 0.07)
    # [min, max] of its length along x (m).
    length_m: typing.List[float] = _range(0.35, 0.70)


@dc.dataclass
class StairsDistribution:
    """Stairs: `steps` risers up to a landing, then as many down to the floor again."""
    # Relative probability that a feature is a staircase (-); 0: never.
    probability: float = 0.3
    # [min, max] of the riser height, one draw per staircase (m).
    riser_m: typing.List[float] = _range(0.04, 0.04)
    # [min, max] of the number of risers up (and as many down), an integer.
    steps: typing.List[int] = dc.field(default_factory=lambda: [2, 3])
    # [min, max] of the tread length along x, one draw per staircase (m).
    tread_m: typing.List[float] = _range(0.30, 0.30)
    # [min, max] of the top landing's length along x (m).
    landing_m: typing.List[float] = _range(0.30, 0.60)


@dc.dataclass
class FeaturesDistribution:
    """Which features a terrain has, how many and how far apart."""
    # [min, max] of the number of features per terrain, an integer.
    count: typing.List[int] = dc.field(default_factory=lambda: [2, 5])
    # [min, max] of the clear floor from one feature's far edge to the next one's near edge (m).
    spacing_m: typing.List[float] = _range(0.35, 0.75)
    # Gaps.
    gap: GapDistribution = dc.field(default_factory=GapDistribution)
    # Platforms.
    platform: PlatformDistribution = dc.field(default_factory=PlatformDistribution)
    # Stairs.
    stairs: StairsDistribution = dc.field(default_factory=StairsDistribution)


@dc.dataclass
class WalkwayDistribution:
    """The walkway the features are cut into or stand on."""
    # Walkway width (m).
    width_m: float = 1.2
    # How far the walkway reaches behind the start (m).
    behind_start_m: float = 1.0
    # How far it reaches past the goal (m).
    beyond_goal_m: float = 1.0


@dc.dataclass
class PlacementDistribution:
    """Where the start and the goal lie."""
    # The start's x (m).
    start_x_m: float = 0.0
    # [min, max] of the start's y (m).
    start_y_m: typing.List[float] = _range(0.0, 0.0)
    # [min, max] of the start's heading (rad).
    start_yaw_rad: typing.List[float] = _range(0.0, 0.0)
    # [min, max] of the clear floor from the start to the first feature's near edge (m).
    run_up_m: typing.List[float] = _range(0.8, 1.2)
    # [min, max] of the distance along x from the last feature's far edge to the goal (m).
    goal_after_m: typing.List[float] = _range(0.4, 0.8)
    # [min, max] of the goal's y (m).
    goal_y_m: typing.List[float] = _range(0.0, 0.0)


@dc.dataclass
class TimeLimitRule:
    """A terrain's time limit: per_m_s times the start-to-goal distance, plus plus_s."""
    # Seconds per metre from the start to the goal (s/m).
    per_m_s: float = 3.0
    # Seconds added (s).
    plus_s: float = 4.0


@dc.dataclass
class BaseScenarioRef:
    """The scenario whose other sections every generated terrain copies."""
    # Its scenario file, relative to the distribution file; None: the packaged paper.yaml.
    file: typing.Optional[str] = None
    # Its name in that file.
    name: str = "flat"


@dc.dataclass
class TerrainDistribution:
    """A distribution of random terrains (docs/benchmark.md)."""
    # One line for people: what the suite is.
    description: str = ""
    # The features.
    features: FeaturesDistribution = dc.field(default_factory=FeaturesDistribution)
    # The walkway.
    walkway: WalkwayDistribution = dc.field(default_factory=WalkwayDistribution)
    # The start and the goal.
    placement: PlacementDistribution = dc.field(default_factory=PlacementDistribution)
    # The time limit.
    time_limit: TimeLimitRule = dc.field(default_factory=TimeLimitRule)
    # The scenario that gives every other section; None: the defaults (PlannerConfig's, ...).
    base: typing.Optional[BaseScenarioRef] = None


def default_distribution_file() -> str:
    """The packaged scenarios/random_terrain.yaml."""
    from quadstep import resource_path
    return resource_path("scenarios", "random_terrain.yaml")


def LoadTerrainDistribution(filename: typing.Optional[str] = None) -> TerrainDistribution:
    """Loads and validates a distribution file (default: scenarios/random_terrain.yaml).

    Raises:
        UsageError: a missing file, an unknown field, a value of the wrong type or out of
            range; the message names the file and the field.
    """
    filename = filename or default_distribution_file()
    if not os.path.isfile(filename):
        raise UsageError(f"{filename}: distribution file not found")
    return _load_distribution(filename, filename=filename)


def LoadTerrainDistributionFromString(text: str) -> TerrainDistribution:
    """Like LoadTerrainDistribution, from YAML text (for tests)."""
    return _load_distribution("<string>", data=text)


def _load_distribution(label: str, **source) -> TerrainDistribution:
    """Loads (strictly) and validates a distribution from `source` (yaml_load_typed's
    filename= or data=); errors name `label` and the field."""
    from pydrake.common.yaml import yaml_load_typed
    try:
        distribution = yaml_load_typed(schema=TerrainDistribution, defaults=TerrainDistribution(),
                                       allow_yaml_with_no_schema=False, **source)
    except Exception as e:
        raise UsageError(f"{label}: {_describe_yaml_error(e)}") from None
    problems = ValidateTerrainDistribution(distribution)
    if problems:
        raise UsageError(f"{label}: {problems[0]}")
    return distribution


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def ValidateTerrainDistribution(d: TerrainDistribution) -> typing.List[str]:
    """Every problem with a distribution's values, each naming its field; empty when valid."""
    problems = []

    def number(field, value, low=-math.inf, high=math.inf, low_open=False):
        ok = _number(value) and (value > low if low_open else value >= low) and value <= high
        if not ok:
            bound = (f" {'>' if low_open else '>='} {low}" if low > -math.inf else "") + (
                f" and <= {high}" if high < math.inf else "")
            problems.append(f"field '{field}' must be a number{bound}, got {value}")
        return ok

    def span(field, value, low=-math.inf, low_open=False, integer=False):
        kind = "integers" if integer else "numbers"
        if (len(value) != 2 or not all(_number(v) for v in value)
                or (integer and not all(isinstance(v, int) for v in value))):
            problems.append(f"field '{field}' must be [min, max], two {kind}, got {value}")
            return False
        if value[0] > value[1]:
            problems.append(f"field '{field}' must have min <= max, got {value}")
            return False
        bad = value[0] <= low if low_open else value[0] < low
        if bad:
            problems.append(f"field '{field}' must be {'>' if low_open else '>='} {low}, "
                            f"got {value}")
            return False
        return True

    features = d.features
    span("features.count", features.count, 1, integer=True)
    span("features.spacing_m", features.spacing_m, 0.0)
    for kind in FEATURE_KINDS:
        number(f"features.{kind}.probability", getattr(features, kind).probability, 0.0)
    if not problems and sum(getattr(features, k).probability for k in FEATURE_KINDS) <= 0:
        problems.append("fields 'features.*.probability' must not all be 0")
    gap, platform, stairs = features.gap, features.platform, features.stairs
    span("features.gap.width_m", gap.width_m, 0.0, low_open=True)
    number("features.gap.one_sided_probability", gap.one_sided_probability, 0.0, 1.0)
    span("features.platform.height_m", platform.height_m, 0.0, low_open=True)
    span("features.platform.length_m", platform.length_m, 0.0, low_open=True)
    span("features.stairs.riser_m", stairs.riser_m, 0.0, low_open=True)
    span("features.stairs.steps", stairs.steps, 1, integer=True)
    span("features.stairs.tread_m", stairs.tread_m, 0.0, low_open=True)
    span("features.stairs.landing_m", stairs.landing_m, 0.0, low_open=True)
    walkway = d.walkway
    width_ok = number("walkway.width_m", walkway.width_m, 0.0, low_open=True)
    # The walkway must hold the standing robot behind the start and past the goal.
    least = round(FOOT_REACH_M + START_MARGIN_M, 3)
    number("walkway.behind_start_m", walkway.behind_start_m, least)
    number("walkway.beyond_goal_m", walkway.beyond_goal_m, least)
    placement = d.placement
    number("placement.start_x_m", placement.start_x_m)
    if span("placement.start_yaw_rad", placement.start_yaw_rad, -math.pi):
        if placement.start_yaw_rad[1] > math.pi:
            problems.append(f"field 'placement.start_yaw_rad' must be within [-pi, pi], "
                            f"got {placement.start_yaw_rad}")
    span("placement.run_up_m", placement.run_up_m, least)
    span("placement.goal_after_m", placement.goal_after_m, 0.0)
    for field in ("start_y_m", "goal_y_m", "split_y"):
        value = gap.split_y_m if field == "split_y" else getattr(placement, field)
        name = "features.gap.split_y_m" if field == "split_y" else f"placement.{field}"
        if span(name, value) and width_ok:
            # The start's feet, the goal and a one-sided gap's split lie inside the walkway.
            half = walkway.width_m / 2 - (least if field == "start_y_m" else 0.0)
            if not (-half < value[0] and value[1] < half):
                problems.append(f"field '{name}' must lie within (-{half:g}, {half:g}) m, "
                                f"got {value}")
    number("time_limit.per_m_s", d.time_limit.per_m_s, 0.0)
    number("time_limit.plus_s", d.time_limit.plus_s, 0.0)
    if d.time_limit.per_m_s == 0 and d.time_limit.plus_s == 0:
        problems.append("fields 'time_limit.per_m_s' and 'time_limit.plus_s' must not both be 0")
    return problems


@dc.dataclass
class GeneratedTerrain:
    """One terrain of a suite: the scenario, and its features as the generator drew them."""
    # The terrain's seed.
    seed: int
    # Its scenario name.
    name: str
    # The scenario (a valid one).
    scenario: Scenario
    # The features as drawn: dicts with "kind" (gap, platform, stairs), "x_m" and the
    # kind's parameters (docs/benchmark.md).
    features: typing.List[dict]

    @property
    def widest_gap_m(self) -> typing.Optional[float]:
        widths = [f["width_m"] for f in self.features if f["kind"] == "gap"]
        return max(widths) if widths else None

    @property
    def highest_step_m(self) -> typing.Optional[float]:
        """The largest single level change: a platform's height or a staircase's riser."""
        steps = [f["height_m"] if f["kind"] == "platform" else f["riser_m"]
                 for f in self.features if f["kind"] != "gap"]
        return max(steps) if steps else None

    def summary(self) -> dict:
        """What the benchmark's JSON says about the terrain."""
        s = self.scenario
        return {"seed": self.seed, "name": self.name, "features": self.features,
                "widest_gap_m": self.widest_gap_m, "highest_step_m": self.highest_step_m,
                "start": [s.start.x, s.start.y, s.start.yaw], "goal": [s.goal.x, s.goal.y],
                "time_limit_s": s.time_limit}


def _rounded(value: float) -> float:
    return round(round(value / ROUND_M) * ROUND_M, 6)


def _uniform(rng, span) -> float:
    return float(rng.uniform(span[0], span[1])) if span[1] > span[0] else float(span[0])


def _integer(rng, span) -> int:
    return int(rng.integers(span[0], span[1] + 1))


def _draw_feature(rng, kind: str, x: float, features: FeaturesDistribution):
    """(scenario features, its record, its far edge x) of one feature of `kind` at `x`."""
    if kind == "gap":
        gap = features.gap
        width = _rounded(_uniform(rng, gap.width_m))
        record = {"kind": "gap", "x_m": x, "width_m": width, "side": "across",
                  "split_y_m": None}
        side = {}
        if rng.uniform() < gap.one_sided_probability:
            split = _rounded(_uniform(rng, gap.split_y_m))
            # The gap takes the floor to the left (y > split) or to the right of the split.
            left = bool(rng.uniform() < 0.5)
            side = dict(y_min=split) if left else dict(y_max=split)
            record.update(side="left" if left else "right", split_y_m=split)
        return [Gap(x=x, width=width, **side)], record, x + width
    if kind == "platform":
        platform = features.platform
        height = _rounded(_uniform(rng, platform.height_m))
        length = _rounded(_uniform(rng, platform.length_m))
        record = {"kind": "platform", "x_m": x, "length_m": length, "height_m": height}
        return [Step(x=x, length=length, height=height)], record, _rounded(x + length)
    stairs = features.stairs
    riser = _rounded(_uniform(rng, stairs.riser_m))
    steps = _integer(rng, stairs.steps)
    tread = _rounded(_uniform(rng, stairs.tread_m))
    landing = _rounded(_uniform(rng, stairs.landing_m))
    # Heights r, 2r, ..., (steps - 1) r up, the landing at steps * r, then down again.
    levels = list(range(1, steps)) + [steps] + list(range(steps - 1, 0, -1))
    blocks, edge = [], x
    for level in levels:
        length = landing if level == steps else tread
        blocks.append(Step(x=edge, length=length, height=_rounded(level * riser)))
        edge = _rounded(edge + length)
    record = {"kind": "stairs", "x_m": x, "steps": steps, "riser_m": riser, "tread_m": tread,
              "landing_m": landing, "length_m": _rounded(edge - x)}
    return blocks, record, edge


def _base_scenario(distribution: TerrainDistribution, folder: str) -> Scenario:
    if distribution.base is None:
        return Scenario()
    path = distribution.base.file
    if path is not None and not os.path.isabs(path):
        path = os.path.join(folder, path)
    return LoadScenario(path, distribution.base.name)


def GenerateTerrain(distribution: TerrainDistribution, seed: int, name: str, *,
                    base: typing.Optional[Scenario] = None,
                    distribution_folder: str = ".") -> GeneratedTerrain:
    """Draws terrain `seed` of the distribution as scenario `name`.

    Args:
        base: the scenario whose other sections the terrain copies (default: the
            distribution's `base`, its file relative to `distribution_folder`).

    Raises:
        UsageError: the drawn scenario is not valid (ValidateScenario's first problem).
    """
    if base is None:
        base = _base_scenario(distribution, distribution_folder)
    rng = np.random.default_rng(seed)
    placement, features = distribution.placement, distribution.features
    start = Pose2(x=float(placement.start_x_m), y=_rounded(_uniform(rng, placement.start_y_m)),
                  yaw=round(_uniform(rng, placement.start_yaw_rad), 4))
    kinds = [k for k in FEATURE_KINDS if getattr(features, k).probability > 0]
    weights = np.array([getattr(features, k).probability for k in kinds], dtype=float)
    x = _rounded(start.x + _uniform(rng, placement.run_up_m))
    scenario_features, records = [], []
    for i in range(_integer(rng, features.count)):
        if i > 0:
            x = _rounded(x + _uniform(rng, features.spacing_m))
        kind = kinds[int(rng.choice(len(kinds), p=weights / weights.sum()))]
        blocks, record, x = _draw_feature(rng, kind, x, features)
        scenario_features += blocks
        records.append(record)
    goal = Point2(x=_rounded(x + _uniform(rng, placement.goal_after_m)),
                  y=_rounded(_uniform(rng, placement.goal_y_m)))
    walkway = distribution.walkway
    x_min = _rounded(start.x - walkway.behind_start_m)
    terrain = Terrain(x_min=x_min, length=_rounded(goal.x + walkway.beyond_goal_m - x_min),
                      width=float(walkway.width_m), features=scenario_features)
    distance = math.hypot(goal.x - start.x, goal.y - start.y)
    time_limit = round(distribution.time_limit.per_m_s * distance
                       + distribution.time_limit.plus_s, 3)
    kinds_text = ", ".join(_describe(r) for r in records)
    scenario = dc.replace(base, description=f"Random terrain, seed {seed}: {kinds_text}.",
                          start=start, goal=goal, time_limit=time_limit, terrain=terrain)
    problems = ValidateScenario(scenario)
    if problems:
        raise UsageError(f"terrain seed {seed}: {problems[0]}")
    return GeneratedTerrain(seed=int(seed), name=name, scenario=scenario, features=records)


def _describe(record: dict) -> str:
    if record["kind"] == "gap":
        side = "" if record["side"] == "across" else (
            f" on the {record['side']} of y = {record['split_y_m']:g}")
        return f"a {100 * record['width_m']:.1f} cm gap{side} at x = {record['x_m']:g}"
    if record["kind"] == "platform":
        return (f"a {100 * record['height_m']:.1f} cm platform {record['length_m']:g} m long "
                f"at x = {record['x_m']:g}")
    return (f"stairs of {record['steps']} x {100 * record['riser_m']:.1f} cm risers up and "
            f"down at x = {record['x_m']:g}")


def StartFeet_W(scenario: Scenario) -> np.ndarray:
    """(4, 2) world xy of the standing robot's feet at the scenario's start."""
    start = scenario.start
    c, s = math.cos(start.yaw), math.sin(start.yaw)
    feet = STAND_FEET_B[:, :2] @ np.array([[c, s], [-s, c]])
    return feet + np.array([start.x, start.y])


def StartClearance(scenario: Scenario) -> float:
    """The least distance (m) from a foot's sphere at the start to a gap's or step's
    rectangle, or to the walkway's sides and near end."""
    feet = StartFeet_W(scenario)
    terrain = scenario.terrain
    half = terrain.width / 2
    clearance = min(float(np.min(half - np.abs(feet[:, 1]))),
                    float(np.min(feet[:, 0] - terrain.x_min))) - FOOT_RADIUS_M
    for feature in terrain.features:
        if not isinstance(feature, (Gap, Step)):
            continue
        extent = feature.width if isinstance(feature, Gap) else feature.length
        y0 = -half if feature.y_min is None else max(feature.y_min, -half)
        y1 = half if feature.y_max is None else min(feature.y_max, half)
        dx = np.maximum(np.maximum(feature.x - feet[:, 0], feet[:, 0] - feature.x - extent), 0)
        dy = np.maximum(np.maximum(y0 - feet[:, 1], feet[:, 1] - y1), 0)
        clearance = min(clearance, float(np.min(np.hypot(dx, dy))) - FOOT_RADIUS_M)
    return clearance


def TerrainSuite(distribution: TerrainDistribution, seeds: typing.Iterable[int], tag: str, *,
                 distribution_folder: str = ".") -> typing.List[GeneratedTerrain]:
    """The terrains of `seeds`, named `<tag>_<seed>`, each with the base loaded once."""
    base = _base_scenario(distribution, distribution_folder)
    return [GenerateTerrain(distribution, seed, f"{tag}_{seed}", base=base) for seed in seeds]
