"""The random-terrain benchmark: the generator (evaluation/terrain_suite.py), the failure
taxonomy and `quadstep benchmark` (evaluation/benchmark.py)."""

import json
import os

import numpy as np
import pytest

from quadstep.aliengo import FOOT_RADIUS_M
from quadstep.cli import main
from quadstep.errors import UsageError
from quadstep.evaluation.benchmark import FAILURES, ClassifyFailure, Summarise
from quadstep.evaluation.terrain_suite import (ROUND_M, START_MARGIN_M, GenerateTerrain,
                                               LoadTerrainDistribution,
                                               LoadTerrainDistributionFromString,
                                               StartClearance, StartFeet_W, TerrainSuite)
from quadstep.scenario import (Gap, LoadScenario, LoadScenarioFromString, Step, DumpScenario,
                               ValidateScenario)
from quadstep.terrain import Terrain3D

SEEDS = range(200)


@pytest.fixture(scope="module")
def default_distribution():
    return LoadTerrainDistribution()


@pytest.fixture(scope="module")
def suite(default_distribution):
    return TerrainSuite(default_distribution, SEEDS, "t")


def test_the_same_seed_gives_the_same_terrain_and_others_differ(default_distribution):
    first = GenerateTerrain(default_distribution, 7, "t_7")
    again = GenerateTerrain(default_distribution, 7, "t_7")
    assert first.scenario == again.scenario and first.features == again.features
    # Terrains, not only their descriptions (which name the seed), differ.
    texts = {repr(GenerateTerrain(default_distribution, s, "t").scenario.terrain)
             for s in range(20)}
    assert len(texts) == 20


def _extent(record):
    return record["width_m"] if record["kind"] == "gap" else record["length_m"]


def test_every_terrain_is_valid_and_starts_clear_of_its_features(suite, default_distribution):
    spacing_min = default_distribution.features.spacing_m[0]
    run_up_min = default_distribution.placement.run_up_m[0]
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    reach = FOOT_RADIUS_M + START_MARGIN_M - ROUND_M
    disc = np.concatenate([[[0.0, 0.0]]] + [
        radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        for radius in (reach / 2, reach)])
    for terrain in suite:
        scenario = terrain.scenario
        assert ValidateScenario(scenario) == [], terrain.name
        if terrain.seed < 20:  # (the loader is slow; the dump has its own test)
            assert LoadScenarioFromString(DumpScenario(scenario, terrain.name),
                                          terrain.name) == scenario
        # Nothing within the margin of the standing robot's feet ...
        assert StartClearance(scenario) >= START_MARGIN_M - ROUND_M, terrain.name
        # ... seen independently on the terrain itself: level, safe floor all round each foot
        # (the unsafe test also looks 2 cm around each point).
        box = Terrain3D.from_scenario(scenario)
        feet = StartFeet_W(scenario)
        x = (feet[:, 0:1] + disc[:, 0]).ravel()
        y = (feet[:, 1:2] + disc[:, 1]).ravel()
        assert np.all(box.height_at(x, y) == 0.0), terrain.name
        assert not np.any(box.is_unsafe_foothold(x, y)), terrain.name
        # The first feature lies a run-up ahead, the others a spacing apart, the goal beyond.
        records = terrain.features
        assert 2 <= len(records) <= 5
        assert records[0]["x_m"] - scenario.start.x >= run_up_min - ROUND_M
        for before, after in zip(records, records[1:]):
            assert after["x_m"] - (before["x_m"] + _extent(before)) >= spacing_min - ROUND_M
        assert scenario.goal.x > records[-1]["x_m"] + _extent(records[-1])


def test_the_default_distribution_draws_issue_14s_features(suite):
    records = [r for t in suite for r in t.features]
    gaps = [r for r in records if r["kind"] == "gap"]
    platforms = [r for r in records if r["kind"] == "platform"]
    stairs = [r for r in records if r["kind"] == "stairs"]
    assert gaps and platforms and stairs
    assert all(0.06 <= g["width_m"] <= 0.15 for g in gaps)
    assert {g["side"] for g in gaps} == {"across", "left", "right"}
    assert all(0.03 <= p["height_m"] <= 0.07 for p in platforms)
    assert all(s["riser_m"] == 0.04 for s in stairs)
    # A staircase goes up its risers and down as many, back to the floor.
    terrain = next(t for t in suite if any(r["kind"] == "stairs" for r in t.features))
    record = next(r for r in terrain.features if r["kind"] == "stairs")
    blocks = [f for f in terrain.scenario.terrain.features
              if isinstance(f, Step) and record["x_m"] - 1e-9 <= f.x < record["x_m"] + record["length_m"]]
    heights = [round(b.height / record["riser_m"]) for b in blocks]
    n = record["steps"]
    assert heights == list(range(1, n + 1)) + list(range(n - 1, 0, -1))


