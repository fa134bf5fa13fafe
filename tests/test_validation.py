"""Validation (quadstep/validation.py): every field's rule, the relations, the YAML's kinds,
the start and goal on the floor, the numeric flags, and model sets with bad content.

BAD_VALUES holds, per field path, a value of the right kind that its rule must refuse:
written here, apart from the rules, so that each case fails if its rule is removed or
loosened past the value."""

import dataclasses as dc
import json
import math
import shutil

import pytest

from quadstep import resource_path
from quadstep.errors import UsageError
from quadstep.scenario import LoadScenarioFromString, Scenario, ValidateScenario
from quadstep.validation import FEATURE_RULES, FIELD_RULES, ArgumentProblems, SectionProblems

BAD_VALUES = {
    "start.x": ".nan", "start.y": ".inf", "start.yaw": "7.0",
    "goal.x": ".nan", "goal.y": "-.inf", "goal_tolerance": "0", "time_limit": "-1",
    "terrain.x_min": ".nan", "terrain.length": "0", "terrain.width": "-1.2",
    "terrain.open_ground": None,
    "plant.time_step": "0", "plant.contact_model": "soft",
    "plant.discrete_contact_approximation": "fast", "plant.friction": "0",
    "plant.joint_kp": "-1", "plant.joint_kd": ".nan",
    "controller.stand_height": "0", "controller.control_period_s": "0",
    "controller.swing_duration_s": "0", "controller.full_stance_duration_s": "-0.01",
    "controller.max_swing_extension_s": "-1", "controller.late_descent_speed_mps": "-0.5", "controller.swing_clearance_m": "0",
    "controller.swing_target_below_ground_m": "1.0", "controller.raibert_gain_s": "-0.1",
    "controller.raibert_feedforward_s": "-0.1", "controller.foothold_offset_m": "[0.0, 0.5, 0.0]",
    "controller.foothold_offset_per_speed_s": "[0.0, .nan, 0.0]", "controller.stance_length_offset_m": "0.2",
    "controller.forward_gain_speeds_mps": "[0.1, -1.0]", "controller.forward_gain_values": "[0.9, 3.0]",
    "controller.touchdown_force_n": "-1", "controller.response_model": None,
    "controller.response_time_constant_s": "0",
    "controller.response_acceleration_limit": "[3.0, 0.0, 3.0]",
    "controller.command_gain": "[1.0, -1.0, 1.0]", "controller.command_lower": "[-0.5, .nan, -0.6]",
    "controller.command_upper": "[1.0, 0.3]", "controller.position_kp": "-40",
    "controller.acceleration_feedforward": "1.5", "controller.velocity_kd": "-1",
    "controller.position_error_limit_m": "0", "controller.height_kp": "-1",
    "controller.height_kd": ".nan", "controller.orientation_kp": "-1",
    "controller.orientation_kd": "-1", "controller.rotational_weight": "-1",
    "controller.force_regularisation": "-1e-4", "controller.friction_coefficient": "0",
    "controller.min_normal_force_n": "-25", "controller.force_distribution_bounded": None,
    "controller.force_distribution_friction_cone": None,
    "sensing.velocity_noise_std": "-0.1", "sensing.position_noise_std": ".nan",
    "sensing.liftoff_force_n": "-5", "sensing.touchdown_force_n": "-10",
    "sensing.stance_hold_s": "-0.01", "sensing.sensing_period_s": "0", "sensing.noise_seed": "-1",
    "camera.width": "0", "camera.height": "0", "camera.fov_y": "3.2", "camera.rate_hz": "0",
    "camera.pitch": "2.0", "camera.mount_xyz": "[0.3, 0.0]", "camera.depth_range": "[0.0, 4.0]",
    "camera.depth_noise_coefficient": "-1",
    "elevation_map.resolution": "0", "elevation_map.length_x": "0",
    "elevation_map.length_y": "-2", "elevation_map.forward_offset": ".nan",
    "elevation_map.lattice_offset": "1.0", "elevation_map.point_noise_floor": "0",
    "elevation_map.mahalanobis_threshold": "0", "elevation_map.fuse_within": "-0.02",
    "elevation_map.multi_height_noise": "-1", "elevation_map.top_surface_band": "-0.03",
    "elevation_map.min_variance": "0", "elevation_map.points_per_cell": "-3",
    "elevation_map.self_filter_box": "[-0.6, 0.6, -0.3, 0.3, -0.6]",
    "elevation_map.view_min_points": "-0.5", "elevation_map.view_reference_radius": "-0.06",
    "elevation_map.view_needs_known_neighbour": None, "elevation_map.floor_below_trunk": "-0.38",
    "elevation_map.footprint_box": "[-0.5, 0.55, -0.35]",
    "elevation_map.footprint_variance": "0", "elevation_map.truth_subsamples": "0",
    "costmap.gradient_threshold": "0", "costmap.d_max": "0",
    "costmap.neighbourhood_radius_cells": "-1", "costmap.hole_depth": "0",
    "costmap.hole_radius": "-0.2", "costmap.fill_min_known_neighbours": "0",
    "planner.horizon": "0", "planner.model_variant": "cubic",
    "planner.forward_speed_min_mps": "-5", "planner.forward_speed_max_mps": "5",
    "planner.forward_speed_step_mps": "0", "planner.lateral_speeds_mps": "[0.2, .nan]",
    "planner.yaw_rates_radps": "[9.0]", "planner.terrain_correction": None,
    "planner.attitude_correction": None,
    "planner.start_correction": None,
    "planner.limit_start_from_rest": None, "planner.reverse_max_speed_mps": "-0.1",
    "planner.com_resolution_m": "0", "planner.yaw_resolution_rad": "-0.1",
    "planner.min_foot_clearance_m": "-0.05",
    "planner.foothold_rules.max_foot_height_change_m": "-1",
    "planner.foothold_rules.clearance_per_speed_change_s": "-1",
    "planner.foothold_rules.step_up_height_m": "-0.03",
    "planner.foothold_rules.step_up_margin_m": "-0.05",
    "planner.foothold_rules.step_up_margin_feet": "rear",
    "planner.foothold_rules.level_change_max_speed_change_mps": "-0.7",
    "planner.foothold_rules.error_margin_sigmas": ".inf",
    "planner.step_cost": "-1", "planner.goal_weight_per_m": ".nan",
    "planner.foot_weight_per_m": "-5", "planner.unsafe_risk_weight": "-1", "planner.fall_risk_weight": "-1",
    "planner.heading_weight_per_rad": "-20",
    "planner.heading_ramp_m": "-0.5", "planner.steer_cost": "-0.3",
    "planner.plan_consistency_cost": "-1", "planner.escape_consistency_cost": "-1",
    "planner.time_budget_s": "0", "planner.goal_lateral_tolerance_m": "-1",
    "planner.poll_period_s": "0", "planner.lateral_max_forward_speed_mps": "-1", "planner.no_progress_timeout_s": "-1",
    "planner.no_progress_distance_m": "0",
    "planner.escape_after_s": "-1",
    "planner.escape_horizon": "0",
    "planner.escape_time_budget_s": "0",
    "planner.expansion_budget": "-1", "planner.escape_expansion_budget": "-1",
}
# Flags have no out-of-range value of their kind (YAML's typing refuses every other).
RANGED = {path: value for path, value in BAD_VALUES.items() if value is not None}


