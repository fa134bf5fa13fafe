"""`quadstep map` end to end: a short walk, the camera map against the ground truth."""

import json

import pytest

from quadstep.cli import main

CONTRACT_KEYS = {"cells_observed", "height_error_m", "fraction_within_1cm", "unsafe_iou"}


def run_map(tmp_path, *extra):
    out = tmp_path / "map.json"
    assert main(["map", "--json", str(out), *extra]) == 0
    return json.loads(out.read_text())


def test_kinematic_walk_camera_map_meets_the_targets(tmp_path, capsys):
    result = run_map(tmp_path, "--scenario", "scenario_1", "--motion", "kinematic",
                     "--png", str(tmp_path / "map.png"))
    assert CONTRACT_KEYS <= set(result)
    assert set(result["height_error_m"]) >= {"median", "p95"}
    assert result["motion"] == "kinematic" and result["source"] == "camera"
    assert result["cells_observed"] > 5000
    assert result["fraction_within_1cm"] >= 0.95
    assert result["unsafe_iou"] >= 0.9
    assert result["gap_edges"]["rows"] > 100
    assert result["gap_edges"]["fraction_within_one_cell"] == 1.0
    assert (tmp_path / "map.png").stat().st_size > 1000
    assert "unsafe IoU" in capsys.readouterr().out


@pytest.mark.slow
def test_controller_walk_camera_map_meets_the_targets(tmp_path):
    result = run_map(tmp_path, "--scenario", "scenario_3", "--motion", "controller")
    assert result["motion"] == "controller"
    assert result["fraction_within_1cm"] >= 0.95
    assert result["unsafe_iou"] >= 0.9
    assert result["gap_edges"]["fraction_within_one_cell"] == 1.0


def test_truth_source_matches_itself(tmp_path):
    result = run_map(tmp_path, "--scenario", "scenario_2", "--source", "truth", "--motion",
                     "kinematic")
    assert result["unsafe_iou"] == 1.0 and result["height_error_m"]["p95"] == 0.0


def test_bad_input_is_a_one_line_error(tmp_path, capsys):
    assert main(["map", "--scenario", "no_such"]) == 2
    assert main(["map", "--json", str(tmp_path / "missing" / "x.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("quadstep map: error:") for line in err)