def test_a_users_distribution_file_is_honoured(tmp_path):
    (tmp_path / "base.yaml").write_text(
        "mine:\n  planner: {horizon: 3}\n  camera: {pitch: 0.6}\n")
    path = tmp_path / "gaps.yaml"
    path.write_text(
        "features:\n  count: [3, 3]\n  spacing_m: [0.5, 0.5]\n"
        "  gap: {probability: 1.0, width_m: [0.1, 0.1], one_sided_probability: 0.0}\n"
        "  platform: {probability: 0.0}\n  stairs: {probability: 0.0}\n"
        "walkway: {width_m: 1.0}\n"
        "base: {file: base.yaml, name: mine}\n")
    distribution = LoadTerrainDistribution(str(path))
    for terrain in TerrainSuite(distribution, range(20), "g", distribution_folder=str(tmp_path)):
        features = terrain.scenario.terrain.features
        assert [type(f) for f in features] == [Gap] * 3
        assert all(f.width == 0.1 and f.y_min is None and f.y_max is None for f in features)
        assert np.allclose(np.diff([f.x for f in features]), 0.6)
        assert terrain.scenario.terrain.width == 1.0
        assert terrain.scenario.planner.horizon == 3 and terrain.scenario.camera.pitch == 0.6


@pytest.mark.parametrize("text, field", [
    ("features: {gap: {wdith_m: [0.1, 0.2]}}", "wdith_m"),
    ("colour: red", "colour"),
    ("features: {gap: {width_m: [0.2, 0.1]}}", "features.gap.width_m"),
    ("features: {gap: {width_m: [0.0, 0.1]}}", "features.gap.width_m"),
    ("features: {gap: {width_m: [0.1]}}", "features.gap.width_m"),
    ("features: {gap: {probability: -1.0}}", "features.gap.probability"),
    ("features: {gap: {one_sided_probability: 1.5}}", "features.gap.one_sided_probability"),
    ("features: {gap: {split_y_m: [-0.9, 0.0]}}", "features.gap.split_y_m"),
    ("features: {count: [0, 2]}", "features.count"),
    ("features: {spacing_m: [-0.1, 0.2]}", "features.spacing_m"),
    ("features: {platform: {height_m: [0.05, .nan]}}", "features.platform.height_m"),
    ("features: {stairs: {steps: [0, 2]}}", "features.stairs.steps"),
    ("features: {stairs: {riser_m: [0.0, 0.0]}}", "features.stairs.riser_m"),
    ("features: {gap: {probability: 0.0}, platform: {probability: 0.0}, "
     "stairs: {probability: 0.0}}", "probability"),
    ("placement: {run_up_m: [0.1, 0.2]}", "placement.run_up_m"),
    ("placement: {start_y_m: [0.5, 0.5]}", "placement.start_y_m"),
    ("placement: {goal_y_m: [0.0, 0.7]}", "placement.goal_y_m"),
    ("placement: {start_yaw_rad: [0.0, 4.0]}", "placement.start_yaw_rad"),
    ("walkway: {width_m: 0.0}", "walkway.width_m"),
    ("walkway: {behind_start_m: 0.1}", "walkway.behind_start_m"),
    ("walkway: {beyond_goal_m: .inf}", "walkway.beyond_goal_m"),
    ("time_limit: {per_m_s: -3.0}", "time_limit.per_m_s"),
])
def test_bad_distribution_input_names_the_field(text, field):
    with pytest.raises(UsageError) as info:
        LoadTerrainDistributionFromString(text)
    message = str(info.value)
    assert field in message and "\n" not in message


def test_a_base_scenario_that_does_not_exist_is_a_usage_error(tmp_path):
    path = tmp_path / "d.yaml"
    path.write_text("base: {file: nope.yaml, name: x}\n")
    with pytest.raises(UsageError, match="nope.yaml"):
        TerrainSuite(LoadTerrainDistribution(str(path)), [0], "t",
                     distribution_folder=str(tmp_path))