def _leaf_paths(obj, prefix=""):
    for field in dc.fields(obj):
        value = getattr(obj, field.name)
        if dc.is_dataclass(value):
            yield from _leaf_paths(value, f"{prefix}{field.name}.")
        elif field.name not in ("description", "features"):
            yield f"{prefix}{field.name}"


def _yaml(path, value):
    *sections, leaf = path.split(".")
    text = f"{{{leaf}: {value}}}"
    for name in reversed(sections):
        text = f"{{{name}: {text}}}"
    return f"bad: {text}\n" if sections else f"bad: {{{leaf}: {value}}}\n"


from test_scenario import _error_of  # noqa: E402  (one helper for both files)


def test_every_field_of_every_section_has_a_rule_and_a_case():
    leaves = set(_leaf_paths(Scenario()))
    assert leaves == set(FIELD_RULES)
    assert leaves == set(BAD_VALUES)


@pytest.mark.parametrize("path", sorted(RANGED))
def test_a_value_outside_its_rule_is_refused_naming_its_path(path):
    message = _error_of(_yaml(path, RANGED[path]))
    assert f"'bad': {path} must be" in message


@pytest.mark.parametrize("path", sorted(FIELD_RULES))
def test_every_default_passes_its_rule(path):
    assert ValidateScenario(Scenario()) == []
    value = Scenario()
    for name in path.split("."):
        value = getattr(value, name)
    assert FIELD_RULES[path].accepts(value), path


