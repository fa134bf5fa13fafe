"""The committed real-robot models: loadable, reproducible from the committed datasets, forward-only."""

import json
import os
import subprocess
import sys

import numpy as np
from numpy.testing import assert_allclose

from quadstep import resource_path
from quadstep.motion_models import MotionModelSet, read_dataset
from quadstep.motion_models.fitting import fit_model_set

MODELS = resource_path("models", "motion", "aliengo_real")
TRAIN = resource_path("data", "aliengo_real", "train")
TEST = resource_path("data", "aliengo_real", "test")


def test_fit_on_the_committed_data_reproduces_the_committed_models():
    # the linear variants (poly2 and bayes take longer; their numpy evaluation is tested
    # elsewhere); one model for both diagonals, as committed (`fit --pooled`: the real robot
    # hardly sways, and a model per diagonal predicts its test day no better, data/README.md)
    documents, report = fit_model_set(read_dataset(TRAIN), read_dataset(TEST),
                                      variants=("full", "no_history", "no_feet"),
                                      per_diagonal=False)
    meta = json.load(open(os.path.join(MODELS, "meta.json")))
    for model in ("cdm", "fdm", "cvm"):
        for variant in ("full", "no_history", "no_feet"):
            value = meta["report"]["rmse"][model][variant]
            assert_allclose(report["rmse"][model][variant], value, rtol=1e-9)
        committed = json.load(open(os.path.join(MODELS, f"{model}.json")))
        assert_allclose(np.array(documents[model]["variants"]["full"]["coef"]),
                        np.array(committed["variants"]["full"]["coef"]), rtol=1e-7, atol=1e-10)
    assert meta["dataset_sha256"] == read_dataset(TRAIN).sha256


def test_real_models_are_forward_only_and_plausible():
    models = MotionModelSet.load(MODELS)
    assert set(models.untrained_inputs) == {"v_ref_vy_mps", "v_ref_yaw_rate_radps",
                                            "v_ref_prev_vy_mps", "v_ref_prev_yaw_rate_radps"}
    feet = [0.245, 0.129, 0.246, -0.129, -0.252, 0.131, -0.251, -0.129]
    pred = models.predict([0.5 * 0.95, 0, 0], [0.5 * 0.95, 0, 0], [0.5, 0, 0], [0.5, 0, 0], feet)
    # steady 0.5 m/s trot, one step of about 0.3 s: CoM about 0.14 m, the swing feet twice that
    assert 0.12 < pred.com_displacement_B[0, 0] < 0.17
    assert 0.25 < pred.foot_displacement_B[0, 0] < 0.34
    assert abs(pred.com_velocity_B[0, 0] - 0.5) < 0.06


def test_score_cli_on_the_test_day_matches_the_report(tmp_path):
    out = tmp_path / "s.json"
    subprocess.run([sys.executable, "-m", "quadstep", "score", "--models", MODELS, "--data", TEST,
                    "--json", str(out)], check=True, capture_output=True)
    result = json.loads(out.read_text())
    meta = json.load(open(os.path.join(MODELS, "meta.json")))
    for model in ("cdm", "fdm", "cvm"):
        assert_allclose(result["rmse"][model], meta["report"]["rmse"][model]["full"], rtol=1e-9)
