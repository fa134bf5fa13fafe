"""Fitting the CDM, FDM and CVM and their ablations (scikit-learn, fit time only).

`fit_model_set(train, test)` fits every variant of `scenario.VARIANTS` for the three
models on the training samples, evaluates each on the test samples with the numpy
predictor (so the report is what the committed JSON predicts), and returns the JSON
documents to write. The test samples are either a separate dataset (e.g. another day)
or whole runs held out of the training dataset (`split_by_runs`), never shuffled
footsteps of one run.

Targets: CDM the CoM displacement (dx, dy, dyaw); FDM the mean displacement of the
swinging diagonal's two feet (least squares on the mean equals least squares on both
feet with one shared prediction); CVM the CoM velocity at the next touchdown.
"""

import numpy as np

from quadstep.errors import UsageError
from quadstep.motion_models.dataset import (FEET, UNITS, FootstepDataset, check_velocity_definition,
                                            velocity_definition)
from quadstep.motion_models.features import (INPUT_NAMES, SPEED_CHANGE_KNOTS_MPS, constant_columns,
                                             poly2_expand, speed_change_hinges, variant_inputs)
from quadstep.motion_models.model_set import MODELS, MotionModelSet
from quadstep.motion_models.score import score
from quadstep.scenario import VARIANTS

MIN_SAMPLES = 30


def split_by_runs(data, test_fraction=0.2, seed=0):
    """(train mask, test mask): whole runs, drawn at random, until >= test_fraction of the samples."""
    runs = np.unique(data.run_id)
    if len(runs) < 2:
        raise UsageError(f"dataset {data.path}: {len(runs)} run(s); holding out whole runs needs at least 2 "
                         "(or give a separate test set with --test)")
    rng = np.random.default_rng(seed)
    order = rng.permutation(runs)
    test_runs, count = [], 0
    for run in order[:-1]:
        if count >= test_fraction * len(data):
            break
        test_runs.append(run)
        count += int(np.sum(data.run_id == run))
    test = np.isin(data.run_id, test_runs)
    return ~test, test


def mirrored(data):
    """The left-right mirror image of every sample (the original's augmentation).

    y, yaw and yaw rate change sign, left and right feet swap (FL <-> FR, RL <-> RR), and so do the
    diagonals (FL+RR <-> FR+RL). The run ids stay, so a mirrored sample is held out with its original.
    """
    swap = {"FL": "FR", "FR": "FL", "RL": "RR", "RR": "RL"}
    columns = {}
    for name, values in data.columns.items():
        source, sign = name, 1.0
        for foot in FEET:
            if name.startswith(f"foot_{foot}_"):
                source = name.replace(f"foot_{foot}_", f"foot_{swap[foot]}_", 1)
        if name.endswith(("_vy_mps", "_yaw_rate_radps", "_y_m", "_dy_m", "_dyaw_rad")):
            sign = -1.0
        if name == "swing_diagonal":
            columns[name] = 1.0 - data.columns[name]
        elif name == "run_id":
            columns[name] = data.columns[name]
        else:
            columns[name] = sign * data.columns[source]
    return FootstepDataset(columns, data.meta, data.path)


def _concat(a, b):
    return FootstepDataset({k: np.concatenate([a.columns[k], b.columns[k]]) for k in a.columns}, a.meta, a.path)


def _targets(data):
    return {"cdm": data.com_displacement_B, "fdm": data.swing_foot_displacement_B, "cvm": data.v_com_next_B}


def _ridge(Z, Y, alpha):
    """Ridge regression on standardised inputs (penalty alpha on the standardised coefficients),
    returned as (coef (outputs, inputs), intercept (outputs,)) of the raw inputs."""
    from sklearn.linear_model import Ridge
    mean, std = Z.mean(axis=0), Z.std(axis=0)
    std = np.where(std > 0, std, 1.0)
    reg = Ridge(alpha=alpha).fit((Z - mean) / std, Y)
    coef = np.atleast_2d(reg.coef_) / std
    return coef, np.atleast_1d(reg.intercept_) - coef @ mean


