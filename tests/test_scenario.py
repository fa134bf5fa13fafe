"""Scenario loading: the packaged scenarios load, and bad input fails with a one-line error."""

import dataclasses as dc
import json
import math
import os
import subprocess
import sys

import pytest

from quadstep.errors import UsageError
from quadstep.scenario import (VARIANTS, FootholdRulesConfig, Gap, LoadScenario, LoadScenarioFromString,
                               Scenario, Step, default_scenario_file)

PAPER_SCENARIOS = ["scenario_1", "scenario_2", "scenario_3", "stairs", "flat"]


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_paper_scenarios_load(name):
    scenario = LoadScenario(default_scenario_file(), name)
    assert isinstance(scenario, Scenario)
    assert scenario.start.x == 0.0 and scenario.start.y == 0.0 and scenario.start.yaw == 0.0


def test_scenario_2_features_as_specified():
    scenario = LoadScenario(None, "scenario_2")
    gap_left, gap_right, step = scenario.terrain.features
    assert isinstance(gap_left, Gap) and gap_left.y_min == 0.0 and gap_left.y_max is None
    assert isinstance(gap_right, Gap) and gap_right.y_max == 0.0 and gap_right.x == 1.60
    assert isinstance(step, Step) and (step.x, step.length, step.height) == (2.30, 0.60, 0.06)
    assert scenario.goal.x == 3.4


def test_flat_is_all_defaults():
    assert LoadScenario(None, "flat") == Scenario()


def _error_of(text, name="bad"):
    with pytest.raises(UsageError) as info:
        LoadScenarioFromString(text, name)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_misspelled_field_is_named():
    message = _error_of("bad:\n  terrain: {wdith: 1.0}\n")
    assert "wdith" in message and "'bad'" in message


def test_misspelled_feature_field_is_named():
    message = _error_of("bad:\n  terrain:\n    features:\n    - !Gap {x: 1.0, widht: 0.1}\n")
    assert "widht" in message


def test_negative_width_is_named():
    message = _error_of("bad:\n  terrain:\n    features:\n    - !Gap {x: 1.0, width: -0.1}\n")
    assert "terrain.features[0] (Gap).width" in message and "-0.1" in message


def test_goal_outside_walkway_is_named():
    message = _error_of("bad:\n  goal: {x: 9.0, y: 0.0}\n")
    assert "goal" in message and "outside the walkway" in message


def test_missing_file_and_missing_scenario(tmp_path):
    with pytest.raises(UsageError, match="not found"):
        LoadScenario(str(tmp_path / "nope.yaml"), "scenario_1")
    with pytest.raises(UsageError, match="no scenario 'nope'"):
        LoadScenario(None, "nope")


def test_cli_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("bad:\n  terrain: {width: -1.2}\n")
    result = subprocess.run(
        [sys.executable, "-m", "quadstep", "stand", "--scenario-file", str(bad), "--scenario", "bad"],
        capture_output=True, text=True, env={**os.environ})
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "terrain.width" in lines[0] and str(bad) in lines[0]


def test_unknown_model_variant_is_named():
    message = _error_of("bad:\n  planner: {model_variant: cubic}\n")
    assert "planner.model_variant" in message and "cubic" in message


def test_negative_reverse_speed_limit_is_named():
    message = _error_of("bad:\n  planner: {reverse_max_speed_mps: -0.1}\n")
    assert "planner.reverse_max_speed_mps" in message and "-0.1" in message


def test_unknown_step_up_margin_feet_is_named():
    message = _error_of("bad:\n  planner: {foothold_rules: {step_up_margin_feet: rear}}\n")
    assert "planner.foothold_rules.step_up_margin_feet" in message and "'rear'" in message
    for feet in ("both", "any"):
        scenario = LoadScenarioFromString(
            f"ok:\n  planner: {{foothold_rules: {{step_up_margin_feet: {feet}}}}}\n", "ok")
        assert scenario.planner.foothold_rules.step_up_margin_feet == feet


def test_negative_level_change_speed_limit_is_named():
    message = _error_of(
        "bad:\n  planner: {foothold_rules: {level_change_max_speed_change_mps: -0.7}}\n")
    assert "planner.foothold_rules.level_change_max_speed_change_mps" in message
    assert "-0.7" in message
    scenario = LoadScenarioFromString(
        "ok:\n  planner: {foothold_rules: {level_change_max_speed_change_mps: .inf}}\n", "ok")
    assert scenario.planner.foothold_rules.level_change_max_speed_change_mps == math.inf


def test_a_foothold_rule_set_in_yaml_leaves_the_other_rules_at_their_defaults():
    scenario = LoadScenarioFromString(
        "ok:\n  planner: {yaw_rates_radps: [-0.1, 0.1], foothold_rules: "
        "{step_up_margin_m: 0.05, level_change_max_speed_change_mps: 0.7}}\n", "ok")
    assert scenario.planner.foothold_rules == dc.replace(
        FootholdRulesConfig(), step_up_margin_m=0.05, level_change_max_speed_change_mps=0.7)
    assert scenario.planner.yaw_rates_radps == [-0.1, 0.1]
    # The paper's scenarios carry no planner block: they get the defaults.
    assert LoadScenario(None, "scenario_2").planner == LoadScenario(None, "flat").planner


def test_a_foothold_rule_outside_its_group_is_an_unknown_field():
    message = _error_of("bad:\n  planner: {step_up_margin_m: 0.05}\n")
    assert "'step_up_margin_m'" in message and "unknown" in message


def test_goal_lateral_tolerance_is_automatic_unless_set():
    assert LoadScenario(None, "flat").planner.goal_lateral_tolerance_m is None
    for text, value in (("0.3", 0.3), ("0", 0.0), (".inf", math.inf), ("null", None)):
        scenario = LoadScenarioFromString(
            f"ok:\n  planner: {{goal_lateral_tolerance_m: {text}}}\n", "ok")
        assert scenario.planner.goal_lateral_tolerance_m == value
    message = _error_of("bad:\n  planner: {goal_lateral_tolerance_m: -1}\n")
    assert "planner.goal_lateral_tolerance_m" in message and "-1" in message


@pytest.mark.parametrize("model_set", ["surrogate", "aliengo_real"])
def test_a_scenario_names_exactly_the_variants_of_the_committed_model_sets(model_set):
    from quadstep import resource_path
    from quadstep.motion_models import MotionModelSet
    for model in ("cdm", "fdm", "cvm"):
        with open(resource_path("models", "motion", model_set, f"{model}.json")) as f:
            assert list(json.load(f)["variants"]) == list(VARIANTS), model
    for variant in VARIANTS:
        scenario = LoadScenarioFromString(f"ok:\n  planner: {{model_variant: {variant}}}\n", "ok")
        MotionModelSet.load(resource_path("models", "motion", model_set), scenario.planner.model_variant)


def test_an_unquoted_boolean_scenario_name_gets_a_hint(tmp_path):
    path = tmp_path / "off.yaml"
    path.write_text("off:\n  goal: {x: 1.0, y: 0.0}\n")
    with pytest.raises(UsageError, match='must be quoted'):
        LoadScenario(str(path), "off")
    path.write_text('"off":\n  goal: {x: 1.0, y: 0.0}\n')
    assert LoadScenario(str(path), "off").goal.x == 1.0
