"""The surrogate's motion models: the committed set matches its dataset and predicts the
committed sample; fitting the sample reproduces the pipeline's behaviour."""

import json
import os

import numpy as np

from quadstep import resource_path
from quadstep.motion_models import MotionModelSet, read_dataset
from quadstep.motion_models.fitting import fit_model_set

SAMPLE = os.path.join(os.path.dirname(__file__), "data", "surrogate_sample")
MODELS = resource_path("models", "motion", "surrogate")


def _errors(models, data):
    prediction = models.predict(data.v_com_B, data.v_com_prev_B, data.v_ref, data.v_ref_prev,
                                data.feet_rel_B, swing_diagonal=data.swing_diagonal)
    cdm = prediction.com_displacement_B[:, 0] - data.com_displacement_B[:, 0]
    fdm = prediction.foot_displacement_B[:, 0] - data.swing_foot_displacement_B[:, 0]
    cvm = prediction.com_velocity_B[:, 0] - data.v_com_next_B[:, 0]
    return [float(np.sqrt(np.mean(e ** 2))) for e in (cdm, fdm, cvm)]


def test_committed_models_name_their_dataset_and_predict_the_sample():
    meta = json.load(open(os.path.join(MODELS, "meta.json")))
    dataset = json.load(open(resource_path("data", "surrogate", "meta.json")))
    assert dataset["footsteps_sha256"] in json.dumps(meta)
    sample = read_dataset(SAMPLE)
    cdm, fdm, cvm = _errors(MotionModelSet.load(MODELS), sample)
    # x-only one-step errors on trotting the models saw (Table I: 0.009 / 0.017 / 0.030).
    assert cdm < 0.015 and fdm < 0.03 and cvm < 0.05


def test_fitting_the_sample_beats_predicting_no_motion():
    sample = read_dataset(SAMPLE)
    documents, report = fit_model_set(sample, test_fraction=0.25, seed=0)
    assert report["n_train"] + report["n_test"] == len(sample.time_s)
    rmse = report["rmse"]
    # Dropping the t-1 terms never helps the linear models here.
    for model in ("cdm", "fdm", "cvm"):
        assert rmse[model]["full"] <= rmse[model]["no_history"] * 1.05
    spread = float(np.std(sample.com_displacement_B[:, 0]))
    assert rmse["cdm"]["full"] < 0.3 * spread
