"""Property-based fuzzing of the planner core and the scenario loader (issue 15, item 9).

The strategies (Hypothesis) draw planning problems that the closed loop never shows:
costmaps that are all unsafe, all unknown or full of NaN heights, grids of 1 x 1 cells
and of a million, starts on unknown cells or off the map, goals under the robot or 100 m
away, random robot states, and model sets whose coefficients are the committed ones
(models/motion/surrogate, any variant) perturbed by up to 10 %. For each problem,

- the search raises nothing;
- the first command of the plan is the stop command (an empty plan), or both of its
  predicted swing footholds are known, safe cells of the costmap, and they are where the
  motion models put them from the start (without the terrain correction);
- the planning time is bounded by the time budget plus a slack (SLACK_S).

The scenario loader gets random YAML documents (fields of every section with values of
every kind, unknown fields and tags); it must return a scenario that ValidateScenario
accepts or raise a one-line UsageError, nothing else.

tests/test_fuzz.py runs a small profile of both (PROFILE_CI examples each, a few seconds).
This script runs the benchmark: N planning problems (default 10,000) and N / 10 scenario
documents, and writes results/fuzz_planner.md and .json:

    .venv/bin/python analysis/fuzz_planner.py            # 10,000 cases, seed 0
    .venv/bin/python analysis/fuzz_planner.py --cases 500 --seed 3 --out /tmp/fuzz
"""

import argparse
import dataclasses as dc
import json
import math
import os
import platform
import sys
import time
import traceback

import numpy as np
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import seed as hypothesis_seed
from hypothesis import strategies as st

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

from quadstep.errors import UsageError  # noqa: E402
from quadstep.motion_models import MotionModelSet  # noqa: E402
from quadstep.motion_models.foothold_error import FootholdErrorModel  # noqa: E402
from quadstep.motion_models.terrain import TerrainCorrection  # noqa: E402
from quadstep.perception.costmap import build_costmap, distance_to_unsafe_m  # noqa: E402
from quadstep.perception.grid import ElevationGrid, FootCostmap, GridGeometry  # noqa: E402
from quadstep.planning import DIAGONAL_FEET, PlannerState  # noqa: E402
from quadstep.planning.astar import AStarPlanner  # noqa: E402
from quadstep.scenario import (CostmapConfig, FootholdRulesConfig, PlannerConfig,  # noqa: E402
                               Scenario, ValidateScenario, LoadScenarioFromString)
from quadstep.validation import SectionProblems  # noqa: E402

MODEL_SET = os.path.join(ROOT, "models", "motion", "surrogate")
# The planning time may exceed the budget by this much: the search checks its deadline
# between expansions, and the machine is shared (the report gives the worst overrun).
SLACK_S = 0.050
# Examples per property in the test suite's profile.
PROFILE_CI = 150
# Feet relative to the CoM (FL, FR, RL, RR) at stance, about Aliengo's (m).
NOMINAL_FEET = np.array([[0.24, 0.13], [0.24, -0.13], [-0.24, 0.13], [-0.24, -0.13]])
VARIANTS = ("full", "no_history", "no_feet", "poly2")


# ---- Model sets ------------------------------------------------------------------------

_BASE = {}


def _base_specs(variant):
    """The committed model set's specs of one variant (read once)."""
    if variant not in _BASE:
        specs = {}
        for name in ("cdm", "fdm", "cvm"):
            with open(os.path.join(MODEL_SET, f"{name}.json")) as f:
                specs[name] = json.load(f)["variants"][variant]
        _BASE[variant] = (specs, FootholdErrorModel.load(MODEL_SET),
                          TerrainCorrection.load(MODEL_SET))
    return _BASE[variant]


def perturbed_models(variant, seed, scale):
    """The committed `variant` with every coefficient and intercept scaled by 1 + e,
    e ~ N(0, scale) clipped to +-2 scale: within the fitted range."""
    specs, foothold_error, terrain = _base_specs(variant)
    rng = np.random.default_rng(seed)
    def perturb(spec):
        spec = dict(spec)
        for key in ("coef", "intercept"):
            values = np.asarray(spec[key], float)
            factor = 1.0 + np.clip(rng.normal(0.0, scale, values.shape), -2 * scale, 2 * scale)
            spec[key] = (values * factor).tolist()
        return spec

    perturbed = {}
    for name, spec in specs.items():
        if spec.get("kind") == "per_diagonal":   # each diagonal's model perturbed
            perturbed[name] = dict(spec, diagonals=[perturb(part) for part in spec["diagonals"]])
        else:
            perturbed[name] = perturb(spec)
    models = MotionModelSet(perturbed, variant)
    models.foothold_error = foothold_error
    return models, terrain


