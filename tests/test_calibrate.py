"""`quadstep calibrate` (controller/calibration.py): its statistics on constructed datasets,
the ControllerConfig knobs it sets, the recovery of known parameters from the surrogate's
own data, and the command line's errors."""

import dataclasses as dc
import json
import os

import numpy as np
import pytest

from quadstep import aliengo
from quadstep.controller import calibration as cal
from quadstep.interfaces import DIAGONAL_FEET
from quadstep.motion_models.dataset import FootstepDataset, make_samples
from quadstep.scenario import ControllerConfig

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REAL_TRAIN = os.path.join(ROOT, "data", "aliengo_real", "train")
SURROGATE = os.path.join(ROOT, "data", "surrogate")


def _dataset(commands, speeds, dt_s, feet_rel=None, v_com=None, run_id="r"):
    """Consecutive footsteps of one run: command (n,) held from t to t+1, step speeds (n,)."""
    commands = np.asarray(commands, float)
    n = len(commands)
    dt = np.broadcast_to(np.asarray(dt_s, float), (n,))
    time_s = np.concatenate([[0.0], np.cumsum(dt)[:-1]])
    zeros = np.zeros(n)
    v_ref = np.stack([commands, zeros, zeros], axis=1)
    v_ref_prev = np.stack([np.concatenate([[commands[0]], commands[:-1]]), zeros, zeros], axis=1)
    v = np.stack([np.asarray(speeds, float), zeros, zeros], axis=1) if v_com is None else v_com
    displacement = np.stack([np.asarray(speeds, float) * dt, zeros, zeros], axis=1)
    feet = (np.tile(aliengo.STAND_FEET_B[:, :2].ravel(), (n, 1)) if feet_rel is None
            else feet_rel)
    samples = make_samples(run_id=run_id, time_s=time_s, dt_s=dt, swing_diagonal=np.arange(n) % 2,
                           v_com_B=v, v_com_prev_B=v, v_ref=v_ref, v_ref_prev=v_ref_prev,
                           feet_rel_B=feet, com_displacement_B=displacement,
                           feet_displacement_B=np.zeros((n, 4, 2)), v_com_next_B=v)
    return FootstepDataset(samples, {})


def test_step_period_and_gain_by_speed_from_constructed_steps():
    commands = np.repeat([0.2, 0.5, 0.8], 12)
    gain = np.interp(commands, [0.2, 0.8], [0.8, 0.96])
    data = _dataset(commands, gain * commands, 0.31)
    assert cal.step_period_s(data) == pytest.approx(0.31)
    gains = cal.steady_gain_by_speed(data)
    assert sorted(gains) == [0.2, 0.5, 0.8]
    assert gains[0.2]["gain"] == pytest.approx(0.8)
    assert gains[0.5]["gain"] == pytest.approx(0.88)
    # The first STEADY_STEPS (4) steps of each new command are not steady.
    assert gains[0.5]["n"] == 8


def test_response_fit_recovers_the_lag_and_limit_that_made_the_steps():
    rng = np.random.default_rng(3)
    levels = rng.choice([0.1, 0.3, 0.5, 0.7, 0.9], size=40)
    commands = np.repeat(levels, 5)
    base = _dataset(commands, commands, 0.3)
    changes = cal.command_changes(base)
    assert len(changes) > 20
    tau, accel = 0.16, 2.5
    one = lambda v: np.ones_like(v)  # noqa: E731
    # Steps made by the command path itself: the speeds after each change are its averages.
    speeds = commands.copy()
    predicted = cal.predicted_step_speeds(changes, one, tau, accel)
    starts = [k for k in range(1, len(commands)) if commands[k] != commands[k - 1]]
    assert len(starts) >= len(changes)
    for row, k in enumerate(starts[:len(changes)]):
        speeds[k:k + cal.RESPONSE_STEPS] = predicted[row]
    data = _dataset(commands, speeds, 0.3)
    fit = cal.fit_response(data, gains={})
    assert fit["time_constant_s"] == pytest.approx(tau)
    assert fit["acceleration_limit"] == pytest.approx(accel)
    assert fit["rmse_mps"] < 1e-9