def test_the_command_checks_its_input_and_outputs_before_running(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("features: {count: [3, 2]}\n")
    assert main(["benchmark", "--distribution", str(bad)]) == 2
    error = capsys.readouterr().err.strip()
    assert "features.count" in error and len(error.splitlines()) == 1
    short = tmp_path / "short.yaml"
    short.write_text(SMOKE_DISTRIBUTION)
    # (Were a check missing, the one short run would go ahead and then fail to write.)
    small = ["--distribution", str(short), "--terrains", "1", "--planner", "blind",
             "--workers", "1"]
    for flags in (["--json", str(tmp_path / "no" / "x.json")],
                  ["--markdown", str(tmp_path / "no" / "x.md")],
                  ["--figures", str(tmp_path / "no" / "deeper")],
                  ["--dump", str(bad)],
                  ["--terrains", "0"], ["--tag", "a b"], ["--horizon", "0"]):
        assert main(["benchmark", *small, *flags]) == 2, flags
        assert capsys.readouterr().err.count("\n") == 1


def test_the_dump_round_trips_through_the_loader(tmp_path, default_distribution):
    for seed in (0, 1, 2):
        terrain = GenerateTerrain(default_distribution, seed, f"r_{seed}")
        path = tmp_path / f"{terrain.name}.yaml"
        path.write_text(DumpScenario(terrain.scenario, terrain.name, "a comment\nof two lines"))
        assert LoadScenario(str(path), terrain.name) == terrain.scenario
        assert path.read_text().startswith("# a comment\n# of two lines\n")
        # Every feature carries its tag, the union's first member (Gap) too.
        text = path.read_text()
        gaps = sum(isinstance(f, Gap) for f in terrain.scenario.terrain.features)
        assert text.count("- !Gap ") == gaps
        assert text.count("- !Step ") == len(terrain.scenario.terrain.features) - gaps
    # Any scenario, not only generated ones: the paper's, with their planner blocks.
    for name in ("scenario_1", "scenario_2", "scenario_3", "stairs", "flat"):
        scenario = LoadScenario(None, name)
        assert LoadScenarioFromString(DumpScenario(scenario, name), name) == scenario


def _run(**changes):
    record = {"success": False, "reached_goal": False, "fell": False, "unsafe_footholds": 0,
              "reason": "time limit",
              "last_window": {"duration_s": 10.0, "progress_m": 2.0, "footsteps": 20,
                              "plan_statuses": {"horizon": 20}}}
    record.update(changes)
    return record


@pytest.mark.parametrize("record, expected", [
    (_run(success=True, reached_goal=True, reason="reached the goal"), None),
    (_run(reason="error: RuntimeError: boom"), "error"),
    (_run(fell=True, unsafe_footholds=2, reason="fell: trunk tilted"), "fell"),
    (_run(reached_goal=True, unsafe_footholds=1,
          reason="reached the goal; 1 unsafe footholds"), "unsafe_foothold"),
    (_run(unsafe_footholds=1, last_window={"progress_m": 0.0, "plan_statuses": {}}),
     "unsafe_foothold"),
    (_run(), "time_limit"),
    (_run(last_window={"duration_s": 10.0, "progress_m": 0.05, "footsteps": 30,
                       "plan_statuses": {"horizon": 25, "exhausted": 5}}), "dead_end"),
    (_run(last_window={"duration_s": 10.0, "progress_m": -0.3, "footsteps": 0,
                       "plan_statuses": {}}), "dead_end"),
    (_run(last_window={"duration_s": 10.0, "progress_m": 0.01, "footsteps": 2,
                       "plan_statuses": {"no_safe_step": 30, "horizon": 2}}), "no_safe_step"),
    (_run(last_window={"duration_s": 10.0, "progress_m": 1.0, "footsteps": 20,
                       "plan_statuses": {"no_safe_step": 30}}), "time_limit"),
    # Stopped by the planner's progress check (its window may still show the run-up).
    (_run(reason="no progress: 0.15 m nearer the goal in 10 s; the planner stopped"),
     "dead_end"),
    (_run(reason="no progress: 0.15 m nearer the goal in 10 s; the planner stopped",
          last_window={"duration_s": 10.0, "progress_m": 0.4, "footsteps": 3,
                       "plan_statuses": {"no_safe_step": 20, "no_progress": 5}}),
     "no_safe_step"),
])
def test_the_failure_taxonomy(record, expected):
    assert ClassifyFailure(record) == expected


def test_the_summary_counts_by_group_and_by_feature_bin():
    terrains = [{"name": "a", "widest_gap_m": 0.07, "highest_step_m": None,
                 "features": [{"kind": "gap"}]},
                {"name": "b", "widest_gap_m": 0.14, "highest_step_m": 0.04,
                 "features": [{"kind": "gap"}, {"kind": "stairs"}]},
                {"name": "c", "widest_gap_m": None, "highest_step_m": 0.045,
                 "features": [{"kind": "platform"}]}]
    runs = []
    for name, seed, ok, failure in (("a", 0, True, None), ("b", 1, False, "fell"),
                                    ("c", 2, False, "time limit")):
        runs.append({"scenario": name, "terrain_seed": seed, "planner": "astar",
                     "map": "truth", "horizon": 5, "success": ok, "failure": failure})
    summary = Summarise(runs, terrains)
    row, = summary["by_planner_map"]
    assert (row["runs"], row["successes"], row["failed_seeds"]) == (3, 1, [1, 2])
    assert row["failures"]["fell"] == 1 and row["failures"]["time limit"] == 1
    assert sum(row["failures"].values()) == 2 and set(row["failures"]) == set(FAILURES.values())
    gaps = [(r["bin_m"], r["terrains"], r["successes"]) for r in summary["by_widest_gap"]]
    assert gaps == [([0.06, 0.09], 1, 1), ([0.12, 0.15], 1, 0)]
    steps = [(r["bin_m"], r["terrains"]) for r in summary["by_highest_step"]]
    assert steps == [([0.04, 0.05], 2)]
    kinds = {r["kind"]: (r["with"]["successes"], r["with"]["terrains"], r["without"]["successes"],
                         r["without"]["terrains"]) for r in summary["by_feature_kind"]}
    assert kinds == {"gap": (1, 2, 0, 1), "platform": (0, 1, 1, 2), "stairs": (0, 1, 1, 2)}


SMOKE_DISTRIBUTION = """\
description: One short gap, for the smoke test.
features:
  count: [1, 1]
  gap: {probability: 1.0, width_m: [0.06, 0.06], one_sided_probability: 0.0}
  platform: {probability: 0.0}
  stairs: {probability: 0.0}
placement: {run_up_m: [0.6, 0.6], goal_after_m: [0.4, 0.4]}
time_limit: {per_m_s: 2.0, plus_s: 2.0}
"""


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bench")
    distribution = folder / "short.yaml"
    distribution.write_text(SMOKE_DISTRIBUTION)
    out = {"json": folder / "b.json", "markdown": folder / "b.md", "figures": folder / "figs",
           "dump": folder / "dump"}
    code = main(["benchmark", "--distribution", str(distribution), "--terrains", "1",
                 "--first-seed", "3", "--planner", "blind", "--maps", "truth", "--workers", "1",
                 "--json", str(out["json"]), "--markdown", str(out["markdown"]),
                 "--figures", str(out["figures"]), "--dump", str(out["dump"])])
    assert code == 0
    return out


def test_the_command_writes_json_markdown_figures_and_dumps(smoke):
    document = json.loads(smoke["json"].read_text())
    assert document["seeds"] == [3] and document["planners"] == ["blind"]
    run, = document["runs"]
    assert run["scenario"] == "short_3" and run["terrain_seed"] == 3 and run["planner"] == "blind"
    assert run["failure"] == (None if run["success"] else FAILURES[ClassifyFailure(run)])
    assert "last_window" in run and "final_distance_to_goal_m" in run
    terrain, = document["terrains"]
    assert terrain["features"][0]["kind"] == "gap" and terrain["widest_gap_m"] == 0.06
    row, = document["summary"]["by_planner_map"]
    assert row["runs"] == 1 and row["label"] == "blind"
    markdown = smoke["markdown"].read_text()
    assert "| blind |" in markdown and "terrain seeds 3" in markdown
    for name in ("success_vs_gap_width.png", "success_vs_step_height.png",
                 "failure_taxonomy.png"):
        with open(smoke["figures"] / name, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert os.listdir(smoke["dump"]) == ["short_3.yaml"]


def test_a_dumped_terrain_replays_the_same_run(smoke, tmp_path):
    record = json.loads(smoke["json"].read_text())["runs"][0]
    out = tmp_path / "replay.json"
    main(["simulate", "--scenario-file", str(smoke["dump"] / "short_3.yaml"), "--scenario",
          "short_3", "--planner", "blind", "--json", str(out)])
    replay = json.loads(out.read_text())
    for key in ("wall_time_s", "realtime_factor", "terrain_seed", "failure"):
        record.pop(key, None)
        replay.pop(key, None)
    assert json.dumps(replay, sort_keys=True) == json.dumps(record, sort_keys=True)