@st.composite
def model_sets(draw):
    variant = draw(st.sampled_from(VARIANTS))
    scale = draw(st.sampled_from([0.0, 0.02, 0.05, 0.1]))
    return variant, draw(st.integers(0, 2**32 - 1)), scale


# ---- Costmaps --------------------------------------------------------------------------

# Half of them a robot can walk on (flat, blocks, low noise, gaps, unknown rectangles),
# half adversarial (NaN everywhere or in most cells, all unsafe, a random unsafe mask,
# unknown cells under the start's feet).
COSTMAP_KINDS = ("flat", "flat", "blocks", "noise", "gaps", "gaps", "nan_rectangles",
                 "nan_cells", "all_nan", "all_unsafe", "random_unsafe", "unknown_start")
# (nx, ny) families besides the usual window (1.5-6 m by 1-4 m at the drawn resolution):
# tiny, long and thin, and huge (one in about 40 cases).
ODD_SHAPES = st.one_of(
    st.tuples(st.integers(1, 4), st.integers(1, 4)),
    st.tuples(st.integers(1, 3), st.integers(50, 400)),
    st.tuples(st.integers(50, 400), st.integers(1, 3)),
)


@dc.dataclass(frozen=True)
class CostmapCase:
    kind: str
    shape: tuple
    resolution: float
    origin: tuple          # world xy of cell (0, 0)'s centre
    seed: int
    start_xy: tuple = (0.0, 0.0)


@st.composite
def costmap_cases(draw, near_xy=(0.0, 0.0)):
    resolution = draw(st.sampled_from([0.02, 0.01, 0.02, 0.005, 0.02, 0.05, 0.2]))
    # (Hypothesis favours the simplest value, 0, so the common case is 0.)
    family = draw(st.integers(0, 39))
    if family == 39:
        shape = (draw(st.integers(700, 1000)), draw(st.integers(700, 1000)))
    elif family >= 32:
        shape = draw(ODD_SHAPES)
    else:
        shape = (min(600, max(1, round(draw(st.floats(1.5, 6.0)) / resolution))),
                 min(400, max(1, round(draw(st.floats(1.0, 4.0)) / resolution))))
    # The window around the start, the start anywhere in it or off it.
    wide = draw(st.integers(0, 3)) == 3
    fx, fy = (draw(st.floats(-0.3, 1.3)), draw(st.floats(-0.3, 1.3))) if wide else (
        draw(st.floats(0.2, 0.8)), draw(st.floats(0.2, 0.8)))
    origin = (near_xy[0] - fx * shape[0] * resolution, near_xy[1] - fy * shape[1] * resolution)
    return CostmapCase(draw(st.sampled_from(COSTMAP_KINDS)), shape, resolution, origin,
                       draw(st.integers(0, 2**32 - 1)), tuple(near_xy))


