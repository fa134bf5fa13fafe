"""Run-time prediction with the learned motion models: numpy only (no scikit-learn).

A model set is a folder (e.g. models/motion/aliengo_real/) holding ``cdm.json``,
``fdm.json`` and ``cvm.json`` (each with every variant of `features.VARIANTS` it was
fitted with, their coefficients, inputs and test errors) and ``meta.json`` (dataset
hash, controller, report). `MotionModelSet.load(folder, variant)` picks one variant
for all three models.

    models = MotionModelSet.load("models/motion/aliengo_real")
    pred = models.predict(v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B)
    pred.com_displacement_B   (n,3) dx, dy, dyaw from this touchdown to the next (heading frame at t)
    pred.foot_displacement_B  (n,2) dx, dy of each foot of the swinging diagonal
    pred.com_velocity_B       (n,3) CoM velocity at the next touchdown

A variant is either one model for every footstep, or one per swing diagonal (kind
``per_diagonal``, what `quadstep fit` writes by default: a trot sways towards the side of
its stance pair, so the same state moves the CoM and the feet differently sideways when
FL+RR swing than when FR+RL do; one pooled linear model averages the two). A per-diagonal
set needs each row's swing diagonal to predict (`swing_diagonal=`, 0: FL+RR, 1: FR+RL, the
pair that swings from this touchdown to the next).

Linear variants are one (n,20) x (20,8) product for all three models at once. Every
variant is a polynomial of degree at most two in the 20 inputs plus, for the ``hinged``
variant, hinge functions of the forward speed change (features.speed_change_hinges), and
`polynomial` holds that form per swing diagonal, y = bias[d] + z @ weights[d] + [z @ quad[d,
o] @ z]_o + hinges(z, knots) @ hinge[d], exactly (the planner evaluates it);
`predict_actions` predicts one state's footstep under each of many commands.
"""

import dataclasses as dc
import json
import os
import typing

import numpy as np

from quadstep.errors import UsageError
from quadstep.motion_models.dataset import COM_DISPLACEMENT, SWING_FOOT_DISPLACEMENT, V_COM_NEXT
from quadstep.motion_models.fall_risk import FallRiskTable
from quadstep.motion_models.foothold_error import FootholdErrorModel
from quadstep.motion_models.attitude import AttitudeCorrection
from quadstep.motion_models.start import StartCorrection
from quadstep.motion_models.terrain import TerrainCorrection
from quadstep.motion_models.features import (INPUT_NAMES, LINEAR_KINDS, VARIANTS, poly2_expand,
                                             speed_change_hinges, stack_inputs)

MODELS = {"cdm": list(COM_DISPLACEMENT), "fdm": list(SWING_FOOT_DISPLACEMENT), "cvm": list(V_COM_NEXT)}
MODEL_FILE = "{}.json"
META_FILE = "meta.json"
_SLICES = {"cdm": slice(0, 3), "fdm": slice(3, 5), "cvm": slice(5, 8)}


@dc.dataclass
class MotionPrediction:
    """One prediction per row of the inputs; the *_std fields only for the "bayes" variant."""
    com_displacement_B: np.ndarray
    foot_displacement_B: np.ndarray
    com_velocity_B: np.ndarray
    com_displacement_std: np.ndarray = None
    foot_displacement_std: np.ndarray = None
    com_velocity_std: np.ndarray = None


class PolynomialForm(typing.NamedTuple):
    """A model set's prediction as a polynomial in z (20,), features.INPUT_NAMES order, for
    a footstep on which swing diagonal d (0: FL+RR, 1: FR+RL) swings:
    y = bias[d] + z @ weights[d] + [z @ quad[d, o] @ z for each output o] (8,: cdm 3, fdm 2,
    cvm 3). A model set with one model for both diagonals has equal halves."""
    bias: np.ndarray      # (2, 8)
    weights: np.ndarray   # (2, 20, 8)
    quad: np.ndarray      # (2, 8, 20, 20), symmetric in its last two axes; (2, 0, 20, 20): linear
    knots: np.ndarray     # (K,) the speed-change hinges' knots (m/s); (0,): no hinges
    hinge: np.ndarray     # (2, 2K, 8) the hinges' weights (features.speed_change_hinges order)


DIAGONALS = (0, 1)


