"""analysis/foothold_tail.py on constructed rows and data with known answers."""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                "analysis"))
import foothold_tail  # noqa: E402


def _row(name, t, foot, along, across, level, com=(0.0, 0.0)):
    return {"name": name, "map": "truth", "t": t, "foot": foot, "error_along": along,
            "error_across": across, "com_error_along": com[0], "com_error_across": com[1],
            "level_change": level}


def test_a_miss_beside_an_uneven_step_down_is_counted_for_both_feet():
    rows = []
    for k in range(10):       # level pairs, small errors
        rows += [_row("a", k, 0, 0.01, 0.0, 0.0), _row("a", k, 3, 0.0, 0.01, 0.0)]
    for k in range(4):        # one foot steps down 5 cm: both feet miss by 10 cm, twice
        big = 0.10 if k < 2 else 0.01
        rows += [_row("b", k, 0, big, 0.0, -0.05), _row("b", k, 3, big, 0.0, 0.0)]
    for k in range(2):        # both step down together, no miss
        rows += [_row("c", k, 1, 0.01, 0.0, -0.05), _row("c", k, 2, 0.01, 0.0, -0.05)]
    p = foothold_tail.by_partner(rows)
    assert p["both level"] == {"feet": 20, "beyond_8cm": 0.0}
    assert p["level, the other steps down"] == {"feet": 4, "beyond_8cm": 0.5}
    assert p["down, the other level"] == {"feet": 4, "beyond_8cm": 0.5}
    assert p["both step down"] == {"feet": 4, "beyond_8cm": 0.0}
    assert p["steps up"]["feet"] == 0 and p["steps up"]["beyond_8cm"] is None


def test_error_summary_reads_the_bias_and_the_shares():
    rows = [_row("a", k, 0, 0.0, -0.02, 0.0, com=(0.0, -0.02)) for k in range(9)]
    rows.append(_row("a", 9, 0, 0.09, 0.0, 0.0, com=(0.09, 0.01)))
    e = foothold_tail.error_summary(rows)
    assert e["across_mean_m"] == pytest.approx(-0.018)
    assert e["beyond_8cm"] == pytest.approx(0.1) and e["beyond_5cm"] == pytest.approx(0.1)
    assert e["com_error_median_m"]["foot beyond 8 cm"] == pytest.approx(np.hypot(0.09, 0.01))


def test_a_linear_dataset_leaves_no_residual_in_any_speed_change_bin(tmp_path):
    from test_motion_models import synthetic_dataset, true_models
    data = synthetic_dataset(tmp_path / "d", true_models(), n=400, speed_changes=True)
    residuals = foothold_tail.speed_change_residuals(data.path)
    for bins in residuals.values():
        assert all(abs(b["mean"]) < 1e-9 for b in bins if b["n"])
        assert sum(b["n"] for b in bins) == 400
