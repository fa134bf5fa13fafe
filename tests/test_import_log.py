"""`quadstep import-log --format aliengo-footsteps` on excerpts of the three real files.

tests/data/aliengo_excerpts/ holds consecutive rows of each file (unchanged), except
that in the transitions excerpt row 4's swing flags were set both False and row 9 is
a record cut after 200 characters and glued to the next (the logger's corruption).
"""

import os

import numpy as np
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from quadstep.cli import main
from quadstep.motion_models.dataset import read_dataset
from quadstep.motion_models.importers.aliengo_footsteps import import_lines

HERE = os.path.join(os.path.dirname(__file__), "data", "aliengo_excerpts")


def _lines(name):
    with open(os.path.join(HERE, name + ".csv")) as f:
        return f.read().splitlines()


def _row(line):
    fields = line.split(",")
    return np.array([float(v) for v in fields[:46]]), (fields[46] == "True", fields[47] == "True")


def test_steady_excerpt_turn_on_the_spot():
    # rows 0-7 walk at 0.2-0.3 m/s; command 0.0 from row 8; the robot turns on the spot from row 8 to 9 on.
    samples, dropped, kept = import_lines(_lines("2023-02-05-steady"), "2023-02-05-steady")
    assert dropped == {"malformed_line": 0, "session_start": 1, "session_break": 1,
                       "swing_flags_both_false": 0, "turn_on_the_spot": 4}
    assert kept == 11                       # rows 1..11; rows 12..15 turn (0.06-0.15 rad per step)
    assert list(samples["v_ref_vx_mps"]) == [0.2, 0.2, 0.3, 0.3, 0.3, 0.3, 0.3, 0.0, 0.0, 0.0, 0.0]


def test_steady_excerpt_sample_values():
    lines = _lines("2023-02-05-steady")
    samples, _, _ = import_lines(lines, "2023-02-05-steady")
    rows = [_row(line) for line in lines]
    # the first kept sample: touchdown t = row 1, history row 0, next row 2
    (prev, _), (now, _), (nxt, flags_next) = rows[0], rows[1], rows[2]
    k = 0
    assert samples["time_s"][k] == now[0]
    assert samples["run_id"][k] == "2023-02-05-steady/s000"
    assert_allclose(samples["dt_s"][k], nxt[0] - now[0])
    assert_allclose([samples[c][k] for c in ("v_ref_vx_mps", "v_ref_vy_mps", "v_ref_yaw_rate_radps")], now[1:4])
    assert_allclose([samples[c][k] for c in ("v_ref_prev_vx_mps", "v_ref_prev_vy_mps", "v_ref_prev_yaw_rate_radps")], prev[1:4])
    assert_allclose([samples[c][k] for c in ("v_com_vx_mps", "v_com_vy_mps", "v_com_yaw_rate_radps")], now[[19, 20, 22]])
    assert_allclose([samples[c][k] for c in ("v_com_prev_vx_mps", "v_com_prev_vy_mps", "v_com_prev_yaw_rate_radps")], prev[[19, 20, 22]])
    assert_allclose([samples[c][k] for c in ("v_com_next_vx_mps", "v_com_next_vy_mps", "v_com_next_yaw_rate_radps")], nxt[[19, 20, 22]])
    assert_allclose([samples["foot_FR_x_m"][k], samples["foot_RL_y_m"][k]], [now[7], now[11]])
    # independent geometry: scipy's scalar-last quaternion, heading frame at t
    R_now = Rotation.from_quat(now[39:43]).as_matrix()
    R_next = Rotation.from_quat(nxt[39:43]).as_matrix()
    yaw_now = Rotation.from_quat(now[39:43]).as_euler("ZYX")[0]
    yaw_next = Rotation.from_quat(nxt[39:43]).as_euler("ZYX")[0]
    assert abs(yaw_now - now[45]) < 1e-3                      # agrees with the logged IMU yaw
    c, s = np.cos(yaw_now), np.sin(yaw_now)
    to_heading = np.array([[c, s], [-s, c]])
    dp = to_heading @ (nxt[16:18] - now[16:18])
    assert_allclose([samples["com_dx_m"][k], samples["com_dy_m"][k]], dp, atol=1e-12)
    assert_allclose(samples["com_dyaw_rad"][k], yaw_next - yaw_now, atol=1e-12)
    feet_now = now[16:18] + (R_now @ now[4:16].reshape(4, 3).T).T[:, :2]
    feet_next = nxt[16:18] + (R_next @ nxt[4:16].reshape(4, 3).T).T[:, :2]
    feet_d = (to_heading @ (feet_next - feet_now).T).T
    assert_allclose([samples["foot_FL_dx_m"][k], samples["foot_RR_dy_m"][k]], [feet_d[0, 0], feet_d[3, 1]], atol=1e-12)
    pair = (0, 3) if flags_next[0] else (1, 2)
    assert samples["swing_diagonal"][k] == (0 if flags_next[0] else 1)
    assert_allclose(samples["swing_foot_dx_m"][k], feet_d[list(pair), 0].mean(), atol=1e-12)
    assert samples["swing_foot_dx_m"][k] > 0.05 > abs(feet_d[[p for p in range(4) if p not in pair], 0]).max()


