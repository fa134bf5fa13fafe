"""The terrain boxes and the exact ground-truth height agree, at known points and edges."""

import numpy as np
from numpy.testing import assert_allclose

from quadstep.scenario import LoadScenario, LoadScenarioFromString
from quadstep.terrain import PIT_TOP_Z, Terrain3D


def _terrain(name):
    return Terrain3D.from_scenario(LoadScenario(None, name))


def test_scenario_1_heights_including_edges():
    terrain = _terrain("scenario_1")
    x = np.array([0.0, 0.99, 1.00, 1.05, 1.10, 1.11, 2.00 + 1e-6, 2.07, 2.15, 2.2])
    expected = [0.0, 0.0, 0.0, PIT_TOP_Z, 0.0, 0.0, PIT_TOP_Z, PIT_TOP_Z, 0.0, 0.0]
    assert_allclose(terrain.height_at(x, np.zeros_like(x)), expected)
    # Symmetric gaps span the whole width.
    assert_allclose(terrain.height_at([1.05, 1.05], [-0.59, 0.59]), [PIT_TOP_Z] * 2)


def test_off_the_walkway_there_is_no_ground():
    terrain = _terrain("scenario_1")
    assert np.all(np.isneginf(terrain.height_at([0.0, -1.5, 5.0], [0.7, 0.0, 0.0])))


def test_scenario_2_asymmetric_gaps_and_step():
    terrain = _terrain("scenario_2")
    assert_allclose(terrain.height_at([1.07, 1.07], [0.2, -0.2]), [PIT_TOP_Z, 0.0])
    assert_allclose(terrain.height_at([1.67, 1.67], [0.2, -0.2]), [0.0, PIT_TOP_Z])
    assert_allclose(terrain.height_at([2.29, 2.30, 2.6, 2.90, 2.91], [0.0] * 5),
                    [0.0, 0.06, 0.06, 0.06, 0.0])


def test_stairs_heights():
    terrain = _terrain("stairs")
    assert_allclose(terrain.height_at([0.5, 1.1, 1.4, 2.0, 2.7], [0.1] * 5),
                    [0.0, 0.05, 0.10, 0.15, 0.0])


def test_step_over_gap_bridges_it_and_box_adds():
    scenario = LoadScenarioFromString(
        "s:\n  terrain:\n    features:\n"
        "    - !Gap {x: 1.0, width: 0.2}\n"
        "    - !Step {x: 0.9, length: 0.5, height: 0.04, y_max: 0.0}\n"
        "    - !Box {center: [2.0, 0.3, 0.02], size: [0.2, 0.2, 0.04]}\n", "s")
    terrain = Terrain3D.from_scenario(scenario)
    assert_allclose(terrain.height_at([1.1, 1.1, 2.0, 2.0], [-0.2, 0.2, 0.3, -0.3]),
                    [0.04, PIT_TOP_Z, 0.04, 0.0])


def test_unsafe_foothold_ground_truth():
    terrain = _terrain("scenario_2")
    # In the left gap; 1 cm before its edge; 3 cm before it; on the step's top near its
    # edge; in the middle of the step; far from everything.
    x = np.array([1.07, 0.99, 0.97, 2.31, 2.60, 0.50])
    y = np.array([0.30, 0.30, 0.30, 0.00, 0.00, 0.00])
    assert terrain.is_unsafe_foothold(x, y).tolist() == [True, True, False, True, False, False]
    # The right side of the left gap's x is safe (the gap is only under y >= 0).
    assert not terrain.is_unsafe_foothold(1.07, -0.30)


def test_open_ground_is_flat_everywhere():
    scenario = LoadScenarioFromString("s:\n  terrain: {open_ground: true}\n", "s")
    terrain = Terrain3D.from_scenario(scenario)
    assert_allclose(terrain.height_at([0.0, 50.0, -50.0], [0.0, 50.0, -40.0]), 0.0)