@pytest.mark.parametrize("kind, field, value", [
    ("Gap", "x", ".nan"), ("Gap", "width", "0"), ("Gap", "y_min", ".inf"),
    ("Gap", "y_max", ".nan"), ("Step", "x", ".inf"), ("Step", "length", "-0.3"),
    ("Step", "height", "0"), ("Step", "y_min", ".nan"), ("Step", "y_max", ".nan"),
    ("Box", "center", "[1.0, 0.0]"), ("Box", "size", "[0.3, 0.0, 0.04]")])
def test_a_feature_field_outside_its_rule_is_named(kind, field, value):
    assert field in FEATURE_RULES[kind]
    message = _error_of(f"bad:\n  terrain:\n    features:\n    - !{kind} {{{field}: {value}}}\n")
    assert f"terrain.features[0] ({kind}).{field} must be" in message


@pytest.mark.parametrize("text, expected", [
    ("planner: {forward_speed_min_mps: 0.8, forward_speed_max_mps: 0.2}",
     "planner.forward_speed_min_mps must be <= planner.forward_speed_max_mps, got 0.8 and 0.2"),
    ("planner: {forward_speed_step_mps: 0.001}", "at most 512"),
    ("controller: {command_lower: [-0.5, 0.4, -0.6]}",
     "controller.command_lower must be <= controller.command_upper"),
    ("controller: {control_period_s: 0.09}",
     "controller.control_period_s must be <= controller.swing_duration_s / 4"),
    ("controller: {forward_gain_speeds_mps: [0.1, 0.5], forward_gain_values: [0.9]}",
     "controller.forward_gain_values must have one value per controller.forward_gain_speeds_mps"),
    ("controller: {forward_gain_speeds_mps: [0.5, 0.1], forward_gain_values: [0.9, 0.9]}",
     "controller.forward_gain_speeds_mps must be increasing"),
    ("sensing: {liftoff_force_n: 20}",
     "sensing.liftoff_force_n must be <= sensing.touchdown_force_n"),
    ("camera: {depth_range: [4.0, 0.1]}",
     "camera.depth_range[0] must be < camera.depth_range[1]"),
    ("elevation_map: {self_filter_box: [0.6, -0.6, -0.3, 0.3, -0.6, 0.25]}",
     "elevation_map.self_filter_box must have each minimum below its maximum (x"),
    ("elevation_map: {footprint_box: [-0.5, 0.55, 0.35, -0.35]}",
     "elevation_map.footprint_box must have each minimum below its maximum (y"),
    ("elevation_map: {resolution: 0.001}", "at most 1000000 cells"),
    ("terrain: {features: [!Gap {x: 1.0, y_min: 0.7}]}", "is an empty range on the walkway"),
])
def test_relations_between_fields_are_named(text, expected):
    assert expected in _error_of(f"bad:\n  {text}\n")


