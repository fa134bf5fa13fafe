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
    truth = np.array([0.03, 0.04, 0.4, 0.2, 0.0, 0.1])
    X = error_features(dv, dh, vy, wz)
    error = X @ truth * rng.uniform(0.5, 1.5, n)          # mean 1: the mean is X @ truth
    model = FootholdErrorModel.fit(X, error)
    assert_allclose(model.coef, truth, rtol=0.05, atol=0.01)
    assert_allclose(model.sigma(dv[:5], dh[:5], vy[:5], wz[:5]), X[:5] @ model.coef)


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
    FootholdErrorModel([0.03, 0.04, 0.4, 0.2, 0.0, 0.1], {"source": "test"}).save(str(folder))
    loaded = MotionModelSet.load(str(folder)).foothold_error
    assert_allclose(loaded.coef, [0.03, 0.04, 0.4, 0.2, 0.0, 0.1])
    assert loaded.meta == {"source": "test"}


def test_negative_or_missing_coefficients_are_refused():
    with pytest.raises(UsageError, match="non-negative"):
        FootholdErrorModel([0.03, -0.1, 0, 0, 0, 0])
    with pytest.raises(UsageError, match="non-negative"):
        FootholdErrorModel([0.03, np.nan, 0, 0, 0, 0])