def make_costmap(case: CostmapCase) -> FootCostmap:
    """A FootCostmap of the case: through build_costmap (heights, NaN = unknown) or, for
    the unsafe-mask kinds, straight from a mask (unknown cells stay unsafe)."""
    rng = np.random.default_rng(case.seed)
    geometry = GridGeometry(case.origin, case.resolution, case.shape)
    nx, ny = case.shape
    height = np.zeros((nx, ny))
    if case.kind == "blocks":
        for _ in range(rng.integers(1, 8)):
            x0, y0 = rng.integers(0, nx), rng.integers(0, ny)
            height[x0:x0 + rng.integers(1, nx + 1), y0:y0 + rng.integers(1, ny + 1)] = \
                rng.uniform(-0.3, 0.2)
    elif case.kind == "noise":
        height = rng.normal(0.0, rng.choice([0.001, 0.003, 0.01, 0.05]), (nx, ny))
    elif case.kind == "nan_cells":
        height[rng.random((nx, ny)) < rng.uniform(0.05, 0.9)] = np.nan
    elif case.kind == "nan_rectangles":
        for _ in range(rng.integers(1, 6)):
            x0, y0 = rng.integers(0, nx), rng.integers(0, ny)
            height[x0:x0 + rng.integers(1, max(2, nx // 3)),
                   y0:y0 + rng.integers(1, max(2, ny // 3))] = np.nan
    elif case.kind == "all_nan":
        height[:] = np.nan
    elif case.kind == "gaps":
        for _ in range(rng.integers(1, 5)):
            x0 = rng.integers(0, nx)
            height[x0:x0 + rng.integers(1, max(2, nx // 8))] = np.nan if rng.random() < 0.5 \
                else -0.3
    elif case.kind == "unknown_start":
        centres = geometry.cell_centers()
        radius = rng.uniform(0.05, 0.5)
        height[np.hypot(centres[..., 0] - case.start_xy[0],
                        centres[..., 1] - case.start_xy[1]) < radius] = np.nan
    if case.kind in ("all_unsafe", "random_unsafe"):
        unsafe = (np.ones((nx, ny), bool) if case.kind == "all_unsafe"
                  else rng.random((nx, ny)) < rng.uniform(0.01, 0.6))
        height[rng.random((nx, ny)) < 0.1] = np.nan
        known = np.isfinite(height)
        unsafe |= ~known
        return FootCostmap(geometry, height, known, unsafe,
                           distance_to_unsafe_m(unsafe, case.resolution))
    variance = np.where(np.isfinite(height), 1e-4, np.inf)
    return build_costmap(ElevationGrid(geometry, height, variance), CostmapConfig())


# ---- Robot states, goals and planner settings ------------------------------------------

def _vector(draw, bounds):
    return [draw(st.floats(-b, b, allow_nan=False)) for b in bounds]


@st.composite
def start_states(draw):
    """A state at a touchdown within the models' fitted range: a command within the
    command range, the CoM velocities and the previous command near it (the data
    collection's steps and holds), feet within 0.06 m of stance."""
    x, y = draw(st.floats(-5, 5)), draw(st.floats(-5, 5))
    yaw = draw(st.floats(-math.pi, math.pi))
    feet = NOMINAL_FEET + np.array([_vector(draw, (0.06, 0.04)) for _ in range(4)])
    turning = draw(st.booleans())
    v_ref = np.array([draw(st.floats(-0.3, 1.0)),
                      draw(st.floats(-0.3, 0.3)) if turning else 0.0,
                      draw(st.floats(-0.6, 0.6)) if turning else 0.0])
    near = lambda v, spread: v + np.array(_vector(draw, spread))  # noqa: E731
    v_ref_prev = near(v_ref, (0.2, 0.05, 0.1))
    v_com = near(v_ref, (0.15, 0.05, 0.1))
    v_prev = near(v_ref_prev, (0.15, 0.05, 0.1))
    return PlannerState.from_feet_rel_B(
        [x, y], yaw, feet, v_com_B=v_com, v_com_prev_B=v_prev, v_ref=v_ref,
        v_ref_prev=v_ref_prev, next_swing_diagonal=draw(st.integers(0, 1)))


@st.composite
def goals(draw, start):
    kind = draw(st.sampled_from(["ahead", "ahead", "ahead", "near", "far", "at_start",
                                 "very_far"]))
    if kind == "at_start":
        return tuple(start.p_com_W)
    if kind == "ahead":
        distance, bearing = draw(st.floats(0.3, 5.0)), start.yaw + draw(st.floats(-0.5, 0.5))
        return (start.p_com_W[0] + distance * math.cos(bearing),
                start.p_com_W[1] + distance * math.sin(bearing))
    low, high = {"near": (0.05, 1.0), "far": (1.0, 6.0), "very_far": (50.0, 100.0)}[kind]
    distance, bearing = draw(st.floats(low, high)), draw(st.floats(-math.pi, math.pi))
    return (start.p_com_W[0] + distance * math.cos(bearing),
            start.p_com_W[1] + distance * math.sin(bearing))


@st.composite
def planner_configs(draw):
    """A PlannerConfig that the scenario's validation accepts (validation.FIELD_RULES)."""
    low = draw(st.sampled_from([-0.3, -0.2, 0.0, 0.0, 0.2]))
    high = draw(st.sampled_from([0.3, 0.6, 1.0, 1.0]))
    step = draw(st.sampled_from([0.05, 0.1, 0.1, 0.2, 0.5]))
    lateral = draw(st.sampled_from([[], [], [-0.1, 0.1], [-0.3, -0.1, 0.1, 0.3]]))
    yaw = draw(st.sampled_from([[], [], [-0.1, 0.1], [-0.6, -0.2, 0.2, 0.6]]))
    rules = FootholdRulesConfig(
        max_foot_height_change_m=draw(st.sampled_from([math.inf, 0.05, 0.2])),
        clearance_per_speed_change_s=draw(st.sampled_from([0.0, 0.05])),
        step_up_height_m=draw(st.sampled_from([0.0, 0.03])),
        step_up_margin_m=draw(st.sampled_from([0.0, 0.05])),
        step_up_margin_feet=draw(st.sampled_from(["both", "any"])),
        level_change_max_speed_change_mps=draw(st.sampled_from([math.inf, 0.0, 0.7])),
        error_margin_sigmas=draw(st.sampled_from([0.0, 0.0, 1.0, 3.0])))
    config = PlannerConfig(
        horizon=draw(st.one_of(st.integers(1, 9), st.just(20))),
        forward_speed_min_mps=low, forward_speed_max_mps=high, forward_speed_step_mps=step,
        lateral_speeds_mps=lateral, yaw_rates_radps=yaw,
        limit_start_from_rest=draw(st.booleans()),
        reverse_max_speed_mps=draw(st.sampled_from([0.0, 0.3, 2.0])),
        com_resolution_m=draw(st.sampled_from([0.001, 0.01, 0.05])),
        yaw_resolution_rad=draw(st.sampled_from([0.0, 0.0, 0.02, 0.5])),
        min_foot_clearance_m=draw(st.sampled_from([0.0, 0.02, 0.05, 0.1])),
        foothold_rules=rules,
        step_cost=draw(st.sampled_from([0.0, 1.0])),
        goal_weight_per_m=draw(st.sampled_from([0.0, 1.0, 100.0])),
        foot_weight_per_m=draw(st.sampled_from([0.0, 5.0])),
        heading_weight_per_rad=draw(st.sampled_from([0.0, 20.0])),
        heading_ramp_m=draw(st.sampled_from([0.0, 0.5])),
        steer_cost=draw(st.sampled_from([0.0, 0.3])),
        time_budget_s=draw(st.sampled_from([1e-4, 0.002, 0.008, 0.008, 0.03])),
        goal_lateral_tolerance_m=draw(st.sampled_from([None, 0.0, 0.2, math.inf])))
    # The planner's promise holds for the settings that a scenario may have.
    assume(not SectionProblems(config, "planner"))
    return config


@dc.dataclass(frozen=True)
class PlanningCase:
    start: PlannerState
    goal: tuple
    config: PlannerConfig
    costmap: CostmapCase
    models: tuple            # (variant, seed, scale)
    terrain_correction: bool
    goal_tolerance_m: float
    d_max_m: float


@st.composite
def planning_cases(draw):
    start = draw(start_states())
    return PlanningCase(
        start=start, goal=draw(goals(start)), config=draw(planner_configs()),
        costmap=draw(costmap_cases(near_xy=tuple(start.p_com_W))), models=draw(model_sets()),
        terrain_correction=draw(st.booleans()),
        goal_tolerance_m=draw(st.sampled_from([0.01, 0.05, 0.3])),
        d_max_m=draw(st.sampled_from([0.05, 0.12, 0.3])))


# ---- The properties ---------------------------------------------------------------------

def predicted_first_footholds(models, start, command):
    """Where the models put the first step's swing feet from `start` under `command`."""
    z = np.concatenate([start.v_com_B, start.v_com_prev_B, np.zeros(3), start.v_ref,
                        start.feet_rel_B])
    y = models.predict_actions(z, np.asarray(command, float).reshape(1, 3),
                               swing_diagonal=start.next_swing_diagonal)[0]
    c, s = math.cos(start.yaw), math.sin(start.yaw)
    feet = start.feet_W[DIAGONAL_FEET[start.next_swing_diagonal]]
    return feet + np.array([c * y[3] - s * y[4], s * y[3] + c * y[4]])


def run_case(case: PlanningCase) -> dict:
    """One planning problem: its outcome, and every property it breaks (a list of text)."""
    models, terrain = perturbed_models(*case.models)
    costmap = make_costmap(case.costmap)
    planner = AStarPlanner(models, case.config, goal_tolerance_m=case.goal_tolerance_m,
                           d_max_m=case.d_max_m,
                           terrain=terrain if case.terrain_correction else None)
    t0 = time.perf_counter()
    plan = planner.plan(case.start, case.goal, costmap)
    elapsed_s = time.perf_counter() - t0
    return {"status": plan.status, "depth": plan.depth, "elapsed_s": elapsed_s,
            "budget_s": case.config.time_budget_s, "cells": int(np.prod(case.costmap.shape)),
            "costmap_kind": case.costmap.kind,
            "broken": plan_problems(plan, case, models, costmap, elapsed_s)}


def plan_problems(plan, case, models, costmap, elapsed_s) -> list:
    """The properties that `plan`, found for `case` in `elapsed_s`, breaks (text each)."""
    broken = []
    if plan.depth == 0:
        if np.any(plan.first_command != 0.0):
            broken.append(f"empty plan whose first command is {plan.first_command}")
    else:
        footholds = np.asarray(plan.footholds_W[0])
        query = costmap.query(footholds)
        if not np.all(query.known & ~query.unsafe):
            broken.append(f"first command {plan.commands[0].tolist()} lands on unsafe or "
                          f"unknown cells at {footholds.tolist()}")
        if not case.terrain_correction:
            expected = predicted_first_footholds(models, case.start, plan.commands[0])
            if not np.allclose(footholds, expected, atol=1e-9):
                broken.append(f"first footholds {footholds.tolist()} are not the models' "
                              f"{expected.tolist()}")
    budget_s = case.config.time_budget_s
    if elapsed_s > budget_s + SLACK_S:
        broken.append(f"planning took {elapsed_s * 1e3:.1f} ms for a budget of "
                      f"{budget_s * 1e3:.1f} ms")
    return broken


# ---- Scenario documents -----------------------------------------------------------------

def _schema_paths():
    """Every leaf field path of a Scenario, and the Scenario's default value there."""
    paths = []

    def walk(obj, prefix):
        for field in dc.fields(obj):
            value = getattr(obj, field.name)
            if dc.is_dataclass(value):
                walk(value, f"{prefix}{field.name}.")
            else:
                paths.append(f"{prefix}{field.name}")
    walk(Scenario(), "")
    return paths


SCENARIO_PATHS = _schema_paths()
SCALARS = st.one_of(
    st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, -1, 0.0, 1e-9, 1e9, "five", "", "full", "both", "point", True,
                     False, None]),
    st.lists(st.floats(-5, 5), max_size=7))
FEATURE_TEXTS = st.sampled_from([
    "!Gap {x: 1.0, width: 0.1}", "!Step {x: 2.0, length: 0.3, height: 0.05}",
    "!Box {center: [1, 0, 0.02], size: [0.2, 0.2, 0.04]}", "!Hole {x: 1.0}",
    "!Gap {x: 1.0, width: -1}", "!Step {x: .nan}", "!Box {size: [1, 2]}", "{x: 3}", "3",
    "!Gap {x: 1.0, y_min: 0.5, y_max: -0.5}", "!Gap {wdith: 0.1}", "[1, 2]"])


def _yaml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, float):
        return ".nan" if math.isnan(value) else (".inf" if value == math.inf else
                                                 "-.inf" if value == -math.inf else repr(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(map(_yaml_value, value)) + "]"
    return str(value)


@st.composite
def scenario_documents(draw):
    """A scenario file's text: random fields of every section with values of any kind,
    sometimes an unknown field, a feature list, or a section that is not a mapping."""
    tree = {}
    for path in draw(st.lists(st.sampled_from(SCENARIO_PATHS), max_size=6)):
        *sections, leaf = path.split(".")
        target = tree
        for name in sections:
            target = target.setdefault(name, {})
            if not isinstance(target, dict):
                break
        else:
            target[leaf] = _yaml_value(draw(SCALARS))
    if draw(st.booleans()):
        tree.setdefault("terrain", {})
        if isinstance(tree["terrain"], dict):
            tree["terrain"]["features"] = "[" + ", ".join(
                draw(st.lists(FEATURE_TEXTS, max_size=4))) + "]"
    if draw(st.integers(0, 9)) == 0:
        tree[draw(st.sampled_from(["planner", "camera", "wdith"]))] = _yaml_value(draw(SCALARS))

    def text(node):
        if isinstance(node, dict):
            return "{" + ", ".join(f"{k}: {text(v)}" for k, v in node.items()) + "}"
        return node
    return f"fuzz: {text(tree)}\n"


def load_document(text: str) -> dict:
    """The loader on one document: a valid scenario or a one-line UsageError, else broken."""
    try:
        scenario = LoadScenarioFromString(text, "fuzz")
    except UsageError as e:
        message = str(e)
        return {"outcome": "refused", "message": message,
                "broken": [] if "\n" not in message and message else
                [f"a UsageError of {len(message.splitlines())} lines: {message!r}"]}
    problems = ValidateScenario(scenario)
    return {"outcome": "loaded", "message": "",
            "broken": [f"loaded with problems {problems}"] if problems else []}


# ---- The benchmark ----------------------------------------------------------------------

def collect(strategy, function, cases, seed):
    """function(example) on `cases` examples of `strategy` (Hypothesis, seeded, no
    database, no shrinking); every outcome, with crashes recorded, not raised."""
    outcomes = []

    @hypothesis_seed(seed)
    @settings(max_examples=cases, database=None, deadline=None, derandomize=False,
              suppress_health_check=list(HealthCheck), phases=[Phase.generate])
    @given(strategy)
    def run(example):
        try:
            outcome = function(example)
        except Exception as e:
            outcome = {"broken": [f"crash: {type(e).__name__}: {e}"],
                       "traceback": traceback.format_exc(), "example": repr(example)[:4000]}
        if outcome["broken"] and "example" not in outcome:
            outcome["example"] = repr(example)[:4000]
        outcomes.append(outcome)
    run()
    return outcomes


def summarise(planning, loading, seed, wall_s):
    crashes = [o for o in planning if any(b.startswith("crash") for b in o["broken"])]
    unsafe = [o for o in planning if any("unsafe" in b or "not the models'" in b
                                         for b in o["broken"])]
    slow = [o for o in planning if any(b.startswith("planning took") for b in o["broken"])]
    timed = [o for o in planning if "elapsed_s" in o]
    worst = max(timed, key=lambda o: o["elapsed_s"])
    overrun = max(timed, key=lambda o: o["elapsed_s"] - o["budget_s"])
    statuses, kinds = {}, {}
    for o in timed:
        statuses[o["status"]] = statuses.get(o["status"], 0) + 1
        kinds[o["costmap_kind"]] = kinds.get(o["costmap_kind"], 0) + 1
    load_broken = [o for o in loading if o["broken"]]
    return {
        "seed": seed, "cases": len(planning), "crashes": len(crashes),
        "unsafe_first_commands": len(unsafe), "over_budget_plus_slack": len(slow),
        "slack_ms": SLACK_S * 1e3,
        "worst_planning_time_ms": worst["elapsed_s"] * 1e3,
        "worst_planning_time_budget_ms": worst["budget_s"] * 1e3,
        "worst_overrun_ms": (overrun["elapsed_s"] - overrun["budget_s"]) * 1e3,
        "worst_overrun_budget_ms": overrun["budget_s"] * 1e3,
        "planning_time_ms_p99": float(np.percentile([o["elapsed_s"] for o in timed], 99) * 1e3),
        "empty_plans": sum(o["depth"] == 0 for o in timed),
        "statuses": dict(sorted(statuses.items())), "costmap_kinds": dict(sorted(kinds.items())),
        "largest_grid_cells": max(o["cells"] for o in timed),
        "scenario_documents": len(loading),
        "scenario_documents_loaded": sum(o.get("outcome") == "loaded" for o in loading),
        "scenario_documents_refused": sum(o.get("outcome") == "refused" for o in loading),
        "scenario_loader_broken": len(load_broken),
        "failures": [{k: o[k] for k in ("broken", "example") if k in o}
                     for o in (crashes + unsafe + slow + load_broken)[:20]],
        "wall_time_s": wall_s, "machine": platform.platform(),
    }


def markdown(summary, command) -> str:
    s = summary
    lines = [
        "# Fuzzing the planner core and the scenario loader",
        "",
        f"Produced by `{command}` (analysis/fuzz_planner.py; Hypothesis strategies shared "
        f"with tests/test_fuzz.py, which runs {PROFILE_CI} examples of each in CI).",
        "",
        "Each case is a random planning problem: a costmap (flat, blocks, noise, gaps, "
        "unknown rectangles, unknown cells, all unknown, all unsafe, a random unsafe mask, "
        "unknown cells under the start; 1 x 1 to 1000 x 1000 cells), a "
        "start anywhere on, off or at the edge of it (unknown cells too), a goal at the "
        "start, near, far or 100 m away, a robot state at a touchdown near a command of the "
        "command range, a PlannerConfig that validation accepts, and the "
        "committed surrogate model set (full, no_history, no_feet or poly2) with every "
        "coefficient perturbed by up to 10 %, with and without its terrain correction.",
        "",
        "| property | result |",
        "| --- | --- |",
        f"| planning cases | {s['cases']} |",
        f"| crashes (goal 0) | {s['crashes']} |",
        f"| unsafe first commands (goal 0): a first step onto an unsafe or unknown cell, or "
        f"footholds other than the models' | {s['unsafe_first_commands']} |",
        f"| worst planning time | {s['worst_planning_time_ms']:.1f} ms (budget "
        f"{s['worst_planning_time_budget_ms']:.1f} ms) |",
        f"| worst time beyond the budget | {s['worst_overrun_ms']:.1f} ms (budget "
        f"{s['worst_overrun_budget_ms']:.1f} ms) |",
        f"| cases beyond budget + {s['slack_ms']:.0f} ms | {s['over_budget_plus_slack']} |",
        f"| planning time p99 | {s['planning_time_ms_p99']:.2f} ms |",
        f"| empty plans (the stop command) | {s['empty_plans']} |",
        f"| largest grid | {s['largest_grid_cells']} cells |",
        f"| plan statuses | {', '.join(f'{k} {v}' for k, v in s['statuses'].items())} |",
        f"| costmap kinds | {', '.join(f'{k} {v}' for k, v in s['costmap_kinds'].items())} |",
        f"| scenario documents | {s['scenario_documents']}: {s['scenario_documents_loaded']} "
        f"loaded and valid, {s['scenario_documents_refused']} refused with a one-line "
        f"error, {s['scenario_loader_broken']} otherwise (goal 0) |",
        "",
        f"Wall time {s['wall_time_s']:.0f} s on {s['machine']} (2 shared cores).",
    ]
    if s["failures"]:
        lines += ["", "## Failures (first 20)", ""]
        lines += [f"- {'; '.join(f['broken'])}" for f in s["failures"]]
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_000, help="planning cases (default 10000)")
    parser.add_argument("--seed", type=int, default=0, help="Hypothesis seed (default 0)")
    parser.add_argument("--out", default=os.path.join(HERE, "results", "fuzz_planner"),
                        help="output path without extension (default results/fuzz_planner)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    planning = collect(planning_cases(), run_case, args.cases, args.seed)
    loading = collect(scenario_documents(), load_document, max(1, args.cases // 10), args.seed)
    summary = summarise(planning, loading, args.seed, time.perf_counter() - t0)
    command = "python analysis/fuzz_planner.py" + "".join(
        f" {a}" for a in (argv if argv is not None else sys.argv[1:]))
    with open(args.out + ".json", "w") as f:
        json.dump(summary, f, indent=1, allow_nan=False)
        f.write("\n")
    with open(args.out + ".md", "w") as f:
        f.write(markdown(summary, command))
    print(markdown(summary, command))
    return 0 if not (summary["crashes"] or summary["unsafe_first_commands"]
                     or summary["scenario_loader_broken"]) else 1


if __name__ == "__main__":
    sys.exit(main())