def _fit_variant(variant, X, Y, ridge_alpha=0.0, drop_inputs=()):
    """Fits one model's variant; returns its JSON spec (without metrics).

    ridge_alpha: > 0 fits the linear variants (full, no_history, no_feet) by ridge regression on
        standardised inputs instead of least squares. drop_inputs: input names no variant uses.
    """
    from sklearn.linear_model import BayesianRidge, LinearRegression
    from sklearn.preprocessing import PolynomialFeatures

    names = [n for n in variant_inputs(variant) if n not in drop_inputs]
    index = np.array([INPUT_NAMES.index(n) for n in names])
    const = constant_columns(X[:, index])
    constant_inputs = {names[k]: float(X[0, index[k]]) for k in np.flatnonzero(const)}
    used = [n for n, c in zip(names, const) if not c]
    Z = X[:, [INPUT_NAMES.index(n) for n in used]]
    spec = {"inputs": used, "constant_inputs": constant_inputs}
    if variant == "poly2":
        poly = PolynomialFeatures(degree=2, include_bias=False).fit(Z)
        powers = poly.powers_
        assert np.array_equal(powers[:len(used)], np.eye(len(used), dtype=powers.dtype))
        terms = [tuple(np.repeat(np.arange(len(used)), p)) for p in powers[len(used):]]
        reg = LinearRegression().fit(poly.transform(Z), Y)
        spec.update(kind="poly2", terms=[list(map(int, t)) for t in terms])
        assert np.allclose(poly2_expand(Z[:3], spec["terms"]), poly.transform(Z[:3]))
        spec.update(coef=reg.coef_.tolist(), intercept=np.atleast_1d(reg.intercept_).tolist())
    elif variant == "bayes":
        coef, intercept, offset, cov, noise = [], [], [], [], []
        for o in range(Y.shape[1]):
            reg = BayesianRidge().fit(Z, Y[:, o])
            coef.append(reg.coef_.tolist())
            intercept.append(float(reg.intercept_))
            offset.append(np.asarray(reg.X_offset_, float).tolist())
            cov.append(reg.sigma_.tolist())
            noise.append(float(1.0 / reg.alpha_))
        spec.update(kind="bayes_linear", coef=coef, intercept=intercept, x_offset=offset,
                    coef_cov=cov, noise_var=noise)
    elif variant == "hinged":
        knots = list(SPEED_CHANGE_KNOTS_MPS)
        reg = LinearRegression().fit(np.concatenate([Z, speed_change_hinges(X, knots)], axis=1), Y)
        spec.update(kind="linear", speed_change_knots=knots, coef=reg.coef_.tolist(),
                    intercept=np.atleast_1d(reg.intercept_).tolist())
    elif ridge_alpha > 0:
        coef, intercept = _ridge(Z, Y, ridge_alpha)
        spec.update(kind="linear", coef=coef.tolist(), intercept=intercept.tolist(), ridge_alpha=float(ridge_alpha))
    else:
        reg = LinearRegression().fit(Z, Y)
        spec.update(kind="linear", coef=reg.coef_.tolist(), intercept=np.atleast_1d(reg.intercept_).tolist())
    return spec


def _describe(data):
    return {"path": data.path, "sha256": data.sha256, "n": int(len(data)),
            "runs": int(len(np.unique(data.run_id))), "controller": data.meta.get("controller"),
            "source": data.meta.get("source", {}).get("kind")}


