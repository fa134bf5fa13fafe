"""analysis/closed_loop_data.py's level-footstep rule on constructed touchdowns."""

import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                "analysis"))
import closed_loop_data  # noqa: E402

from quadstep.motion_models.touchdowns import TouchdownRecord  # noqa: E402

# Feet about the CoM, base frame: FL, FR, RL, RR.
FEET = np.array([[0.24, 0.13, -0.38], [0.24, -0.13, -0.38],
                 [-0.24, 0.13, -0.38], [-0.24, -0.13, -0.38]])


def _record(x, t):
    return TouchdownRecord(time_s=t, p_com_W=np.array([x, 0.0, 0.38]), yaw=0.0,
                           v_com_B=np.array([0.5, 0.0, 0.0]), feet_rel_B=FEET.copy(),
                           R_WB=np.eye(3), swing_diagonal=0, command_before=np.zeros(3))


def _step_at(x_edge, height):
    """Ground: 0 before x_edge, `height` from it on."""
    return lambda x, y: np.where(np.asarray(x) >= x_edge, height, 0.0)


def test_a_footstep_is_level_only_with_all_eight_feet_on_one_level():
    # CoM at 0, 0.15, 0.30, 0.45 m: front feet at 0.24-0.69, rear at -0.24-0.21.
    records = [_record(0.15 * k, 0.3 * k) for k in range(4)]
    level = closed_loop_data.level_footsteps(records, _step_at(0.6, 0.04), 0.01)
    # The front feet reach x >= 0.6 at the fourth touchdown (0.45 + 0.24): only the last
    # footstep ends with feet on two levels.
    assert level.tolist() == [True, True, False]


def test_the_tolerance_decides_a_small_level_change():
    records = [_record(0.15 * k, 0.3 * k) for k in range(4)]
    assert closed_loop_data.level_footsteps(records, _step_at(0.5, 0.008), 0.01).all()
    assert not closed_loop_data.level_footsteps(records, _step_at(0.5, 0.012), 0.01)[-1]


def test_a_foot_over_a_gap_is_not_level():
    records = [_record(0.15 * k, 0.3 * k) for k in range(3)]
    gap = lambda x, y: np.where(np.abs(np.asarray(x) - 0.54) < 0.05, np.nan, 0.0)  # noqa: E731
    # Only the third touchdown's FL / FR feet (0.30 + 0.24 = 0.54) are over the gap.
    assert closed_loop_data.level_footsteps(records, gap, 0.01).tolist() == [True, False]


def test_fewer_than_two_touchdowns_make_no_footstep():
    assert closed_loop_data.level_footsteps([_record(0.0, 0.0)], _step_at(0.5, 0.0),
                                            0.01).shape == (0,)


def test_bad_flags_exit_2_before_any_walk_and_write_nothing(tmp_path, capsys):
    out = tmp_path / "data"
    assert closed_loop_data.main(["--walks", "0", "--out", str(out)]) == 2
    assert "--walks must be at least 1" in capsys.readouterr().err
    assert closed_loop_data.main(["--closed-loop-only", "--base", str(tmp_path), "--out",
                                  str(out)]) == 2
    assert "drop --base" in capsys.readouterr().err
    assert closed_loop_data.main(["--level-tolerance", "-1", "--out", str(out)]) == 2
    assert not out.exists()
