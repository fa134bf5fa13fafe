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