def _feet(commands, offset_m, feedforward_s, length_m, width_front, width_front_per_speed,
          width_rear):
    """Feet (n, 8) at the touchdowns: x = nominal + offset + T v + the stance length (front
    forward, rear back), the pair that just landed 0.15 v ahead of that and the stance pair
    0.15 v behind; |y| as given."""
    n = len(commands)
    nominal = aliengo.STAND_FEET_B[:, :2]
    feet = np.tile(nominal, (n, 1, 1))
    diag = np.arange(n) % 2
    for i in range(n):
        v = commands[i]
        landed = DIAGONAL_FEET[1 - diag[i]]
        for leg in range(4):
            front = aliengo.FRONT_HIND[leg] > 0
            feet[i, leg, 0] = (nominal[leg, 0] + offset_m + feedforward_s * v
                               + length_m * aliengo.FRONT_HIND[leg]
                               + (0.15 if leg in landed else -0.15) * v)
            width = width_front + width_front_per_speed * v if front else width_rear
            feet[i, leg, 1] = np.sign(nominal[leg, 1]) * width
    return feet.reshape(n, 8)


def test_foot_placement_from_constructed_feet():
    commands = np.repeat([0.2, 0.5, 1.0], 14)
    feet = _feet(commands, -0.01, 0.02, 0.004, 0.12, 0.01, 0.135)
    stats = cal.foot_placement(_dataset(commands, commands, 0.3, feet_rel=feet))
    assert stats["speeds_mps"] == [0.2, 0.5, 1.0]
    assert stats["x_offset_m"] == pytest.approx(-0.01, abs=1e-9)
    assert stats["feedforward_s"] == pytest.approx(0.02, abs=1e-9)
    assert stats["stance_length_m"] == pytest.approx(0.004, abs=1e-9)
    assert stats["front_width_m"] == pytest.approx(0.12, abs=1e-9)
    assert stats["front_width_per_speed_s"] == pytest.approx(0.01, abs=1e-9)
    assert stats["rear_width_m"] == pytest.approx(0.135, abs=1e-9)
    assert stats["rear_width_per_speed_s"] == pytest.approx(0.0, abs=1e-9)
    # The landing pair alone leads by 0.15 v more.
    assert stats["landing_x_per_speed_s"] == pytest.approx(0.17, abs=1e-9)
    # At the given speeds only.
    assert cal.foot_placement(_dataset(commands, commands, 0.3, feet_rel=feet),
                              speeds=(0.2, 1.0))["speeds_mps"] == [0.2, 1.0]


def test_landing_weight_blends_the_four_feet_and_the_landing_pair_along_x():
    # Target and baseline: the same four feet's mean (offset -0.01, feedforward 0.02), but the
    # target's landing pair leads by 0.20 v and the baseline's by 0.15 v (stance pair: the
    # same amount behind).
    commands = np.repeat([0.2, 0.5, 1.0], 14)

    def data(lead_s, landing_offset_m):
        feet = _feet(commands, -0.01, 0.02, 0.0, 0.12, 0.0, 0.135).reshape(-1, 4, 2)
        diag = np.arange(len(commands)) % 2
        for i, v in enumerate(commands):
            for leg in range(4):
                landed = leg in DIAGONAL_FEET[1 - diag[i]]
                sign = 1.0 if landed else -1.0
                feet[i, leg, 0] += sign * ((lead_s - 0.15) * v + landing_offset_m)
        return _dataset(commands, commands, 0.3, feet_rel=feet.reshape(-1, 8))

    target, measured = (cal.foot_placement(data(0.20, 0.004)), cal.foot_placement(data(0.15, 0.0)))
    assert target["feedforward_s"] == pytest.approx(measured["feedforward_s"], abs=1e-9)
    assert target["landing_x_per_speed_s"] - measured["landing_x_per_speed_s"] == pytest.approx(0.05)
    config = ControllerConfig(raibert_feedforward_s=0.18)
    for weight, feedforward, offset in ((0.0, 0.18, 0.0), (1.0, 0.23, 0.004),
                                        (0.5, 0.205, 0.002)):
        moved = cal._move_placement(config, target, measured, landing_weight=weight)
        assert moved.raibert_feedforward_s == pytest.approx(feedforward, abs=1e-4), weight
        assert moved.foothold_offset_m[0] == pytest.approx(offset, abs=1e-4), weight
    with pytest.raises(ValueError, match="landing_weight"):
        cal.Calibrate(target=None, baseline=None, baseline_config=config, landing_weight=1.5)