@pytest.mark.parametrize("text, expected", [
    ("planner: {horizon: five}", "planner.horizon must be an integer, got 'five'"),
    ("planner: {horizon: 5.5}", "planner.horizon must be an integer, got 5.5"),
    ("planner: {time_budget_s: abc}", "planner.time_budget_s must be a number, got 'abc'"),
    ("planner: {lateral_speeds_mps: 0.3}", "planner.lateral_speeds_mps must be a list, got 0.3"),
    ("planner: {terrain_correction: 3}", "planner.terrain_correction must be true or false"),
    ("planner: {attitude_correction: 2}", "planner.attitude_correction must be true or false"),
    ("planner: {start_correction: 2}", "planner.start_correction must be true or false"),
    ("camera: 3", "camera must be a mapping of CameraConfig's fields, got 3"),
    ("terrain: {features: [3]}", "terrain.features[0] must be a feature"),
    ("terrain: {features: [!Gap {width: [1]}]}",
     "terrain.features[0] (Gap).width must be a number"),
])
def test_a_value_of_the_wrong_kind_names_its_field(text, expected):
    assert expected in _error_of(f"bad:\n  {text}\n")


def test_an_unknown_tag_names_the_allowed_tags():
    message = _error_of("bad:\n  terrain:\n    features:\n    - !Gap {x: 1.0}\n"
                        "    - !Hole {x: 2.0}\n")
    assert "terrain.features[1] has an unknown tag !Hole (the tags are !Gap, !Step, !Box)" in message
    assert "class" not in message


@pytest.mark.parametrize("goal, feature, named", [
    ("{x: 1.05, y: 0.0}", "!Gap {x: 1.0, width: 0.10}", "features[0] (Gap)"),
    ("{x: 1.05, y: 0.3}", "!Gap {x: 1.0, width: 0.10, y_min: 0.0}", "features[0] (Gap)"),
])
def test_a_goal_on_no_floor_is_refused_naming_the_feature(goal, feature, named):
    message = _error_of(f"bad:\n  goal: {goal}\n  terrain: {{features: [{feature}]}}\n")
    assert f"goal (" in message and "has no floor under it" in message and named in message
    assert "over the pit" in message


@pytest.mark.parametrize("goal, features", [
    ("{x: 1.05, y: -0.3}", "[!Gap {x: 1.0, width: 0.10, y_min: 0.0}]"),     # the other side
    ("{x: 1.05, y: 0.0}", "[!Gap {x: 1.0, width: 0.10}, !Step {x: 0.9, length: 0.3}]"),
    ("{x: 1.05, y: 0.0}",
     "[!Gap {x: 1.0, width: 0.10}, !Box {center: [1.05, 0, 0], size: [0.2, 2, 0.1]}]"),
    ("{x: 1.0, y: 0.0}", "[!Gap {x: 1.0, width: 0.10}]"),                  # on the edge
])
def test_a_goal_on_floor_beside_or_over_a_bridged_gap_loads(goal, features):
    LoadScenarioFromString(f"ok:\n  goal: {goal}\n  terrain: {{features: {features}}}\n", "ok")


def test_a_start_in_a_gap_is_refused():
    message = _error_of("bad:\n  start: {x: 1.05, y: 0.0}\n  goal: {x: 3.0, y: 0.0}\n"
                        "  terrain: {features: [!Gap {x: 1.0, width: 0.10}]}\n")
    assert "start (1.05, 0) has no floor under it" in message


def test_section_problems_check_one_section_alone():
    from quadstep.scenario import ControllerConfig, PlannerConfig
    assert SectionProblems(ControllerConfig(), "controller") == []
    assert SectionProblems(ControllerConfig(swing_duration_s=0.0), "controller") == [
        "controller.swing_duration_s must be in (0, 2], got 0"]
    assert SectionProblems(PlannerConfig(forward_speed_step_mps=0.001), "planner")


