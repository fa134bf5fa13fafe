"""Fitting and numpy prediction of the motion models, on synthetic data whose answer is known."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

from quadstep.cli import main
from quadstep.errors import UsageError
from quadstep.motion_models import MotionModelSet, make_samples, read_dataset, write_dataset
from quadstep.motion_models.dataset import DIAGONAL_FEET
from quadstep.motion_models.features import INPUT_NAMES
from quadstep.motion_models.fitting import fit_model_set, split_by_runs
from quadstep.motion_models.score import score

CONTROLLER = {"id": "synthetic-linear"}


def true_models(seed=1):
    rng = np.random.default_rng(seed)
    coef = lambda n_out: rng.normal(scale=0.1, size=(n_out, 20))  # noqa: E731
    return MotionModelSet.from_coefficients(cdm=(coef(3), [0.01, 0.0, 0.0]), fdm=(coef(2), [0.02, 0.0]),
                                            cvm=(coef(3), [0.0, 0.0, 0.0]))


def synthetic_dataset(path, models, n=300, runs=6, seed=0, noise=0.0, lateral=True,
                      speed_changes=False):
    """Samples whose labels come from `models` (plus optional noise); vy/yaw commands 0 unless
    lateral; with speed_changes the CoM's forward speed is drawn apart from the command's
    (changes of up to 1 m/s), else it follows the command within a few cm/s."""
    rng = np.random.default_rng(seed)
    v_ref = np.stack([rng.choice(np.arange(0.0, 1.01, 0.1), n), rng.normal(size=n) * lateral,
                      rng.normal(size=n) * lateral], 1)
    v_ref_prev = np.stack([rng.choice(np.arange(0.0, 1.01, 0.1), n), rng.normal(size=n) * lateral,
                           rng.normal(size=n) * lateral], 1)
    v_com, v_com_prev = v_ref + rng.normal(scale=0.05, size=(n, 3)), v_ref_prev + rng.normal(scale=0.05, size=(n, 3))
    if speed_changes:
        v_com[:, 0] = rng.uniform(0.0, 1.0, n)
    feet = np.array([0.245, 0.129, 0.246, -0.129, -0.252, 0.131, -0.251, -0.129]) + rng.normal(scale=0.03, size=(n, 8))
    pred = models.predict(v_com, v_com_prev, v_ref, v_ref_prev, feet)
    diagonal = np.arange(n) % 2
    feet_d = np.zeros((n, 4, 2))
    for d, pair in enumerate(DIAGONAL_FEET):
        for foot in pair:
            feet_d[diagonal == d, foot] = pred.foot_displacement_B[diagonal == d]
    samples = make_samples(run_id=np.array([f"r{i * runs // n}" for i in range(n)]), time_s=np.arange(n) * 0.3,
                           dt_s=np.full(n, 0.3), swing_diagonal=diagonal, v_com_B=v_com, v_com_prev_B=v_com_prev,
                           v_ref=v_ref, v_ref_prev=v_ref_prev, feet_rel_B=feet,
                           com_displacement_B=pred.com_displacement_B + noise * rng.normal(size=(n, 3)),
                           feet_displacement_B=feet_d + noise * rng.normal(size=(n, 4, 2)),
                           v_com_next_B=pred.com_velocity_B + noise * rng.normal(size=(n, 3)))
    write_dataset(path, samples, {"source": {"kind": "synthetic"}, "controller": CONTROLLER})
    return read_dataset(str(path))


def test_score_of_the_generating_model_is_zero(tmp_path):
    models = true_models()
    data = synthetic_dataset(tmp_path / "d", models)
    result = score(models, data)
    assert result["n"] == 300
    for name in ("cdm", "fdm", "cvm"):
        assert result["rmse"][name] < 1e-12 and result["mae"][name] < 1e-12


def test_score_cli_json(tmp_path):
    models = true_models()
    data = synthetic_dataset(tmp_path / "d", models, noise=0.01)
    documents, _ = fit_model_set(data)
    from quadstep.motion_models.fit_cli import write_model_set
    write_model_set(str(tmp_path / "m"), documents)
    assert main(["score", "--models", str(tmp_path / "m"), "--data", str(tmp_path / "d"),
                 "--json", str(tmp_path / "s.json")]) == 0
    result = json.loads((tmp_path / "s.json").read_text())
    assert set(result) >= {"n", "rmse", "mae"} and set(result["rmse"]) == {"cdm", "fdm", "cvm"}
    assert 0.005 < result["rmse"]["cdm"] < 0.015          # the noise is 0.01 per component
    assert main(["score", "--models", str(tmp_path / "nope"), "--data", str(tmp_path / "d")]) == 2


def test_fit_recovers_a_linear_model(tmp_path):
    models = true_models()
    data = synthetic_dataset(tmp_path / "d", models)
    documents, report = fit_model_set(data)
    fitted = MotionModelSet(
        {n: documents[n]["variants"]["full"] for n in ("cdm", "fdm", "cvm")}, "full")
    X = data.inputs
    assert fitted.per_diagonal and report["per_diagonal"]   # the default: one per diagonal
    assert_allclose(fitted.predict_inputs(X, swing_diagonal=data.swing_diagonal),
                    models.predict_inputs(X), atol=1e-9)
    assert report["rmse"]["cdm"]["full"] < 1e-9 and report["n_train"] + report["n_test"] == 300
    # dropping inputs the data depends on must hurt
    assert report["rmse"]["cdm"]["no_history"] > 1e-3 and report["rmse"]["fdm"]["no_feet"] > 1e-3


def test_prediction_from_json_equals_scikit_learn(tmp_path):
    from sklearn.linear_model import BayesianRidge, LinearRegression
    from sklearn.preprocessing import PolynomialFeatures
    data = synthetic_dataset(tmp_path / "d", true_models(), noise=0.01)
    documents, _ = fit_model_set(data, per_diagonal=False)   # the paper's pooled models
    train, _ = split_by_runs(data)
    X, Y = data.inputs[train], data.com_displacement_B[train]
    probe = data.inputs[~train]
    for variant in ("full", "no_history", "poly2", "bayes"):
        # round-trip through JSON text as the planner would read it
        specs = {n: json.loads(json.dumps(documents[n]["variants"][variant])) for n in ("cdm", "fdm", "cvm")}
        ours = MotionModelSet(specs, variant)
        cols = [INPUT_NAMES.index(n) for n in specs["cdm"]["inputs"]]
        if variant == "poly2":
            poly = PolynomialFeatures(2, include_bias=False).fit(X[:, cols])
            expected = LinearRegression().fit(poly.transform(X[:, cols]), Y).predict(poly.transform(probe[:, cols]))
        elif variant == "bayes":
            regs = [BayesianRidge().fit(X[:, cols], Y[:, o]) for o in range(3)]
            expected = np.stack([r.predict(probe[:, cols]) for r in regs], 1)
            expected_std = np.stack([r.predict(probe[:, cols], return_std=True)[1] for r in regs], 1)
            _, std = ours.predict_inputs(probe, return_std=True)
            assert_allclose(std[:, 0:3], expected_std, rtol=1e-9)
        else:
            expected = LinearRegression().fit(X[:, cols], Y).predict(probe[:, cols])
        assert_allclose(ours.predict_inputs(probe)[:, 0:3], expected, rtol=1e-7, atol=1e-10)


def test_per_diagonal_fit_is_each_diagonals_own_least_squares_fit(tmp_path):
    from sklearn.linear_model import LinearRegression
    data = synthetic_dataset(tmp_path / "d", true_models(), noise=0.01)
    documents, _ = fit_model_set(data)
    train, _ = split_by_runs(data)
    spec = documents["fdm"]["variants"]["full"]
    assert spec["kind"] == "per_diagonal" and len(spec["diagonals"]) == 2
    ours = MotionModelSet({n: documents[n]["variants"]["full"] for n in ("cdm", "fdm", "cvm")})
    probe = data.inputs[:7]
    for d in (0, 1):
        rows = train & (data.swing_diagonal == d)
        expected = LinearRegression().fit(data.inputs[rows], data.swing_foot_displacement_B[rows])
        assert_allclose(ours.predict_inputs(probe, swing_diagonal=d)[:, 3:5],
                        expected.predict(probe), rtol=1e-7, atol=1e-10)
    pooled, _ = fit_model_set(data, per_diagonal=False)
    assert pooled["fdm"]["variants"]["full"]["kind"] == "linear"


def test_constant_inputs_do_not_break_fitting(tmp_path):
    # forward commands only (like the real logs): v_ref vy / yaw rate are always 0
    data = synthetic_dataset(tmp_path / "d", true_models(), lateral=False, noise=0.001)
    documents, report = fit_model_set(data, per_diagonal=False)
    spec = documents["cdm"]["variants"]["full"]
    assert set(spec["constant_inputs"]) == {"v_ref_vy_mps", "v_ref_yaw_rate_radps",
                                            "v_ref_prev_vy_mps", "v_ref_prev_yaw_rate_radps"}
    assert "v_ref_vy_mps" not in spec["inputs"]
    for variant in report["rmse"]["cdm"]:
        assert np.isfinite(report["rmse"]["cdm"][variant])
    models = MotionModelSet({n: documents[n]["variants"]["full"] for n in ("cdm", "fdm", "cvm")})
    assert "v_ref_vy_mps" in models.untrained_inputs
    # the model ignores an untrained lateral command: same prediction as with vy = 0
    x = data.inputs[:1].copy()
    x_lateral = x.copy()
    x_lateral[0, INPUT_NAMES.index("v_ref_vy_mps")] = 0.3
    assert_allclose(models.predict_inputs(x), models.predict_inputs(x_lateral))


def test_predict_broadcasts_candidate_commands():
    models = true_models()
    commands = np.stack([np.linspace(0.1, 1.0, 10), np.zeros(10), np.zeros(10)], 1)
    state = dict(v_com_B=[0.5, 0.0, 0.0], v_com_prev_B=[0.45, 0.01, 0.0], v_ref_prev=[0.5, 0, 0],
                 feet_rel_B=np.array([[0.245, 0.129], [0.246, -0.129], [-0.252, 0.131], [-0.251, -0.129]]))
    pred = models.predict(v_ref=commands, **state)
    assert pred.com_displacement_B.shape == (10, 3) and pred.foot_displacement_B.shape == (10, 2)
    one = models.predict(v_ref=commands[3], **state)
    assert_allclose(one.com_velocity_B[0], pred.com_velocity_B[3])
    with pytest.raises(UsageError, match="standard deviation"):
        models.predict(v_ref=commands, return_std=True, **state)


def test_prediction_path_does_not_import_scikit_learn(tmp_path):
    data = synthetic_dataset(tmp_path / "d", true_models(), noise=0.01)
    documents, _ = fit_model_set(data)
    from quadstep.motion_models.fit_cli import write_model_set
    write_model_set(str(tmp_path / "m"), documents)
    code = ("import sys, numpy as np\n"
            "from quadstep.motion_models import MotionModelSet\n"
            f"for v in ('full', 'poly2', 'bayes'):\n"
            f"    m = MotionModelSet.load({str(tmp_path / 'm')!r}, v)\n"
            "    m.predict(np.zeros(3), np.zeros(3), np.ones((5, 3)), np.zeros(3), np.zeros(8),\n"
            "              swing_diagonal=np.arange(5) % 2)\n"
            "assert 'sklearn' not in sys.modules, 'sklearn imported'\n")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_fit_cli_report_and_errors(tmp_path, capsys):
    synthetic_dataset(tmp_path / "d", true_models(), noise=0.01)
    report = tmp_path / "r.json"
    assert main(["fit", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "m"), "--report", str(report)]) == 0
    document = json.loads(report.read_text())
    assert set(document) >= {"n_train", "n_test", "rmse"}
    assert set(document["rmse"]["fdm"]) >= {"full", "no_history", "no_feet", "poly2"}
    assert sorted(os.listdir(tmp_path / "m")) == ["cdm.json", "cvm.json", "fdm.json", "meta.json"]
    meta = json.loads((tmp_path / "m" / "meta.json").read_text())
    assert meta["dataset_sha256"] == read_dataset(str(tmp_path / "d")).sha256
    # refitting reproduces the report exactly
    assert main(["fit", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "m"), "--force", "--report", str(tmp_path / "r2.json")]) == 0
    assert json.loads((tmp_path / "r2.json").read_text())["rmse"] == document["rmse"]
    # a test set from another controller is refused
    other = synthetic_dataset(tmp_path / "o", true_models(), seed=3)
    meta_path = tmp_path / "o" / "meta.json"
    m = json.loads(meta_path.read_text())
    m["controller"] = {"id": "another"}
    meta_path.write_text(json.dumps(m))
    capsys.readouterr()
    assert main(["fit", "--data", str(tmp_path / "d"), "--test", str(tmp_path / "o"), "--out", str(tmp_path / "m2")]) == 2
    assert "another" in capsys.readouterr().err
    assert main(["fit", "--data", str(tmp_path / "missing"), "--out", str(tmp_path / "m3")]) == 2
    assert not (tmp_path / "m2").exists() and not (tmp_path / "m3").exists()


def test_mirror_augmentation(tmp_path):
    from quadstep.motion_models.fitting import mirrored
    data = synthetic_dataset(tmp_path / "d", true_models(), noise=0.01)
    m = mirrored(data)
    twice = mirrored(m)
    for name in data.columns:
        if name != "run_id":
            assert_allclose(twice.columns[name], data.columns[name])
    assert_allclose(m.columns["foot_FL_y_m"], -data.columns["foot_FR_y_m"])
    assert_allclose(m.columns["foot_RR_dx_m"], data.columns["foot_RL_dx_m"])
    assert_allclose(m.v_ref[:, 2], -data.v_ref[:, 2])
    # the mirrored swing mean is the mean of the mirrored diagonal's feet
    n = len(m)
    pair = np.array(DIAGONAL_FEET)[m.swing_diagonal]
    assert_allclose(m.swing_foot_displacement_B,
                    m.feet_displacement_B[np.arange(n)[:, None], pair].mean(axis=1))
    # Trained on every sample and its mirror image, the models are left-right symmetric: the
    # prediction for a mirrored input is the mirrored prediction. The generating models are
    # not, so without the augmentation the fit is not either.
    signs = np.array([1, -1, -1, 1, -1, 1, -1, -1])   # cdm dx dy dyaw, fdm dx dy, cvm vx vy yaw
    for mirror in (True, False):
        documents, report = fit_model_set(data, mirror=mirror, variants=("full",))
        assert report["mirror_augmentation"] == mirror
        fitted = MotionModelSet({n: documents[n]["variants"]["full"] for n in ("cdm", "fdm", "cvm")})
        symmetric = np.allclose(fitted.predict_inputs(m.inputs, swing_diagonal=m.swing_diagonal),
                                signs * fitted.predict_inputs(data.inputs,
                                                              swing_diagonal=data.swing_diagonal),
                                atol=1e-9)
        assert symmetric == mirror


def test_fit_options_ridge_and_dropped_inputs(tmp_path, capsys):
    from sklearn.linear_model import Ridge
    # One model for both diagonals here (the options apply to each diagonal's fit alike).
    data = synthetic_dataset(tmp_path / "d", true_models(), noise=0.01)
    plain, _ = fit_model_set(data, variants=("full", "poly2"), per_diagonal=False)
    assert "fit_options" not in plain["meta"]                       # the default fit records none
    for off in (None, 0.0):                                         # and the options off change nothing
        same, _ = fit_model_set(data, variants=("full", "poly2"), ridge_alpha=off, drop_inputs=(),
                                per_diagonal=False)
        assert json.dumps(same, sort_keys=True) == json.dumps(plain, sort_keys=True)
    # ridge on standardised inputs, per model; recorded in meta and in the variant
    documents, report = fit_model_set(data, variants=("full",), ridge_alpha={"cdm": 50.0, "fdm": 0.0, "cvm": 5.0},
                                     per_diagonal=False)
    assert documents["meta"]["fit_options"]["ridge_alpha"] == {"cdm": 50.0, "fdm": 0.0, "cvm": 5.0}
    assert report["fit_options"] == documents["meta"]["fit_options"]
    spec = documents["cdm"]["variants"]["full"]
    assert spec["ridge_alpha"] == 50.0 and "ridge_alpha" not in documents["fdm"]["variants"]["full"]
    assert_allclose(documents["fdm"]["variants"]["full"]["coef"], plain["fdm"]["variants"]["full"]["coef"])
    train, _ = split_by_runs(data)
    cols = [INPUT_NAMES.index(n) for n in spec["inputs"]]
    Z = data.inputs[train][:, cols]
    mean, std = Z.mean(0), Z.std(0)
    expected = Ridge(alpha=50.0).fit((Z - mean) / std, data.com_displacement_B[train])
    probe = data.inputs[~train]
    ours = MotionModelSet({n: documents[n]["variants"]["full"] for n in ("cdm", "fdm", "cvm")}, "full")
    assert_allclose(ours.predict_inputs(probe)[:, 0:3], expected.predict((probe[:, cols] - mean) / std), atol=1e-10)
    assert np.linalg.norm(spec["coef"]) < np.linalg.norm(plain["cdm"]["variants"]["full"]["coef"])
    # dropped inputs are in no variant; recorded; unknown names refused
    feet = [n for n in INPUT_NAMES if n.startswith("foot_")]
    documents, _ = fit_model_set(data, drop_inputs=feet, per_diagonal=False)
    assert documents["meta"]["fit_options"] == {"drop_inputs": feet}
    for name in ("cdm", "fdm", "cvm"):
        for variant, spec in documents[name]["variants"].items():
            assert not set(feet) & set(spec["inputs"]) and not set(feet) & set(spec["constant_inputs"])
    with pytest.raises(UsageError):
        fit_model_set(data, drop_inputs=["foot_FL_z_m"])
    # the CLI flags
    assert main(["fit", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "m"), "--ridge-alpha", "2",
                 "--drop-inputs", "v_ref_prev_vx_mps"]) == 0
    meta = json.loads((tmp_path / "m" / "meta.json").read_text())
    assert meta["fit_options"] == {"ridge_alpha": {"cdm": 2.0, "fdm": 2.0, "cvm": 2.0},
                                   "drop_inputs": ["v_ref_prev_vx_mps"]}


def test_fit_recovers_a_hinged_model_that_the_linear_one_cannot(tmp_path):
    # Labels from a linear model plus hinges of the forward speed change at the variant's
    # knots: the hinged fit reproduces them exactly, the linear one does not.
    from quadstep.motion_models.features import INPUT_NAMES, SPEED_CHANGE_KNOTS_MPS
    rng = np.random.default_rng(7)
    linear = true_models()
    specs = {}
    for name, model in linear.models.items():
        hinges = rng.normal(scale=0.05, size=(model.coef.shape[0], 2 * len(SPEED_CHANGE_KNOTS_MPS)))
        specs[name] = {"kind": "linear", "inputs": list(INPUT_NAMES),
                       "speed_change_knots": list(SPEED_CHANGE_KNOTS_MPS),
                       "coef": np.hstack([model.coef, hinges]).tolist(),
                       "intercept": model.intercept.tolist()}
    truth = MotionModelSet(specs, "hinged")
    data = synthetic_dataset(tmp_path / "d", truth, n=600, speed_changes=True)
    documents, report = fit_model_set(data, variants=("full", "hinged"))
    fitted = MotionModelSet({n: documents[n]["variants"]["hinged"] for n in ("cdm", "fdm", "cvm")},
                            "hinged")
    assert_allclose(fitted.predict_inputs(data.inputs, swing_diagonal=data.swing_diagonal),
                    truth.predict_inputs(data.inputs), atol=1e-9)
    assert report["rmse"]["cdm"]["hinged"] < 1e-9 < 1e-3 < report["rmse"]["cdm"]["full"]
