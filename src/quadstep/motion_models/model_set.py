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

Linear variants are one (n,20) x (20,8) product for all three models at once. Every
variant is a polynomial of degree at most two in the 20 inputs, and `polynomial` holds that
form, y = bias + z @ weights + [z @ quad[o] @ z]_o, exactly (the planner evaluates it);
`predict_actions` predicts one state's footstep under each of many commands.
"""

import dataclasses as dc
import json
import os
import typing

import numpy as np

from quadstep.errors import UsageError
from quadstep.motion_models.dataset import COM_DISPLACEMENT, SWING_FOOT_DISPLACEMENT, V_COM_NEXT
from quadstep.motion_models.foothold_error import FootholdErrorModel
from quadstep.motion_models.terrain import TerrainCorrection
from quadstep.motion_models.features import INPUT_NAMES, LINEAR_KINDS, VARIANTS, poly2_expand, stack_inputs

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
    """A model set's prediction as a polynomial in z (20,), features.INPUT_NAMES order:
    y = bias + z @ weights + [z @ quad[o] @ z for each output o] (8,: cdm 3, fdm 2, cvm 3)."""
    bias: np.ndarray      # (8,)
    weights: np.ndarray   # (20, 8)
    quad: np.ndarray      # (8, 20, 20), symmetric in its last two axes; (0, 20, 20): linear


class _Model:
    """One quantity's regressor (one variant), evaluated in numpy."""

    def __init__(self, name, spec):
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
        if self.coef.shape[1] != expected:
            raise UsageError(f"{name} model: {self.coef.shape[1]} coefficients for {expected} features")
        if self.kind == "bayes_linear":
            self.x_offset = np.asarray(spec["x_offset"], float).reshape(len(MODELS[name]), len(self.inputs))
            self.coef_cov = np.asarray(spec["coef_cov"], float).reshape(
                len(MODELS[name]), len(self.inputs), len(self.inputs))
            self.noise_var = np.asarray(spec["noise_var"], float).reshape(len(MODELS[name]))
        elif self.kind not in ("linear", "poly2"):
            raise UsageError(f"{name} model: unknown kind {self.kind!r}")

    def polynomial(self):
        """(weights (20, n_out), quad (n_out, 20, 20)) of this model on the full input."""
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
        return weights, quad

    def predict(self, X):
        Z = X[:, self.index]
        if self.terms is not None:
            Z = poly2_expand(Z, self.terms)
        return Z @ self.coef.T + self.intercept

    def predict_std(self, X):
        Z = X[:, self.index]
        out = np.empty((X.shape[0], self.coef.shape[0]))
        for o in range(self.coef.shape[0]):
            d = Z - self.x_offset[o]
            out[:, o] = np.sqrt(np.einsum("ni,ij,nj->n", d, self.coef_cov[o], d) + self.noise_var[o])
        return out


class MotionModelSet:
    """The CDM, FDM and CVM of one controller, one variant (see module docstring)."""

    def __init__(self, specs, variant="full", meta=None):
        self.variant = variant
        self.meta = meta or {}
        self.models = {name: _Model(name, specs[name]) for name in MODELS}
        self._linear = all(m.kind in LINEAR_KINDS for m in self.models.values())
        parts = [self.models[n].polynomial() for n in MODELS]
        quad = np.concatenate([q for _, q in parts], axis=0)
        self.polynomial = PolynomialForm(
            bias=np.concatenate([self.models[n].intercept for n in MODELS]),
            weights=np.ascontiguousarray(np.concatenate([w for w, _ in parts], axis=1)),
            quad=np.ascontiguousarray(quad if np.any(quad) else quad[:0]))
        for array in self.polynomial:
            array.setflags(write=False)
        self.has_std = all(m.kind == "bayes_linear" for m in self.models.values())
        self.untrained_inputs = sorted(set().union(*[set(specs[n].get("constant_inputs", {})) for n in MODELS]))
        # The learned terrain correction (motion_models/terrain.py) and foothold error model
        # (motion_models/foothold_error.py), when the folder has them.
        self.terrain = None
        self.foothold_error = None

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
            try:
                with open(path) as f:
                    document = json.load(f)
            except FileNotFoundError:
                raise UsageError(f"model set {folder}: missing {os.path.basename(path)}") from None
            except ValueError as e:
                raise UsageError(f"model set {folder}: {os.path.basename(path)} is not valid JSON ({e})") from None
            if document.get("outputs") != MODELS[name]:
                raise UsageError(f"{path}: outputs {document.get('outputs')} are not {MODELS[name]}")
            if variant not in document.get("variants", {}):
                raise UsageError(f"{path}: no variant {variant!r} (has {', '.join(document.get('variants', {}))})")
            specs[name] = document["variants"][variant]
        meta = {}
        meta_path = os.path.join(folder, META_FILE)
        if os.path.isfile(meta_path):
            with open(meta_path) as f:
                meta = json.load(f)
        model_set = cls(specs, variant, meta)
        model_set.terrain = TerrainCorrection.load(folder)
        model_set.foothold_error = FootholdErrorModel.load(folder)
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

    def predict_inputs(self, X, return_std=False):
        """Predictions from (n,20) inputs in `features.INPUT_NAMES` order -> (n, 8): cdm 3, fdm 2, cvm 3."""
        X = np.asarray(X, float)
        if self._linear:
            Y = X @ self.polynomial.weights + self.polynomial.bias
        else:
            Y = np.concatenate([self.models[n].predict(X) for n in MODELS], axis=1)
        if not return_std:
            return Y
        if not self.has_std:
            raise UsageError(f"variant {self.variant!r} has no predictive standard deviation (use 'bayes')")
        return Y, np.concatenate([self.models[n].predict_std(X) for n in MODELS], axis=1)

    def predict_actions(self, z, commands):
        """(M, 8) predictions (cdm 3, fdm 2, cvm 3) of one state's footstep under each of M
        commands (M, 3): z (20,) are the inputs, whose v_ref entries the commands replace."""
        X = np.repeat(np.asarray(z, float).reshape(1, 20), len(commands), axis=0)
        X[:, 6:9] = commands
        return self.predict_inputs(X)

    def predict(self, v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B, return_std=False):
        """Vectorised prediction; each argument is (n, k) or one row (k,) broadcast to n rows.

        Args:
            v_com_B, v_com_prev_B: CoM velocity (vx, vy, yaw_rate) at this and the previous touchdown.
            v_ref: the command sent at this touchdown; v_ref_prev: the one sent at the previous.
            feet_rel_B: (n,8) or (8,) or (n,4,2|3): x, y of FL, FR, RL, RR relative to the CoM, base frame.
            return_std: also fill the *_std fields (variant "bayes" only).
        """
        X = stack_inputs(v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B)
        if return_std:
            Y, S = self.predict_inputs(X, return_std=True)
        else:
            Y, S = self.predict_inputs(X), None
        pick = lambda A, n: None if A is None else A[:, _SLICES[n]]  # noqa: E731
        return MotionPrediction(pick(Y, "cdm"), pick(Y, "fdm"), pick(Y, "cvm"),
                                pick(S, "cdm"), pick(S, "fdm"), pick(S, "cvm"))
