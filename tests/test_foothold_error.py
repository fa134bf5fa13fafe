"""The heteroscedastic foothold error model: fit on data with a known answer, storage."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from quadstep.errors import UsageError
from quadstep.motion_models import MotionModelSet
from quadstep.motion_models.foothold_error import FootholdErrorModel, error_features


def test_fit_recovers_known_coefficients():
    rng = np.random.default_rng(0)
    n = 4000
    dv, dh = rng.uniform(-1, 1, n), rng.uniform(-0.08, 0.08, n)
    vy, wz = rng.choice([0.0, 0.1], n), rng.choice([0.0, 0.1], n)
    com_vy = rng.uniform(-0.4, 0.4, n)
    truth = np.array([0.03, 0.04, 0.4, 0.2, 0.0, 0.1, 0.05, 0.3])
    X = error_features(dv, dh, vy, wz, com_vy)
    error = X @ truth * rng.uniform(0.5, 1.5, n)          # mean 1: the mean is X @ truth
    model = FootholdErrorModel.fit(X, error)
    assert_allclose(model.coef, truth, rtol=0.05, atol=0.01)
    assert_allclose(model.sigma(dv[:5], dh[:5], vy[:5], wz[:5], com_vy[:5]), X[:5] @ model.coef)


def test_level_changes_beyond_a_step_count_as_none():
    # A foothold over a gap (0.3 m down) is no level change of the walking kind.
    X = error_features([0.0, 0.0], [-0.30, np.nan], [0.0, 0.0], [0.0, 0.0])
    assert_allclose(X[:, 2:4], 0.0)


def test_saved_with_a_model_set_and_loaded_with_it(tmp_path):
    from quadstep.motion_models import default_model_set_dir
    import shutil
    folder = tmp_path / "models"
    shutil.copytree(default_model_set_dir(), folder)
    (folder / "foothold_error.json").unlink(missing_ok=True)
    assert MotionModelSet.load(str(folder)).foothold_error is None
    FootholdErrorModel([0.03, 0.04, 0.4, 0.2, 0.0, 0.1, 0.02], {"source": "test"}).save(str(folder))
    loaded = MotionModelSet.load(str(folder)).foothold_error
    assert_allclose(loaded.coef, [0.03, 0.04, 0.4, 0.2, 0.0, 0.1, 0.02, 0.0])
    assert loaded.meta == {"source": "test"}


def test_negative_or_missing_coefficients_are_refused():
    with pytest.raises(UsageError, match="non-negative"):
        FootholdErrorModel([0.03, -0.1, 0, 0, 0, 0])
    with pytest.raises(UsageError, match="non-negative"):
        FootholdErrorModel([0.03, np.nan, 0, 0, 0, 0])


def _mixture_data(n, seed):
    """Errors drawn from a known mixture: a core Gaussian growing with the speed change and
    the level change, and a lurch of per-axis spread 0.06 m whose probability rises from
    1 % (level) to 50 % where a foot and its partner step down 5 cm apart."""
    from quadstep.motion_models.foothold_error import GAUSSIAN_MEAN_NORM, lurch_features
    rng = np.random.default_rng(seed)
    dv = rng.uniform(0.0, 1.0, n)
    dh, partner = rng.choice([0.0, 0.0, 0.0, -0.05, 0.04], n), rng.choice([0.0, 0.0, -0.05], n)
    X, L = error_features(dv, dh, np.zeros(n), np.zeros(n)), lurch_features(dv, dh, partner)
    truth = FootholdErrorModel([0.01, 0.02, 0.1, 0.1, 0.0, 0.0, 0.0], tail="mixture",
                               lurch_coef=(-4.6, 92.0, 0.0, 0.0, 0.0), lurch_spread_m=0.06)
    lurch = rng.uniform(size=n) < truth.lurch_probability(L)
    spread = np.where(lurch, 0.06, X @ truth.coef / GAUSSIAN_MEAN_NORM)
    return X, L, rng.normal(size=(n, 2)) * spread[:, None], truth


def test_the_mixture_fit_recovers_a_known_lurch():
    X, L, error, truth = _mixture_data(12000, 3)
    model = FootholdErrorModel.fit_mixture(X, L, error, iterations=60)
    assert model.tail == "mixture"
    assert_allclose(model.lurch_spread_m, 0.06, rtol=0.08)
    assert_allclose(model.coef[:4], truth.coef[:4], rtol=0.15, atol=0.003)
    assert model.coef[6] < 0.005
    # The lurch probability where it matters: level feet, and an uneven step down of 5 cm.
    from quadstep.motion_models.foothold_error import lurch_features
    cases = lurch_features([0.5, 0.5], [0.0, -0.05], [0.0, 0.0])
    assert_allclose(model.lurch_probability(cases), truth.lurch_probability(cases), atol=0.03)
    # Its tail holds the misses beyond 8 cm that the Gaussian alone cannot.
    beyond = float(np.mean(np.abs(error) > 0.08))
    assert abs(float(np.mean(model.beyond(X, 0.08, lurch_X=L))) - beyond) < 0.2 * beyond
    gaussian = FootholdErrorModel.fit(X, np.hypot(*error.T))
    assert float(np.mean(gaussian.beyond(X, 0.08))) < 0.5 * beyond
    assert (model.axis_log_likelihood(X, error, lurch_X=L)
            > gaussian.axis_log_likelihood(X, error, "gaussian"))


def test_a_mixture_model_round_trips_and_needs_its_spread(tmp_path):
    model = FootholdErrorModel([0.01, 0.02, 0.1, 0.1, 0.0, 0.0], {"k": 2}, "mixture",
                               (-4.0, 50.0, 1.0, 0.5, 0.2), 0.05)
    model.save(str(tmp_path))
    loaded = FootholdErrorModel.load(str(tmp_path))
    assert loaded.tail == "mixture" and loaded.meta == {"k": 2}
    assert_allclose(loaded.lurch_coef, model.lurch_coef)
    assert loaded.lurch_spread_m == 0.05
    with pytest.raises(UsageError, match="lurch_spread_m"):
        FootholdErrorModel([0.01, 0.0, 0.0, 0.0, 0.0, 0.0], tail="mixture")
    # The other tails never lurch.
    from quadstep.motion_models.foothold_error import lurch_features
    assert_allclose(FootholdErrorModel([0.01, 0, 0, 0, 0, 0]).lurch_probability(
        lurch_features([1.0], [-0.05], [0.0])), 0.0)


def test_a_file_of_the_six_features_before_the_acceleration_loads_with_zero_for_it(tmp_path):
    import json
    from quadstep.motion_models.foothold_error import FEATURES
    (tmp_path / "foothold_error.json").write_text(json.dumps(
        {"features": list(FEATURES[:6]), "coef": [0.02, 0.01, 0.1, 0.2, 0.0, 0.0],
         "tail": "laplace", "meta": {}}))
    loaded = FootholdErrorModel.load(str(tmp_path))
    assert_allclose(loaded.coef, [0.02, 0.01, 0.1, 0.2, 0.0, 0.0, 0.0, 0.0])
    # speeding up by 0.5 m/s and slowing down by as much then cost the same
    assert_allclose(loaded.sigma([0.5, -0.5], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]), 0.025)
    # and one of the seven before the sway, with zero for it
    (tmp_path / "foothold_error.json").write_text(json.dumps(
        {"features": list(FEATURES[:7]), "coef": [0.02, 0.01, 0.1, 0.2, 0.0, 0.0, 0.03],
         "tail": "gaussian", "meta": {}}))
    assert_allclose(FootholdErrorModel.load(str(tmp_path)).coef,
                    [0.02, 0.01, 0.1, 0.2, 0.0, 0.0, 0.03, 0.0])
    (tmp_path / "foothold_error.json").write_text(json.dumps(
        {"features": ["constant", "speed"], "coef": [0.02, 0.01], "meta": {}}))
    with pytest.raises(UsageError, match="features"):
        FootholdErrorModel.load(str(tmp_path))