def fit_model_set(train, test=None, *, test_fraction=0.2, seed=0, variants=VARIANTS, mirror=False,
                  ridge_alpha=None, drop_inputs=(), per_diagonal=True):
    """Fits all variants. Returns (documents: {"cdm": .., "fdm": .., "cvm": .., "meta": ..}, report).

    mirror: also train on the left-right mirror image of every training sample (`mirrored`);
        the test samples are never mirrored.
    ridge_alpha: None or 0 = least squares (the default); a number for every model, or a dict
        model -> alpha: ridge regression of the linear variants on standardised inputs.
    drop_inputs: input names (`INPUT_NAMES`) left out of every model (default none).
    Both are recorded in meta["fit_options"] when they are not the defaults.
    per_diagonal: one model per swing diagonal (model_set.py: a trot's sideways motion
        depends on which pair swings), each fitted on that diagonal's samples; False: one
        model for both (the paper's).
    """
    unknown = [n for n in drop_inputs if n not in INPUT_NAMES]
    if unknown:
        raise UsageError(f"unknown input(s) to drop: {', '.join(unknown)}; known: {', '.join(INPUT_NAMES)}")
    alphas = ridge_alpha if isinstance(ridge_alpha, dict) else {name: ridge_alpha for name in MODELS}
    alphas = {name: float(alphas.get(name) or 0.0) for name in MODELS}
    if any(a < 0 for a in alphas.values()):
        raise UsageError(f"ridge alpha must be >= 0, got {alphas}")
    split = "separate test dataset"
    train_data, test_data = train, test
    if test is None:
        train_mask, test_mask = split_by_runs(train, test_fraction, seed)
        train_data, test_data = train.subset(train_mask), train.subset(test_mask)
        split = f"held-out runs ({int(np.unique(test_data.run_id).size)} of {int(np.unique(train.run_id).size)}, seed {seed})"
    else:
        a, b = train.meta.get("controller", {}).get("id"), test.meta.get("controller", {}).get("id")
        if a != b:
            raise UsageError(f"test dataset {test.path} comes from controller {b!r}, the training data from {a!r}")
        check_velocity_definition(train.meta, test.meta, f"the training data {train.path}", f"test dataset {test.path}")
    if len(train_data) < MIN_SAMPLES:
        raise UsageError(f"dataset {train.path}: {len(train_data)} training samples, at least {MIN_SAMPLES} needed")
    n_train = len(train_data)
    if mirror:
        train_data = _concat(train_data, mirrored(train_data))
    X, targets = train_data.inputs, _targets(train_data)
    diagonal = train_data.swing_diagonal
    if per_diagonal:
        for d, pair in ((0, "FL+RR"), (1, "FR+RL")):
            count = int(np.sum(diagonal == d))
            if count < MIN_SAMPLES:
                raise UsageError(f"dataset {train.path}: {count} training samples where {pair} "
                                 f"swings, at least {MIN_SAMPLES} needed for a model per swing "
                                 f"diagonal (or fit one for both: --pooled)")
    documents = {name: {"model": name, "outputs": outputs, "output_units": [UNITS[o] for o in outputs],
                        "input_units": {n: UNITS[n] for n in INPUT_NAMES}, "variants": {}}
                 for name, outputs in MODELS.items()}
    rmse = {name: {} for name in MODELS}
    mae = {name: {} for name in MODELS}
    components = {name: {} for name in MODELS}
    train_rmse = {name: {} for name in MODELS}
    for variant in variants:
        if per_diagonal:
            specs = {name: {"kind": "per_diagonal", "diagonals": [
                _fit_variant(variant, X[diagonal == d], targets[name][diagonal == d],
                             alphas[name], tuple(drop_inputs))
                for d in (0, 1)]} for name in MODELS}
        else:
            specs = {name: _fit_variant(variant, X, targets[name], alphas[name], tuple(drop_inputs))
                     for name in MODELS}
        models = MotionModelSet(specs, variant)
        on_test, on_train = score(models, test_data), score(models, train_data)
        for name in MODELS:
            rmse[name][variant] = on_test["rmse"][name]
            mae[name][variant] = on_test["mae"][name]
            components[name][variant] = on_test["components"]["rmse"][name]
            train_rmse[name][variant] = on_train["rmse"][name]
            specs[name]["metrics"] = {"rmse_test": on_test["rmse"][name], "mae_test": on_test["mae"][name],
                                      "rmse_train": on_train["rmse"][name],
                                      "rmse_test_components": on_test["components"]["rmse"][name]}
            documents[name]["variants"][variant] = specs[name]
    input_range = {n: [float(X[:, k].min()), float(X[:, k].max())] for k, n in enumerate(INPUT_NAMES)}
    test_runs = sorted(np.unique(test_data.run_id).tolist()) if test is None else None
    report = {"n_train": int(n_train), "n_test": int(len(test_data)), "mirror_augmentation": bool(mirror),
              "per_diagonal": bool(per_diagonal),
              "rmse": rmse, "mae": mae, "rmse_components": components, "rmse_train": train_rmse,
              "units": {"cdm": "m", "fdm": "m", "cvm": "m/s"},
              "split": split, "test_runs": test_runs,
              "train": _describe(train), "test": _describe(test if test is not None else train)}
    meta = {"format": "quadstep-motion-models", "format_version": 1,
            "dataset_sha256": train.sha256, "test_dataset_sha256": (test.sha256 if test is not None else train.sha256),
            "controller": train.meta.get("controller"), "source": train.meta.get("source"),
            "velocity_definition": velocity_definition(train.meta),
            "variants": list(variants), "default_variant": "full", "per_diagonal": bool(per_diagonal),
            "input_names": INPUT_NAMES,
            "input_range": input_range, "report": report}
    fit_options = {}
    if any(a > 0 for a in alphas.values()):
        fit_options["ridge_alpha"] = alphas
    if drop_inputs:
        fit_options["drop_inputs"] = list(drop_inputs)
    if fit_options:
        meta["fit_options"] = fit_options
        report["fit_options"] = fit_options
    for name in MODELS:
        documents[name]["dataset_sha256"] = train.sha256
        documents[name]["controller"] = train.meta.get("controller")
        documents[name]["velocity_definition"] = velocity_definition(train.meta)
    documents["meta"] = meta
    return documents, report