def test_sway_is_the_alternation_of_the_lateral_velocity_by_diagonal():
    commands = np.full(20, 0.6)
    v = np.zeros((20, 3))
    v[:, 0] = 0.6
    v[:, 1] = np.where(np.arange(20) % 2 == 0, 0.1, -0.1)
    stats = cal.sway(_dataset(commands, commands, 0.3, v_com=v))
    assert stats[0.6]["vy_alternation_mps"] == pytest.approx(0.1)


# The knobs in the controller's tick.

def _standing_state():
    from test_controller import _standing_state as standing
    return standing()


def _ticks(config, command, n=400):
    from quadstep.controller.trot import TrotController, TrotMemory, default_memory
    controller = TrotController(config)
    memory, state = default_memory(), _standing_state()
    for k in range(n):
        memory = controller.tick(memory, k * 0.005, state, np.full(4, 57.0), command)
    return TrotMemory(memory)


def test_forward_gain_by_speed_scales_the_reference():
    config = ControllerConfig(forward_gain_speeds_mps=[0.2, 1.0], forward_gain_values=[0.8, 1.0])
    np.testing.assert_allclose(_ticks(config, [0.6, 0.1, 0.0]).reference, [0.54, 0.1, 0.0],
                               atol=1e-5)
    np.testing.assert_allclose(_ticks(config, [0.1, 0.0, 0.0]).reference, [0.08, 0.0, 0.0],
                               atol=1e-5)   # held below the first speed


def test_nominal_footholds_move_by_the_offsets():
    from quadstep.controller.trot import nominal_footholds_B
    nominal = aliengo.STAND_FEET_B[:, :2]
    moved = nominal_footholds_B([0.01, 0.02, -0.03], [0.0, 0.01, 0.0], 0.005, -0.5)
    # Front feet forward by the stance length's 0.005, rear feet back by it.
    np.testing.assert_allclose(moved[:, 0], nominal[:, 0] + 0.01 + [0.005, 0.005, -0.005, -0.005])
    # FL, FR, RL, RR: front outward by 0.02 + 0.01 * 0.5, rear inward by 0.03.
    np.testing.assert_allclose(np.abs(moved[:, 1]) - np.abs(nominal[:, 1]),
                               [0.025, 0.025, -0.03, -0.03])


def test_the_footholds_knobs_reach_the_swing_and_their_neutral_values_change_nothing():
    default = _ticks(ControllerConfig(), [0.5, 0.0, 0.0], n=30)
    assert default.gait_mode == 1 and 0 < default.swing_phase < 0.5   # swinging
    half_stance = 0.5 * (0.28 + 2 * 0.04)
    same = _ticks(ControllerConfig(raibert_feedforward_s=half_stance), [0.5, 0.0, 0.0], n=30)
    np.testing.assert_array_equal(same[:], default[:])
    for knob in ({"raibert_feedforward_s": 0.1}, {"foothold_offset_m": [0.02, 0.0, 0.0]},
                 {"foothold_offset_per_speed_s": [0.0, 0.03, 0.0]},
                 {"stance_length_offset_m": 0.01}):
        moved = _ticks(ControllerConfig(**knob), [0.5, 0.0, 0.0], n=30)
        assert not np.array_equal(moved.q_desired, default.q_desired), knob


# Recovery of known parameters from the surrogate's own data (a synthetic ground truth).

TRUTH = dict(swing_duration_s=0.24, forward_gain_speeds_mps=[0.3, 0.9],
             forward_gain_values=[0.85, 0.95], raibert_feedforward_s=0.14,
             foothold_offset_m=[-0.02, 0.0, 0.0], response_time_constant_s=0.2)


