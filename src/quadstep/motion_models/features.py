"""Model inputs and the feature variants of the paper's Table I (numpy only).

The full input is the paper's equation (2):
x = (v_com(t), v_com(t-1), v_ref(t), v_ref(t-1), feet x,y relative to the CoM at t), 20 numbers
named as the dataset's `INPUT_COLUMNS`. The variants:

- ``full``: a linear model on x (the paper's model).
- ``no_history``: without v_com(t-1) and v_ref(t-1).
- ``no_feet``: without the feet.
- ``poly2``: a linear model on x and every product x_i x_j (i <= j): the "2nd order" model.
- ``bayes``: Bayesian linear regression on x (scikit-learn's BayesianRidge), with a predictive
  standard deviation.
- ``hinged``: a linear model on x and on hinge functions of the forward speed change
  dv = v_ref vx(t) - v_com vx(t): max(0, dv - k) and max(0, -dv - k) for each knot k of
  `SPEED_CHANGE_KNOTS_MPS`, so a piecewise-linear response to the commanded change of speed.
  A black-box controller limits how fast its reference follows a command (a lag and an
  acceleration limit, as sport mode's), so the footstep's response to a speed change is
  steeper than a straight line for small changes and saturates for large ones: on the
  surrogate's collected data the linear model's swing-foot error at |dv| > 0.85 m/s is
  biased by 4-5 cm (the foot lands past its prediction when braking hard), which the hinges
  remove. Beyond the last knot it extrapolates linearly, as the linear model does.

Inputs that are constant in the training data (for the real logs: the vy and yaw-rate
commands, always 0) are left out of the fit: their coefficient is 0, so the model predicts
as if they kept their training value, whatever is asked. `constant_inputs` in the model JSON
names them, and `MotionModelSet.untrained_inputs` lists them for the planner.
"""

import numpy as np

from quadstep.motion_models.dataset import FEET_REL, INPUT_COLUMNS, V_COM_PREV, V_REF_PREV
from quadstep.scenario import VARIANTS

INPUT_NAMES = list(INPUT_COLUMNS)
N_INPUTS = len(INPUT_NAMES)
LINEAR_KINDS = ("linear", "bayes_linear")
# The ``hinged`` variant's knots on |forward command - CoM forward speed| (m/s): evenly over
# the forward action range (0-1 m/s); a finer or coarser set fits held-out runs about as well.
SPEED_CHANGE_KNOTS_MPS = (0.25, 0.5, 0.75)
V_COM_VX = INPUT_NAMES.index("v_com_vx_mps")
V_REF_VX = INPUT_NAMES.index("v_ref_vx_mps")


def variant_inputs(variant):
    """The input names a variant may use (before constant inputs are removed)."""
    if variant in ("full", "poly2", "bayes", "hinged"):
        return list(INPUT_NAMES)
    if variant == "no_history":
        return [n for n in INPUT_NAMES if n not in V_COM_PREV + V_REF_PREV]
    if variant == "no_feet":
        return [n for n in INPUT_NAMES if n not in FEET_REL]
    raise ValueError(f"unknown variant {variant!r}; known: {', '.join(VARIANTS)}")


def stack_inputs(v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B):
    """(n,20) model inputs from (n,3)/(3,) velocities and (n,8)/(8,)/(n,4,2+) feet; broadcasts."""
    feet = np.asarray(feet_rel_B, float)
    if feet.ndim >= 2 and feet.shape[-2:] in ((4, 2), (4, 3)):
        feet = feet[..., :2].reshape(feet.shape[:-2] + (8,))
    parts = [np.asarray(v, float) for v in (v_com_B, v_com_prev_B, v_ref, v_ref_prev)] + [feet]
    parts = [p.reshape(1, -1) if p.ndim == 1 else p for p in parts]
    n = max(p.shape[0] for p in parts)
    return np.concatenate([np.broadcast_to(p, (n, p.shape[1])) for p in parts], axis=1)


def poly2_expand(X, terms):
    """[X, X_i * X_j for (i, j) in terms] (n, k + len(terms))."""
    terms = np.asarray(terms, int).reshape(-1, 2)
    return np.concatenate([X, X[:, terms[:, 0]] * X[:, terms[:, 1]]], axis=1)


def constant_columns(X, tolerance=1e-9):
    """Bool mask of columns of X whose spread (max - min) is at most `tolerance`."""
    return (X.max(axis=0) - X.min(axis=0)) <= tolerance


def speed_change_hinges(X, knots):
    """(n, 2K) hinge features of the full inputs X (n, 20): max(0, dv - k) for each knot k,
    then max(0, -dv - k) for each, with dv = v_ref vx - v_com vx (the ``hinged`` variant)."""
    X = np.asarray(X, float)
    knots = np.asarray(knots, float).reshape(1, -1)
    dv = (X[:, V_REF_VX] - X[:, V_COM_VX]).reshape(-1, 1)
    return np.concatenate([np.maximum(dv - knots, 0.0), np.maximum(-dv - knots, 0.0)], axis=1)