class _Model:
    """One quantity's regressor (one variant), evaluated in numpy."""

    def __init__(self, name, spec):
        if not isinstance(spec, dict):
            raise UsageError(f"{name} model: a variant must be a JSON object, got {spec!r}")
        self.name = name
        self.kind = spec["kind"]
        self.inputs = list(spec["inputs"])
        unknown = [n for n in self.inputs if n not in INPUT_NAMES]
        if unknown:
            raise UsageError(f"{name} model: unknown inputs {unknown}")
        self.index = np.array([INPUT_NAMES.index(n) for n in self.inputs], dtype=int)
        self.coef = np.asarray(spec["coef"], float).reshape(len(MODELS[name]), -1)
        self.intercept = np.asarray(spec["intercept"], float).reshape(len(MODELS[name]))
        self.terms = None
        if self.kind == "poly2":
            self.terms = np.asarray(spec["terms"], int).reshape(-1, 2)
            expected = len(self.inputs) + len(self.terms)
        else:
            expected = len(self.inputs)
        # The hinged variant's knots (features.speed_change_hinges): its last 2K coefficients.
        self.knots = np.asarray(spec.get("speed_change_knots", []), float).reshape(-1)
        if len(self.knots):
            if self.kind != "linear":
                raise UsageError(f"{name} model: speed_change_knots need kind 'linear', "
                                 f"got {self.kind!r}")
            if not (np.all(np.isfinite(self.knots)) and np.all(self.knots >= 0)
                    and np.all(np.diff(self.knots) > 0)):
                raise UsageError(f"{name} model: speed_change_knots must be finite, >= 0 and "
                                 f"increasing, got {self.knots.tolist()}")
            expected += 2 * len(self.knots)
        if self.coef.shape[1] != expected:
            raise UsageError(f"{name} model: {self.coef.shape[1]} coefficients for {expected} features")
        if self.kind == "bayes_linear":
            self.x_offset = np.asarray(spec["x_offset"], float).reshape(len(MODELS[name]), len(self.inputs))
            self.coef_cov = np.asarray(spec["coef_cov"], float).reshape(
                len(MODELS[name]), len(self.inputs), len(self.inputs))
            self.noise_var = np.asarray(spec["noise_var"], float).reshape(len(MODELS[name]))
        elif self.kind not in ("linear", "poly2"):
            raise UsageError(f"{name} model: unknown kind {self.kind!r}")
        for field in ("coef", "intercept", "x_offset", "coef_cov", "noise_var"):
            values = getattr(self, field, None)
            if values is not None and not np.all(np.isfinite(values)):
                raise UsageError(f"{name} model: {field} has non-finite values "
                                 f"({np.size(values) - np.count_nonzero(np.isfinite(values))} "
                                 f"of {np.size(values)} are NaN or infinite)")

    def polynomial(self):
        """(weights (20, n_out), quad (n_out, 20, 20), hinge (2K, n_out)) of this model on
        the full input."""
        weights = np.zeros((len(INPUT_NAMES), self.coef.shape[0]))
        weights[self.index] = self.coef[:, :len(self.inputs)].T
        quad = np.zeros((self.coef.shape[0], len(INPUT_NAMES), len(INPUT_NAMES)))
        if self.terms is not None:
            for k, (i, j) in enumerate(self.terms):
                # A product term's coefficient, split symmetrically over (i, j) and (j, i).
                a, b = self.index[i], self.index[j]
                c = self.coef[:, len(self.inputs) + k]
                quad[:, a, b] += c / 2.0
                quad[:, b, a] += c / 2.0
        hinge = self.coef[:, self.coef.shape[1] - 2 * len(self.knots):].T
        return weights, quad, hinge

    def predict(self, X):
        Z = X[:, self.index]
        if self.terms is not None:
            Z = poly2_expand(Z, self.terms)
        if len(self.knots):
            Z = np.concatenate([Z, speed_change_hinges(X, self.knots)], axis=1)
        return Z @ self.coef.T + self.intercept

    def predict_std(self, X):
        Z = X[:, self.index]
        out = np.empty((X.shape[0], self.coef.shape[0]))
        for o in range(self.coef.shape[0]):
            d = Z - self.x_offset[o]
            out[:, o] = np.sqrt(np.einsum("ni,ij,nj->n", d, self.coef_cov[o], d) + self.noise_var[o])
        return out