@pytest.mark.parametrize("argv, expected", [
    (["simulate", "--horizon", "1000"], "--horizon must be an integer in [1, 20], got 1000"),
    (["simulate", "--horizon", "0"], "--horizon must be an integer in [1, 20], got 0"),
    (["track", "--vx", "50"], "--vx must be in [-1.5, 1.5], got 50"),
    (["track", "--vx", "0.5", "--yaw-rate", "nan"], "--yaw-rate must be in [-2, 2], got nan"),
    (["evaluate", "--workers", "-1"], "--workers must be an integer in [1, 1024], got -1"),
    (["evaluate", "--workers", "0"], "--workers must be an integer in [1, 1024], got 0"),
    (["evaluate", "--horizons", "3", "0"], "--horizons must be an integer in [1, 20], got 0"),
    (["benchmark", "--horizon", "50"], "--horizon must be an integer in [1, 20], got 50"),
    (["bench", "planner", "--horizons", "99"], "--horizons must be an integer in [1, 20]"),
])
def test_numeric_flags_out_of_range_exit_2_before_any_work(argv, expected, capsys):
    from quadstep.cli import main
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0]


def test_flags_left_at_their_defaults_pass():
    from quadstep.cli import build_parser
    parser = build_parser()
    for argv in (["simulate"], ["evaluate"], ["track", "--vx", "0.5"], ["collect"],
                 ["benchmark"], ["bench", "planner"]):
        args = parser.parse_args(argv)
        assert ArgumentProblems(args.command, args) == [], argv


# ---- Model sets -------------------------------------------------------------------------

@pytest.fixture
def model_set(tmp_path):
    folder = tmp_path / "models"
    shutil.copytree(resource_path("models", "motion", "surrogate"), folder)
    return folder


def _full_spec(document):
    """The "full" variant's spec to corrupt: its first diagonal's in a per-diagonal set."""
    spec = document["variants"]["full"]
    return spec["diagonals"][0] if spec.get("kind") == "per_diagonal" else spec


def _load(folder):
    from quadstep.motion_models import MotionModelSet
    with pytest.raises(UsageError) as info:
        MotionModelSet.load(str(folder))
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize("model, key, value, text", [
    ("cdm", "coef", math.nan, "NaN is not standard JSON"),
    ("fdm", "intercept", math.inf, "Infinity is not standard JSON"),
    ("cvm", "coef", "1e400", "coef has non-finite values"),   # strict JSON, parsed as inf
])
def test_a_model_set_with_a_non_finite_coefficient_is_refused_naming_the_file(
        model_set, model, key, value, text):
    path = model_set / f"{model}.json"
    document = json.loads(path.read_text())
    spec = _full_spec(document)
    number = math.inf if value == "1e400" else value
    if key == "coef":
        spec[key][0][0] = number
    else:
        spec[key][0] = number
    written = json.dumps(document)
    path.write_text(written.replace("Infinity", "1e400") if value == "1e400" else written)
    message = _load(model_set)
    assert str(path) in message and text in message


@pytest.mark.parametrize("content, text", [
    ("", "not valid JSON"), ("[1, 2]", "must be a JSON object, got list"),
    ('"x"', "must be a JSON object, got str"), ('{"controller": 3}', "'controller' must be")])
def test_an_empty_or_non_object_meta_json_is_refused_naming_the_file(model_set, content, text):
    (model_set / "meta.json").write_text(content)
    message = _load(model_set)
    assert str(model_set / "meta.json") in message and text in message


def test_a_malformed_variant_is_refused_naming_the_file(model_set):
    path = model_set / "cdm.json"
    document = json.loads(path.read_text())
    del _full_spec(document)["intercept"]
    path.write_text(json.dumps(document))
    message = _load(model_set)
    assert str(path) in message and "intercept" in message


def test_score_and_simulate_refuse_a_nan_model_set_with_exit_2(model_set, tmp_path, capsys):
    from quadstep.cli import main
    path = model_set / "cdm.json"
    document = json.loads(path.read_text())
    _full_spec(document)["coef"][1][3] = math.nan
    path.write_text(json.dumps(document))
    out = tmp_path / "score.json"
    data = resource_path("tests", "data", "surrogate_sample")
    assert main(["score", "--models", str(model_set), "--data", data, "--json", str(out)]) == 2
    assert not out.exists()
    assert main(["simulate", "--models", str(model_set)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(str(path) in line for line in err)