def test_session_break_excerpt():
    # rows 0-5 one session, 0.6 s gap, rows 6-11 a second one (command 0.0 and turning from row 7)
    samples, dropped, kept = import_lines(_lines("2023-01-31-steady"), "2023-01-31-steady")
    assert dropped["session_start"] == 2 and dropped["session_break"] == 2
    assert kept == 4 and dropped["turn_on_the_spot"] == 4
    assert list(samples["run_id"]) == ["2023-01-31-steady/s000"] * 4
    assert np.all(samples["dt_s"] <= 0.4)


def test_corrupted_line_and_both_flags_false():
    samples, dropped, kept = import_lines(_lines("2023-02-05-transitions"), "t")
    # 15 lines: the glued line is malformed and splits the file into two sessions (0-8, 10-14; malformed lines are no session);
    # row 4 (both flags False) and row 3 (its next swing unknown) are dropped.
    assert dropped == {"malformed_line": 1, "session_start": 2, "session_break": 2,
                       "swing_flags_both_false": 2, "turn_on_the_spot": 0}
    assert kept == 8 and kept + sum(dropped.values()) == 15
    assert sorted(set(samples["run_id"])) == ["t/s000", "t/s001"]


def test_cli_import_writes_dataset_and_prints_counts(tmp_path, capsys):
    out = tmp_path / "real"
    files = [os.path.join(HERE, n + ".csv") for n in ("2023-02-05-transitions", "2023-02-05-steady", "2023-01-31-steady")]
    assert main(["import-log", "--format", "aliengo-footsteps", *files, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "kept 23 footsteps of 44 rows" in text and "turn_on_the_spot" in text
    data = read_dataset(str(out))
    assert len(data) == 23
    assert data.meta["import"]["dropped"]["malformed_line"] == 1
    assert data.meta["controller"]["id"] == "unitree-aliengo-builtin-trot"
    assert len(data.meta["source"]["files"]) == 3


def test_cli_import_bad_input(tmp_path, capsys):
    assert main(["import-log", "--format", "aliengo-footsteps", str(tmp_path / "nope.csv"),
                 "--out", str(tmp_path / "d")]) == 2
    assert "nope.csv: no such file" in capsys.readouterr().err
    garbage = tmp_path / "garbage.csv"
    garbage.write_text("1,2,3\nnot,a,log\n")
    assert main(["import-log", "--format", "aliengo-footsteps", str(garbage), "--out", str(tmp_path / "d")]) == 2
    assert "no footstep kept" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


# --- the drop rules on constructed rows: each test fails when its rule is removed ---

def _log_row(t, *, vx_cmd=0.5, yaw_cmd=0.0, x=0.0, y=0.0, yaw=0.0, vx=0.5, flags=("True", "False")):
    feet = [0.245, 0.129, -0.37, 0.246, -0.129, -0.37, -0.252, 0.131, -0.37, -0.251, -0.129, -0.37]
    values = ([t, vx_cmd, 0.0, yaw_cmd] + feet + [x, y, 0.37, vx, 0.0, 0.0, 0.0] + [0.0] * 12 + [65.0] * 4
              + [0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2), 0.0, 0.0, yaw])
    return ",".join(repr(float(v)) for v in values) + "," + ",".join(flags)


def _walk(n, t0=100.0, dt=0.3, overrides=None):
    """n rows of straight walking at 0.5 m/s, diagonals alternating; overrides: {row: {field: value}}."""
    rows = []
    for i in range(n):
        fields = dict(x=0.15 * i, flags=("True", "False") if i % 2 else ("False", "True"))
        fields.update((overrides or {}).get(i, {}))
        rows.append(_log_row(t0 + dt * i, **fields))
    return rows


def _reasons(lines, **options):
    return import_lines(lines, "c", **options)[1:]


def test_rule_clean_walk_keeps_all_but_the_ends():
    dropped, kept = _reasons(_walk(8))
    assert kept == 6 and dropped["session_start"] == 1 and dropped["session_break"] == 1


def test_rule_malformed_line_ends_the_session():
    lines = _walk(9)
    lines[4] = lines[4].rsplit(",", 1)[0]                 # 47 fields
    dropped, kept = _reasons(lines)
    assert dropped["malformed_line"] == 1
    # rows 0-3 and 5-8: two sessions, each losing its first and last row
    assert dropped["session_start"] == 2 and dropped["session_break"] == 2 and kept == 4


def test_rule_session_gap():
    lines = _walk(4) + _walk(4, t0=100.0 + 0.3 * 3 + 0.5)  # 0.5 s > 0.4 s between the two blocks
    dropped, kept = _reasons(lines)
    assert dropped["session_start"] == 2 and dropped["session_break"] == 2 and kept == 4
    samples, _, _ = import_lines(lines, "c")
    assert sorted(set(samples["run_id"])) == ["c/s000", "c/s001"]


def test_rule_swing_flags_both_false_at_t_and_at_t_plus_1():
    dropped, kept = _reasons(_walk(8, overrides={4: dict(flags=("False", "False"))}))
    assert dropped["swing_flags_both_false"] == 2 and kept == 4     # rows 3 (its t+1) and 4 (its t)


def test_rule_turn_on_the_spot():
    # rows 0-9 at command 0.0, standing still; the heading turns 0.1 rad from row 4 to 5
    stand = {i: dict(vx_cmd=0.0, vx=0.0, x=0.0, yaw=0.1 if i >= 5 else 0.0) for i in range(10)}
    dropped, kept = _reasons(_walk(10, overrides=stand))
    assert dropped["turn_on_the_spot"] == 2 and kept == 6           # rows 4 (t -> t+1) and 5 (t-1 -> t)
    dropped, kept = _reasons(_walk(10, overrides=stand), turn_rule="step")
    assert dropped["turn_on_the_spot"] == 1 and kept == 7           # only row 4, whose step turns
    # below the threshold, or with a yaw-rate command, it is no turn on the spot
    small = {i: dict(stand[i], yaw=0.02 if i >= 5 else 0.0) for i in range(10)}
    assert _reasons(_walk(10, overrides=small))[0]["turn_on_the_spot"] == 0
    commanded = {i: dict(stand[i], yaw_cmd=0.3) for i in range(10)}
    assert _reasons(_walk(10, overrides=commanded))[0]["turn_on_the_spot"] == 0


def test_velocity_definitions():
    lines = _walk(8, overrides={3: dict(vx=0.9)})                  # one noisy estimate at row 3
    base, _, _ = import_lines(lines, "c", velocity="sample")
    assert_allclose(base["v_com_next_vx_mps"][1], 0.9)    # sample 1 is touchdown row 2
    window, dropped, kept = import_lines(lines, "c", velocity="window")
    assert dropped["session_start"] == 2 and kept == 5    # v_com(t-1) needs rows t-2 and t-1
    assert_allclose(window["v_com_vx_mps"][:2], [0.5, 0.7])   # rows 2, 3
    odometry, _, _ = import_lines(lines, "c", velocity="odometry")
    assert_allclose(odometry["v_com_vx_mps"], 0.5, atol=1e-9)  # 0.15 m per 0.3 s, whatever the estimate says
    assert_allclose(odometry["v_com_next_vx_mps"], 0.5, atol=1e-9)
    turned = _walk(8, overrides={i: dict(yaw=0.5, x=0.15 * i * np.cos(0.5), y=0.15 * i * np.sin(0.5)) for i in range(8)})
    assert_allclose(import_lines(turned, "c", velocity="odometry")[0]["v_com_vx_mps"], 0.5, atol=1e-9)  # heading frame


def test_velocity_definition_recorded_and_checked(tmp_path, capsys):
    log = tmp_path / "walk.csv"
    # Long enough for a model per swing diagonal (30 training samples each).
    varied = {i: dict(vx=0.5 + 0.01 * (i % 7), vx_cmd=0.4 + 0.1 * (i % 3)) for i in range(80)}
    log.write_text("\n".join(_walk(80, overrides=varied) + _walk(80, t0=200.0, overrides=varied)) + "\n")
    for velocity in ("sample", "odometry"):
        assert main(["import-log", "--format", "aliengo-footsteps", str(log), "--velocity", velocity,
                     "--out", str(tmp_path / velocity)]) == 0
        assert read_dataset(str(tmp_path / velocity)).meta["velocity_definition"] == velocity
    assert main(["fit", "--data", str(tmp_path / "sample"), "--out", str(tmp_path / "models")]) == 0
    capsys.readouterr()
    assert main(["score", "--models", str(tmp_path / "models"), "--data", str(tmp_path / "odometry")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "velocity definition 'sample'" in err and "'odometry'" in err
    assert main(["fit", "--data", str(tmp_path / "sample"), "--test", str(tmp_path / "odometry"),
                 "--out", str(tmp_path / "m2")]) == 2


def test_velocity_filtered():
    # f(t) = w s(t) + (1 - w) f(t-1) within a session, f = s at its first row
    lines = _walk(8, overrides={3: dict(vx=0.9)})                  # one noisy estimate at row 3
    filtered, dropped, kept = import_lines(lines, "c", velocity="filtered", filter_weight=0.5)
    sample, dropped_sample, kept_sample = import_lines(lines, "c", velocity="sample")
    assert kept == kept_sample == 6 and dropped == dropped_sample   # it needs no more history than sample
    assert_allclose(filtered["v_com_vx_mps"], [0.5, 0.5, 0.7, 0.6, 0.55, 0.525])      # rows 1..6
    assert_allclose(filtered["v_com_prev_vx_mps"], [0.5, 0.5, 0.5, 0.7, 0.6, 0.55])   # rows 0..5
    assert_allclose(filtered["v_com_next_vx_mps"], [0.5, 0.7, 0.6, 0.55, 0.525, 0.5125])
    # the newest estimate is still in the inputs: s(t) = (f(t) - (1 - w) f(t-1)) / w
    assert_allclose((filtered["v_com_vx_mps"] - 0.5 * filtered["v_com_prev_vx_mps"]) / 0.5, sample["v_com_vx_mps"])
    # w = 1 is the sample definition; the filter starts again after a session break
    one, _, _ = import_lines(lines, "c", velocity="filtered", filter_weight=1.0)
    for column in ("v_com_vx_mps", "v_com_prev_vx_mps", "v_com_next_vx_mps"):
        assert_allclose(one[column], sample[column])
    two = _walk(4, overrides={2: dict(vx=0.9)}) + _walk(4, t0=102.0)
    after, _, _ = import_lines(two, "c", velocity="filtered", filter_weight=0.5)
    assert_allclose(after["v_com_prev_vx_mps"][after["run_id"] == "c/s001"], [0.5, 0.5])


def test_velocity_filtered_recorded_and_checked(tmp_path, capsys):
    import pytest
    from quadstep.errors import UsageError
    with pytest.raises(UsageError):
        import_lines(_walk(8), "c", velocity="filtered", filter_weight=0.0)
    log = tmp_path / "walk.csv"
    log.write_text("\n".join(_walk(12)) + "\n")
    assert main(["import-log", "--format", "aliengo-footsteps", str(log), "--velocity", "filtered",
                 "--filter-weight", "0.7", "--out", str(tmp_path / "f")]) == 0
    meta = read_dataset(str(tmp_path / "f")).meta
    assert meta["velocity_definition"] == "filtered:0.7" and meta["import"]["filter_weight"] == 0.7
    assert main(["import-log", "--format", "aliengo-footsteps", str(log), "--out", str(tmp_path / "s")]) == 0
    assert read_dataset(str(tmp_path / "s")).meta["velocity_definition"] == "sample"
    assert "filter_weight" not in read_dataset(str(tmp_path / "s")).meta["import"]