class _PerDiagonal:
    """One quantity's regressor per swing diagonal (kind "per_diagonal": "diagonals" holds
    the two variants' specs, FL+RR's first)."""

    def __init__(self, name, spec):
        parts = spec.get("diagonals")
        if not isinstance(parts, list) or len(parts) != 2:
            raise UsageError(f"{name} model: a per_diagonal variant needs \"diagonals\": a "
                             f"list of two specs (FL+RR, FR+RL), got {parts!r}")
        self.name = name
        self.kind = "per_diagonal"
        self.diagonals = [_Model(name, part) for part in parts]
        if len({m.kind for m in self.diagonals}) != 1:
            raise UsageError(f"{name} model: the two diagonals' specs are of different kinds "
                             f"({self.diagonals[0].kind}, {self.diagonals[1].kind})")
        self.sub_kind = self.diagonals[0].kind


def _per_diagonal(model):
    """The model for each swing diagonal: [FL+RR's, FR+RL's]."""
    return model.diagonals if isinstance(model, _PerDiagonal) else [model, model]


def _make_model(name, spec):
    if isinstance(spec, dict) and spec.get("kind") == "per_diagonal":
        return _PerDiagonal(name, spec)
    return _Model(name, spec)


def _constant_inputs(spec) -> set:
    if spec.get("kind") == "per_diagonal":
        return set().union(*[set(part.get("constant_inputs", {})) for part in spec["diagonals"]])
    return set(spec.get("constant_inputs", {}))


def _reject_constant(name):
    raise ValueError(f"{name} is not standard JSON, and a model set's numbers must be finite")


def _read_json_object(path, folder) -> typing.Optional[dict]:
    """A model-set file's JSON object, None if the file is missing; UsageError, naming the
    file, when it is not strict JSON (NaN and Infinity are not) or not an object."""
    try:
        with open(path) as f:
            document = json.load(f, parse_constant=_reject_constant)
    except FileNotFoundError:
        return None
    except (ValueError, UnicodeDecodeError) as e:
        raise UsageError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(document, dict):
        raise UsageError(f"{path}: must be a JSON object, got {type(document).__name__}")
    return document