@pytest.mark.slow
def test_calibration_recovers_known_parameters_from_the_surrogates_own_data():
    from quadstep.evaluation.collect import Episode, RunEpisode
    from quadstep.motion_models.dataset import concatenate_samples, read_dataset
    from quadstep.scenario import Scenario
    truth = dc.replace(ControllerConfig(), **TRUTH)
    scenario = Scenario(controller=truth)
    # About 25 s simulated: steady at two speeds, then changes held three steps or more;
    # the calibration's own runs simulate about 20 s more.
    episodes = [Episode(f"steady_{v}", "steady", np.array([[v, 0.0, 0.0]]), np.array([4.0]),
                        seed=i) for i, v in enumerate((0.3, 0.9))]
    changes = [0.2, 0.7, 0.3, 0.9, 0.4, 0.8, 0.2, 0.6, 0.1, 0.7, 0.3, 1.0, 0.5, 0.0, 0.6]
    episodes.append(Episode("changes", "transitions",
                            np.array([[v, 0.0, 0.0] for v in changes]),
                            np.full(len(changes), 0.95), seed=7))
    parts = [RunEpisode(e, scenario)[0] for e in episodes]
    target = FootstepDataset(concatenate_samples(parts), {})
    baseline = read_dataset(SURROGATE)
    # One refining round and the verification: two steady runs each.
    config, report = cal.Calibrate(
        target, baseline, ControllerConfig(), iterations=1, speeds=(0.3, 0.9),
        simulate=lambda config, speeds: cal.SimulateSteady(config, speeds, hold_s=4.0))
    assert config.swing_duration_s == pytest.approx(0.24, abs=0.005)
    np.testing.assert_allclose(np.interp([0.3, 0.9], config.forward_gain_speeds_mps,
                                         config.forward_gain_values), [0.85, 0.95], atol=0.02)
    assert config.raibert_feedforward_s == pytest.approx(0.14, abs=0.015)
    assert config.foothold_offset_m[0] == pytest.approx(-0.02, abs=0.006)
    assert config.response_time_constant_s == pytest.approx(0.2, abs=0.05)
    # What it did not fit stays the baseline's.
    assert config.swing_clearance_m == ControllerConfig().swing_clearance_m
    assert config.raibert_gain_s == ControllerConfig().raibert_gain_s
    assert report["parameters"]["before"]["swing_duration_s"] == 0.28
    assert len(report["iterations"]) == 2 and report["verification"]["n"] > 10


# The command line.

def _run(argv, capsys):
    from quadstep.cli import main
    code = main(["calibrate", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_cli_writes_a_scenario_file_a_scenario_can_load_and_a_report(tmp_path, capsys):
    from quadstep.scenario import LoadScenario
    out = tmp_path / "real.yaml"
    code, text, err = _run(["--data", REAL_TRAIN, "--out", str(out), "--iterations", "0"], capsys)
    assert code == 0, err
    assert "swing_duration_s" in text
    config = LoadScenario(str(out), "calibrated").controller
    assert config.swing_duration_s == pytest.approx(0.26, abs=0.005)   # the robot's 0.30 s step
    assert len(config.forward_gain_speeds_mps) >= 5
    # The robot's steady under-tracking: 0.93-0.95 of the command on 2023-02-05.
    assert 0.9 < min(config.forward_gain_values) and max(config.forward_gain_values) < 0.97
    report = json.loads((tmp_path / "real.json").read_text())
    assert report["parameters"]["before"]["swing_duration_s"] == 0.28
    assert report["statistics"]["target"]["step_period_s"] == pytest.approx(0.30, abs=0.005)
    # A second run must not replace it silently.
    code, _, err = _run(["--data", REAL_TRAIN, "--out", str(out), "--iterations", "0"], capsys)
    assert code == 2 and "--out" in err and "--force" in err


@pytest.mark.parametrize("argv, message", [
    (["--data", "no/such/dataset"], "no/such/dataset: no such folder"),
    (["--data", REAL_TRAIN, "--out", "no/such/folder/c.yaml"], "does not exist"),
    (["--data", REAL_TRAIN, "--out", "{tmp}"], "is a folder"),
    (["--data", REAL_TRAIN, "--out", "{tmp}/a.yaml", "--report", "{tmp}/a.yaml"],
     "same file as --out"),
    (["--data", REAL_TRAIN, "--out", "{tmp}/a.yaml", "--iterations", "-1"], "--iterations"),
    (["--data", REAL_TRAIN, "--out", "{tmp}/a.yaml", "--landing-weight", "1.5"],
     "--landing-weight must be in [0, 1]"),
    (["--data", REAL_TRAIN, "--out", "{tmp}/a.yaml", "--baseline", REAL_TRAIN],
     "names no controller configuration"),
])
def test_cli_bad_input_exits_2_with_one_line_before_any_work(argv, message, tmp_path, capsys,
                                                             monkeypatch):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    monkeypatch.chdir(tmp_path)         # where the default output folder would be made
    code, _, err = _run(argv, capsys)
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "a.yaml").exists()
    assert not (tmp_path / "out").exists()      # nothing half-made: not even the folder