class MotionModelSet:
    """The CDM, FDM and CVM of one controller, one variant (see module docstring)."""

    def __init__(self, specs, variant="full", meta=None):
        self.variant = variant
        self.meta = meta or {}
        self.models = {}
        for name in MODELS:
            try:
                self.models[name] = _make_model(name, specs[name])
            except UsageError:
                raise
            except (KeyError, TypeError, ValueError, AttributeError) as e:
                # A missing key, a value of the wrong kind or shape.
                what = f"missing {e}" if isinstance(e, KeyError) else str(e)
                raise UsageError(f"{name} model: malformed variant {variant!r}: {what}") from None
        # Whether some model differs by swing diagonal (then predictions need the diagonal).
        self.per_diagonal = any(isinstance(m, _PerDiagonal) for m in self.models.values())
        # by_diagonal[d][name]: the model that predicts `name` when diagonal d swings.
        self.by_diagonal = [{n: _per_diagonal(self.models[n])[d] for n in MODELS} for d in DIAGONALS]
        self._linear = all(m.kind in LINEAR_KINDS for d in DIAGONALS for m in self.by_diagonal[d].values())
        # One set of hinge knots for the set: a model without hinges has zero hinge weights.
        knot_sets = {tuple(m.knots) for d in DIAGONALS for m in self.by_diagonal[d].values()
                     if len(m.knots)}
        if len(knot_sets) > 1:
            raise UsageError(f"variant {variant!r}: the models' speed_change_knots differ "
                             f"({', '.join(map(str, sorted(knot_sets)))}); a set has one")
        knots = np.array(knot_sets.pop() if knot_sets else (), float)
        biases, weights, quads, hinges = [], [], [], []
        for d in DIAGONALS:
            parts = [self.by_diagonal[d][n].polynomial() for n in MODELS]
            biases.append(np.concatenate([self.by_diagonal[d][n].intercept for n in MODELS]))
            weights.append(np.concatenate([w for w, _, _ in parts], axis=1))
            quads.append(np.concatenate([q for _, q, _ in parts], axis=0))
            hinges.append(np.concatenate([h if h.shape[0] else np.zeros((2 * len(knots), h.shape[1]))
                                          for _, _, h in parts], axis=1))
        quad = np.array(quads)
        self.polynomial = PolynomialForm(
            bias=np.ascontiguousarray(biases),
            weights=np.ascontiguousarray(weights),
            quad=np.ascontiguousarray(quad if np.any(quad) else quad[:, :0]),
            knots=np.ascontiguousarray(knots),
            hinge=np.ascontiguousarray(np.array(hinges).reshape(2, 2 * len(knots), 8)))
        for array in self.polynomial:
            array.setflags(write=False)
        self.has_std = all(m.kind == "bayes_linear" for d in DIAGONALS for m in self.by_diagonal[d].values())
        self.untrained_inputs = sorted(set().union(*[_constant_inputs(specs[n]) for n in MODELS]))
        # The learned terrain correction (motion_models/terrain.py) and foothold error model
        # (motion_models/foothold_error.py), when the folder has them.
        self.terrain = None
        # The attitude correction of the first footstep (motion_models/attitude.py).
        self.attitude = None
        # The correction of the footstep from a run's first touchdown (motion_models/start.py).
        self.start = None
        self.foothold_error = None
        # The falls per footstep the controller had in closed loop (motion_models/fall_risk.py).
        self.fall_risk = None

    @classmethod
    def load(cls, folder, variant="full"):
        """Reads a model-set folder; UsageError when a file is missing or lacks the variant."""
        if variant not in VARIANTS:
            raise UsageError(f"unknown model variant {variant!r}; known: {', '.join(VARIANTS)}")
        if not os.path.isdir(folder):
            raise UsageError(f"model set {folder}: no such folder")
        specs = {}
        for name in MODELS:
            path = os.path.join(folder, MODEL_FILE.format(name))
            document = _read_json_object(path, folder)
            if document is None:
                raise UsageError(f"model set {folder}: missing {os.path.basename(path)}")
            if document.get("outputs") != MODELS[name]:
                raise UsageError(f"{path}: outputs {document.get('outputs')} are not {MODELS[name]}")
            variants = document.get("variants")
            if not isinstance(variants, dict):
                raise UsageError(f"{path}: 'variants' must be a JSON object, got {variants!r}")
            if variant not in variants:
                raise UsageError(f"{path}: no variant {variant!r} (has {', '.join(variants)}; "
                                 f"refit with `quadstep fit`, or choose one with "
                                 f"planner.model_variant)")
            specs[name] = variants[variant]
            try:
                _make_model(name, specs[name])
            except UsageError as e:
                raise UsageError(f"{path}: {e}") from None
            except (KeyError, TypeError, ValueError, AttributeError) as e:
                what = f"missing {e}" if isinstance(e, KeyError) else str(e)
                raise UsageError(f"{path}: variant {variant!r} is malformed: {what}") from None
        meta_path = os.path.join(folder, META_FILE)
        meta = _read_json_object(meta_path, folder)
        if meta is not None and not isinstance(meta.get("controller", {}), dict):
            raise UsageError(f"{meta_path}: 'controller' must be a JSON object, "
                             f"got {meta['controller']!r}")
        model_set = cls(specs, variant, meta or {})
        model_set.terrain = TerrainCorrection.load(folder)
        model_set.attitude = AttitudeCorrection.load(folder)
        model_set.start = StartCorrection.load(folder)
        model_set.foothold_error = FootholdErrorModel.load(folder)
        model_set.fall_risk = FallRiskTable.load(folder)
        return model_set

    @classmethod
    def from_coefficients(cls, cdm, fdm, cvm, input_names=None):
        """A linear model set in memory.

        Args:
            cdm, fdm, cvm: (coef, intercept) with coef (n_out, k) over `input_names`
                (default: all 20 inputs, in `features.INPUT_NAMES` order) and intercept (n_out,);
                n_out is 3 (dx, dy, dyaw), 2 (dx, dy) and 3 (vx, vy, yaw_rate).
        """
        names = list(input_names or INPUT_NAMES)
        specs = {}
        for name, (coef, intercept) in (("cdm", cdm), ("fdm", fdm), ("cvm", cvm)):
            specs[name] = {"kind": "linear", "inputs": names,
                           "coef": np.asarray(coef, float).tolist(), "intercept": np.asarray(intercept, float).tolist()}
        return cls(specs, "full")

    @classmethod
    def from_linear_form(cls, bias, weights):
        """A linear model set in memory from a PolynomialForm's bias (2, 8) and weights
        (2, 20, 8) (or one diagonal's (8,), (20, 8) for both): per-diagonal when they differ."""
        bias = np.broadcast_to(np.asarray(bias, float), (2, 8))
        weights = np.broadcast_to(np.asarray(weights, float), (2, 20, 8))

        def spec(d, name):
            columns = _SLICES[name]
            return {"kind": "linear", "inputs": list(INPUT_NAMES),
                    "coef": weights[d][:, columns].T.tolist(), "intercept": bias[d][columns].tolist()}
        same = np.array_equal(bias[0], bias[1]) and np.array_equal(weights[0], weights[1])
        specs = {name: spec(0, name) if same else
                 {"kind": "per_diagonal", "diagonals": [spec(0, name), spec(1, name)]}
                 for name in MODELS}
        return cls(specs, "full")

    def _diagonals(self, swing_diagonal, n):
        """(n,) swing diagonals of n rows; None when the models do not depend on it."""
        if not self.per_diagonal:
            return None
        if swing_diagonal is None:
            raise UsageError("this model set has a model per swing diagonal: a prediction "
                             "needs each footstep's swing diagonal (0: FL+RR, 1: FR+RL)")
        D = np.broadcast_to(np.asarray(swing_diagonal).astype(int).reshape(-1), (n,))
        if not np.all(np.isin(D, DIAGONALS)):
            raise UsageError("swing_diagonal must be 0 (FL+RR) or 1 (FR+RL)")
        return D

    def predict_inputs(self, X, return_std=False, swing_diagonal=None):
        """Predictions from (n,20) inputs in `features.INPUT_NAMES` order -> (n, 8): cdm 3, fdm 2,
        cvm 3. swing_diagonal: (n,) or one value, the diagonal that swings at each footstep
        (needed by a per-diagonal model set, else ignored)."""
        X = np.asarray(X, float)
        D = self._diagonals(swing_diagonal, X.shape[0])
        groups = [(slice(None), 0)] if D is None else [(D == d, d) for d in DIAGONALS]
        Y = np.empty((X.shape[0], 8))
        S = np.empty((X.shape[0], 8)) if return_std else None
        if return_std and not self.has_std:
            raise UsageError(f"variant {self.variant!r} has no predictive standard deviation (use 'bayes')")
        for rows, d in groups:
            Xd = X[rows]
            if self._linear:
                Y[rows] = Xd @ self.polynomial.weights[d] + self.polynomial.bias[d]
                if len(self.polynomial.knots):
                    Y[rows] += (speed_change_hinges(Xd, self.polynomial.knots)
                                @ self.polynomial.hinge[d])
            else:
                Y[rows] = np.concatenate([self.by_diagonal[d][n].predict(Xd) for n in MODELS], axis=1)
            if return_std:
                S[rows] = np.concatenate([self.by_diagonal[d][n].predict_std(Xd) for n in MODELS], axis=1)
        return (Y, S) if return_std else Y

    def predict_actions(self, z, commands, swing_diagonal=None):
        """(M, 8) predictions (cdm 3, fdm 2, cvm 3) of one state's footstep under each of M
        commands (M, 3): z (20,) are the inputs, whose v_ref entries the commands replace;
        swing_diagonal as in predict_inputs."""
        X = np.repeat(np.asarray(z, float).reshape(1, 20), len(commands), axis=0)
        X[:, 6:9] = commands
        return self.predict_inputs(X, swing_diagonal=swing_diagonal)

    def predict(self, v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B, return_std=False,
                swing_diagonal=None):
        """Vectorised prediction; each argument is (n, k) or one row (k,) broadcast to n rows.

        Args:
            v_com_B, v_com_prev_B: CoM velocity (vx, vy, yaw_rate) at this and the previous touchdown.
            v_ref: the command sent at this touchdown; v_ref_prev: the one sent at the previous.
            feet_rel_B: (n,8) or (8,) or (n,4,2|3): x, y of FL, FR, RL, RR relative to the CoM, base frame.
            return_std: also fill the *_std fields (variant "bayes" only).
            swing_diagonal: (n,) or one value: the diagonal that swings from this touchdown to
                the next (0: FL+RR, 1: FR+RL); needed by a per-diagonal model set.
        """
        X = stack_inputs(v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B)
        if return_std:
            Y, S = self.predict_inputs(X, return_std=True, swing_diagonal=swing_diagonal)
        else:
            Y, S = self.predict_inputs(X, swing_diagonal=swing_diagonal), None
        pick = lambda A, n: None if A is None else A[:, _SLICES[n]]  # noqa: E731
        return MotionPrediction(pick(Y, "cdm"), pick(Y, "fdm"), pick(Y, "cvm"),
                                pick(S, "cdm"), pick(S, "fdm"), pick(S, "cvm"))
