"""How far a swing foot lands from the motion models' prediction: a heteroscedastic model.

The flat-ground models predict each footstep's foothold; in closed loop the foot lands
some centimetres away, more when the command departs from the CoM's speed and where the
foot changes level (analysis/results/foothold_error.md). The model gives that error's
size (its mean norm, m) as a non-negative linear function of what the planner knows when
it predicts the footstep:

    sigma = coef . (1, |command vx - CoM vx| (m/s), step up (m), step down (m),
                    lateral (m/s), |command yaw rate| (rad/s),
                    max(0, command vx - CoM vx) (m/s), CoM vy^2 (m^2/s^2))

with lateral = max(|command vy|, |the previous footstep's command vy|) (`lateral_feature`):
the black box's sideways answer to a lateral command outlasts it by a footstep (on the
random-terrain benchmark's tuning seeds, 33 % of the feet of the footstep after a lateral
command err more than 4 cm across the heading against 12 % of those with no lateral
command in either: analysis/README.md), and the sway the square of the CoM's sideways
speed when the footstep begins (a trunk thrown sideways places its feet less predictably:
on the same seeds 0.14 % of the feet that began at |vy| < 0.1 m/s landed unsafe, 2.8-4.7 %
of those at 0.3-0.4 m/s; a model file without it, or without the acceleration, loads with
0 for what it lacks)

(the last, the acceleration, on top of the speed change: in closed loop the feet land
further off when the planner speeds up than when it slows down, analysis/README.md; a
model file of the first six features loads with 0 for it)

with step up / down the positive / negative part of the foot's level change at its
predicted foothold (a change beyond MAX_LEVEL_CHANGE_M, into a gap, counts as none). Its
`tail` names the distribution of each axis's error about the prediction, with that mean
norm: "gaussian" (per-axis spread sigma / sqrt(pi / 2)) or "laplace" (scale sigma /
LAPLACE_MEAN_NORM: heavier tails, P(error > d) = exp(-d / scale) / 2), whichever predicts
the share of held-out walks' errors beyond the planner's foothold clearances better
(analysis/foothold_error.py); the planner's risk price reads it. Or "mixture": most
footsteps err by that Gaussian, but some lurch (the trunk thrown when a diagonal pair lands
on two levels, analysis/results/foothold_tail.md) and err by a much wider Gaussian of
per-axis spread `lurch_spread_m`. A footstep lurches with the probability

    P(lurch) = 1 / (1 + exp(-lurch_coef . (1, uneven step down (m), step up (m),
                                          acceleration (m/s), deceleration (m/s))))

with the uneven step down |down - partner's down| (a foot's and its swing partner's step
down, each as above) and the acceleration / deceleration the positive / negative part of
command vx - CoM vx (in closed loop the feet land short when the planner accelerates hard
where a foot changes level: analysis/README.md): fitted with the Gaussian's coefficients by expectation-maximisation
(FootholdErrorModel.fit_mixture). The
planner can require a foothold to be `min_foot_clearance_m + k * sigma` clear of unsafe
cells (PlannerConfig.foothold_rules.error_margin_sigmas = k). It is fitted by
analysis/foothold_error.py and stored as ``foothold_error.json`` beside a model set.

The error along the heading is not symmetric: the black box answers a speed change less
than the models predict more often than more (on the benchmark's tuning walks, after an
acceleration of 0.3-0.5 m/s 18 % of the feet of swing pairs that change level and 4 % of
those of pairs on their own level land over 4 cm short, none over 4 cm long:
analysis/results/response_shortfall.md). The model's `shortfall` gives that one-sided part:
a foot lands more than d behind its prediction, counted against the speed change
(behind along the heading when the command exceeds the CoM's forward speed, ahead of it
when below), with the probability

    P(shortfall > d) = exp(-d / b) / 2,
    b = shortfall_coef . (1, acc, dec, L, acc L, dec L)

with acc / dec the acceleration / deceleration (m/s, the positive / negative part of command
vx - CoM vx) and L the swing pair's level change (m, the larger |level change| of the two
feet, as above): where the pair lands on its own level (flat ground, across a gap) the tail
is several times thinner than where it changes level (FootholdErrorModel.with_shortfall:
the exponential's maximum likelihood on the feet that fell short). The planner's risk
price adds it for the distance from each foothold to the first cell not known safe in that
direction (planning/footholds.unsafe_risk). All zeros (a file without it): none.
"""

import dataclasses as dc
import os

import numpy as np

from quadstep.errors import UsageError
from quadstep.motion_models.terrain import MAX_LEVEL_CHANGE_M

FOOTHOLD_ERROR_FILE = "foothold_error.json"
TAILS = ("gaussian", "laplace", "mixture")
# E|e| of a 2-D error whose axes are independent Laplace(scale 1): 1 + asinh(1) / sqrt(2)
# (the integral of r^2 exp(-r (cos t + sin t)) over the quarter plane, times 4 / 4).
LAPLACE_MEAN_NORM = 1.0 + float(np.arcsinh(1.0)) / float(np.sqrt(2.0))
# The same for standard Gaussian axes: sqrt(pi / 2).
GAUSSIAN_MEAN_NORM = float(np.sqrt(np.pi / 2.0))
FEATURES = ("constant", "speed_change_mps", "step_up_m", "step_down_m", "lateral_mps",
            "yaw_rate_radps", "acceleration_mps", "sway_m2ps2")


LURCH_FEATURES = ("constant", "uneven_step_down_m", "step_up_m", "acceleration_mps",
                  "deceleration_mps")
SHORTFALL_FEATURES = ("constant", "acceleration_mps", "deceleration_mps", "pair_level_change_m",
                      "acceleration_x_pair_level_change", "deceleration_x_pair_level_change")


def _levels(level_change) -> np.ndarray:
    dh = np.asarray(level_change, float)
    return np.where(np.abs(dh) <= MAX_LEVEL_CHANGE_M, dh, 0.0)       # also NaN -> 0


def lurch_features(speed_change, level_change, partner_level_change) -> np.ndarray:
    """(n, 5) features of the lurch probability (module docstring) from per-foot arrays (n,):
    the speed change signed, command vx - CoM vx."""
    dh, partner = _levels(level_change), _levels(partner_level_change)
    uneven = np.abs(np.maximum(-dh, 0.0) - np.maximum(-partner, 0.0))
    dv = np.asarray(speed_change, float)
    return np.column_stack([np.ones(len(dh)), uneven, np.maximum(dh, 0.0),
                            np.maximum(dv, 0.0), np.maximum(-dv, 0.0)])


def pair_level_change(level_change, partner_level_change) -> np.ndarray:
    """(n,) the larger |level change| of a swing foot and its partner (m), each as the error
    model counts it (beyond MAX_LEVEL_CHANGE_M, into a gap, or unknown: none)."""
    return np.maximum(np.abs(_levels(level_change)), np.abs(_levels(partner_level_change)))


def shortfall_features(speed_change, pair_level=None) -> np.ndarray:
    """(n, 6) features of the shortfall's scale (module docstring) from the speed changes
    (n,), command vx - CoM vx, and the swing pair's level change (n,) (pair_level_change;
    default none)."""
    dv = np.asarray(speed_change, float).ravel()
    level = (np.zeros(len(dv)) if pair_level is None
             else np.broadcast_to(np.asarray(pair_level, float).ravel(), dv.shape))
    acc, dec = np.maximum(dv, 0.0), np.maximum(-dv, 0.0)
    return np.column_stack([np.ones(len(dv)), acc, dec, level, acc * level, dec * level])


def shortfall(speed_change, error_along) -> np.ndarray:
    """(n,) how far each foot landed short of its prediction, counted against its speed
    change (m; negative: beyond it): -error_along where the command is at or above the CoM's
    forward speed, +error_along where below (error_along: measured minus predicted, along
    the heading)."""
    dv = np.asarray(speed_change, float).ravel()
    return np.where(dv >= 0.0, -1.0, 1.0) * np.asarray(error_along, float).ravel()


def lateral_feature(command_vy, previous_command_vy) -> np.ndarray:
    """(n,) the error model's lateral feature: the larger |lateral command| of a footstep and
    of the one before it (m/s)."""
    return np.maximum(np.abs(np.asarray(command_vy, float)),
                      np.abs(np.asarray(previous_command_vy, float)))


def error_features(speed_change, level_change, lateral, yaw_rate, com_vy=None) -> np.ndarray:
    """(n, 8) features (module docstring) from per-foot arrays (n,); com_vy: the CoM's
    sideways speed when the footstep begins (default 0)."""
    dh = _levels(level_change)
    dv = np.asarray(speed_change, float)
    vy = np.zeros(len(dh)) if com_vy is None else np.asarray(com_vy, float)
    return np.column_stack([np.ones(len(dh)), np.abs(dv), np.maximum(dh, 0.0),
                            np.maximum(-dh, 0.0), np.abs(lateral), np.abs(yaw_rate),
                            np.maximum(dv, 0.0), np.square(vy)])


@dc.dataclass(frozen=True)
class FootholdErrorModel:
    coef: np.ndarray            # (8,) m per feature unit, non-negative
    meta: dict = dc.field(default_factory=dict)
    tail: str = "gaussian"      # one of TAILS (module docstring)
    # The "mixture" tail's lurch probability's logistic coefficients over LURCH_FEATURES,
    # and the per-axis spread of a lurching footstep's error (m); unused by the other tails.
    lurch_coef: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)
    lurch_spread_m: float = 0.0
    # The shortfall's scale coefficients over SHORTFALL_FEATURES (m per unit, non-negative;
    # all zeros: no shortfall).
    shortfall_coef: tuple = (0.0,) * 6

    def __post_init__(self):
        if self.tail not in TAILS:
            raise UsageError(f"foothold error model: tail must be one of {', '.join(TAILS)}, "
                             f"got {self.tail!r}")
        coef = np.asarray(self.coef, float).ravel()
        if len(FEATURES) - 2 <= len(coef) < len(FEATURES):
            # The six features before the acceleration, the seven before the sway.
            coef = np.append(coef, np.zeros(len(FEATURES) - len(coef)))
        coef = coef.reshape(len(FEATURES))
        if not np.all(np.isfinite(coef)) or np.any(coef < 0):
            raise UsageError(f"foothold error model: coefficients must be finite and "
                             f"non-negative, got {coef.tolist()}")
        coef.setflags(write=False)
        object.__setattr__(self, "coef", coef)
        lurch = np.asarray(self.lurch_coef, float).reshape(len(LURCH_FEATURES))
        if not np.all(np.isfinite(lurch)):
            raise UsageError(f"foothold error model: lurch coefficients must be finite, got "
                             f"{lurch.tolist()}")
        lurch.setflags(write=False)
        object.__setattr__(self, "lurch_coef", lurch)
        short = np.asarray(self.shortfall_coef, float).reshape(len(SHORTFALL_FEATURES))
        if not np.all(np.isfinite(short)) or np.any(short < 0):
            raise UsageError(f"foothold error model: shortfall coefficients must be finite and "
                             f"non-negative, got {short.tolist()}")
        short.setflags(write=False)
        object.__setattr__(self, "shortfall_coef", short)
        if self.tail == "mixture" and not (np.isfinite(self.lurch_spread_m)
                                           and self.lurch_spread_m > 0):
            raise UsageError(f"foothold error model: a mixture tail needs a positive "
                             f"lurch_spread_m, got {self.lurch_spread_m!r}")

    def lurch_probability(self, lurch_X) -> np.ndarray:
        """(n,) the probability that each footstep lurches, from its features (n, 5); 0 for
        a tail other than the mixture."""
        if self.tail != "mixture":
            return np.zeros(len(lurch_X))
        return _logistic(np.asarray(lurch_X, float) @ self.lurch_coef)

    def shortfall_beyond(self, speed_change, distance_m, pair_level=None) -> np.ndarray:
        """(n,) the probability that a foot lands more than distance_m short of its
        prediction, counted against its speed change, its swing pair changing level by
        pair_level (m; default none) (module docstring); 0 without a shortfall."""
        b = shortfall_features(speed_change, pair_level) @ self.shortfall_coef
        d = np.broadcast_to(np.asarray(distance_m, float), b.shape)
        p = np.zeros(b.shape)
        some = b > 0
        p[some] = 0.5 * np.exp(-np.maximum(d[some], 0.0) / b[some])
        return p

    def with_shortfall(self, speed_change, error_along, pair_level=None,
                       level_only=False, speed_only=False) -> "FootholdErrorModel":
        """This model with its shortfall fitted (module docstring) to feet's speed changes
        (n,), errors along the heading (n,) and swing pairs' level changes (n,; default
        none): the exponential scale's maximum likelihood, linear and non-negative in
        SHORTFALL_FEATURES, on the feet that landed short. With `level_only` the scale has
        the level-change terms alone (no shortfall where the pair lands on its own level),
        fitted on the feet whose pair changes level; with `speed_only` the speed-change terms
        alone (the same shortfall whatever the level change)."""
        from scipy.optimize import minimize
        if level_only and speed_only:
            raise UsageError("foothold error model: the shortfall is either level-only or "
                             "speed-only, not both")
        s = shortfall(speed_change, error_along)
        X = shortfall_features(speed_change, pair_level)
        short = s > 0
        if level_only:
            short &= X[:, 3] > 0
        if short.sum() < len(SHORTFALL_FEATURES):
            raise UsageError(f"foothold error model: {int(short.sum())} feet landed short; "
                             f"the shortfall needs at least {len(SHORTFALL_FEATURES)}")
        X, s = X[short], s[short]

        def negative_log_likelihood(coef):
            b = X @ coef
            return float(np.sum(np.log(b) + s / b))

        start = np.zeros(len(SHORTFALL_FEATURES))
        bounds = [(1e-4, None)] + [(0.0, None)] * (len(start) - 1)
        if level_only:
            start[3] = float(np.mean(s / X[:, 3]))
            bounds = [(0.0, 0.0)] * 3 + [(1e-4, None), (0.0, None), (0.0, None)]
        else:
            start[0] = float(np.mean(s))
        if speed_only:
            bounds = bounds[:3] + [(0.0, 0.0)] * 3
        coef = minimize(negative_log_likelihood, start, method="L-BFGS-B", bounds=bounds).x
        return dc.replace(self, shortfall_coef=tuple(float(c) for c in coef))

    def sigma(self, speed_change, level_change, lateral, yaw_rate, com_vy=None) -> np.ndarray:
        """(n,) the error's size (m) per foot."""
        return error_features(speed_change, level_change, lateral, yaw_rate, com_vy) @ self.coef

    def beyond(self, features, distance_m, tail=None, lurch_X=None) -> np.ndarray:
        """(n,) the probability that one axis's error exceeds distance_m in magnitude, under
        `tail` (default its own), each row's scale from its features (n, 8) (and, for the
        mixture, its lurch features (n, 5)): twice the one-sided miss that the planner's
        risk price counts (planning/footholds.unsafe_risk)."""
        from scipy.special import erfc
        sigma = np.maximum(np.asarray(features, float) @ self.coef, 1e-9)
        tail = tail or self.tail
        if tail == "laplace":
            return np.exp(-distance_m / (sigma / LAPLACE_MEAN_NORM))
        core = erfc(distance_m / (sigma / GAUSSIAN_MEAN_NORM * np.sqrt(2.0)))
        if tail != "mixture":
            return core
        lurch = _logistic(np.asarray(lurch_X, float) @ self.lurch_coef)
        wide = erfc(distance_m / (self.lurch_spread_m * np.sqrt(2.0)))
        return (1.0 - lurch) * core + lurch * wide

    def axis_log_likelihood(self, features, error_xy, tail=None, lurch_X=None) -> float:
        """Mean log-likelihood per axis of errors (n, 2) under `tail` (default its own),
        each row's scale from its features (n, 8) (the mixture's: of the two axes jointly,
        a footstep lurching or not as a whole, halved)."""
        tail = tail or self.tail
        sigma = np.maximum(np.asarray(features, float) @ self.coef, 1e-9)[:, None]
        e = np.asarray(error_xy, float)
        if tail == "mixture":
            lurch = _logistic(np.asarray(lurch_X, float) @ self.lurch_coef)
            core = _gaussian_2d(e, sigma[:, 0] / GAUSSIAN_MEAN_NORM)
            wide = _gaussian_2d(e, np.full(len(e), self.lurch_spread_m))
            return float(np.mean(np.log((1 - lurch) * core + lurch * wide + 1e-300)) / 2.0)
        if tail == "laplace":
            b = sigma / LAPLACE_MEAN_NORM
            return float(np.mean(-np.abs(e) / b - np.log(2.0 * b)))
        s = sigma / GAUSSIAN_MEAN_NORM
        return float(np.mean(-0.5 * (e / s) ** 2 - np.log(s * np.sqrt(2.0 * np.pi))))

    @classmethod
    def fit(cls, features, error_norm, meta=None, tail="gaussian") -> "FootholdErrorModel":
        """Non-negative least squares of the error's norm (n,) on the features (n, 8)."""
        from scipy.optimize import nnls
        coef, _ = nnls(np.asarray(features, float), np.asarray(error_norm, float))
        return cls(coef, dict(meta or {}), tail)

    def with_terms(self, features, error_norm, names) -> "FootholdErrorModel":
        """This model with the coefficients of the features `names` (of FEATURES) fitted to
        errors' norms (n,) with their features (n, 8), the others kept: non-negative least
        squares of what the others leave of the norm, over the feet where any of them is
        non-zero."""
        from scipy.optimize import lsq_linear
        X, norm = np.asarray(features, float), np.asarray(error_norm, float)
        k = [FEATURES.index(name) for name in names]
        rows = np.any(X[:, k] != 0, axis=1)
        if rows.sum() < 2 * len(k):
            raise UsageError(f"foothold error model: {int(rows.sum())} feet with "
                             f"{' or '.join(names)}; the fit needs at least {2 * len(k)}")
        others = self.coef.copy()
        others[k] = 0.0
        # (bounded least squares: scipy's nnls has aborted the process on some inputs here)
        fitted = lsq_linear(X[rows][:, k], norm[rows] - X[rows] @ others, bounds=(0.0, np.inf),
                            method="bvls").x
        coef = self.coef.copy()
        coef[k] = fitted
        return dc.replace(self, coef=coef)

    @classmethod
    def fit_mixture(cls, features, lurch_X, error_xy, meta=None, iterations=100,
                    ridge=1.0) -> "FootholdErrorModel":
        """The mixture tail (module docstring) by expectation-maximisation on errors (n, 2)
        with their features (n, 8) and lurch features (n, 5): each footstep's probability of
        having lurched given its error, then the core's coefficients (non-negative least
        squares of the error's norm, weighted by the probability of not lurching), the lurch's
        spread (weighted second moment) and the lurch probability's logistic coefficients
        (Newton steps on the weighted likelihood, `ridge` keeping them finite where the data
        do not separate)."""
        from scipy.optimize import nnls
        X, L = np.asarray(features, float), np.asarray(lurch_X, float)
        e = np.asarray(error_xy, float)
        norm = np.hypot(e[:, 0], e[:, 1])
        coef, _ = nnls(X, norm)
        spread = 3.0 * float(np.median(np.maximum(X @ coef, 1e-4))) / GAUSSIAN_MEAN_NORM
        # The logistic fit on standardised features (the ridge then weighs each alike, and
        # not the intercept), mapped back to the features' units at the end.
        scale = np.where(np.arange(L.shape[1]) == 0, 1.0, np.maximum(L.std(axis=0), 1e-9))
        L = L / scale
        penalty = ridge * np.where(np.arange(L.shape[1]) == 0, 0.0, 1.0)
        beta = np.zeros(L.shape[1])
        beta[0] = np.log(0.05 / 0.95)
        for _ in range(iterations):
            lurch = _logistic(L @ beta)
            core = _gaussian_2d(e, np.maximum(X @ coef, 1e-4) / GAUSSIAN_MEAN_NORM)
            wide = _gaussian_2d(e, np.full(len(e), spread))
            r = lurch * wide / np.maximum(lurch * wide + (1 - lurch) * core, 1e-300)
            w = np.sqrt(1.0 - r)
            coef, _ = nnls(X * w[:, None], norm * w)
            spread = float(np.sqrt(np.sum(r * norm ** 2) / max(2.0 * np.sum(r), 1e-12)))
            for _ in range(5):
                lurch = _logistic(L @ beta)
                gradient = L.T @ (r - lurch) - penalty * beta
                hessian = (L * (lurch * (1 - lurch))[:, None]).T @ L + np.diag(penalty + 1e-9)
                beta = beta + np.linalg.solve(hessian, gradient)
        return cls(coef, dict(meta or {}), "mixture", tuple((beta / scale).tolist()), spread)

    def save(self, folder) -> str:
        """Writes ``foothold_error.json`` into a model-set folder (atomically)."""
        from quadstep.files import write_json_atomic
        path = os.path.join(folder, FOOTHOLD_ERROR_FILE)
        document = {"features": list(FEATURES), "coef": self.coef.tolist(),
                    "tail": self.tail, "meta": self.meta}
        if self.tail == "mixture":
            document.update(lurch_features=list(LURCH_FEATURES),
                            lurch_coef=self.lurch_coef.tolist(),
                            lurch_spread_m=float(self.lurch_spread_m))
        if np.any(self.shortfall_coef > 0):
            document.update(shortfall_features=list(SHORTFALL_FEATURES),
                            shortfall_coef=self.shortfall_coef.tolist())
        write_json_atomic(path, document)
        return path

    @classmethod
    def load(cls, folder):
        """The folder's model, or None when it has none."""
        from quadstep.files import read_json_if_present
        path = os.path.join(folder, FOOTHOLD_ERROR_FILE)
        document = read_json_if_present(path)
        if document is None:
            return None
        if document.get("features") not in (list(FEATURES), list(FEATURES[:-1]),
                                            list(FEATURES[:-2])):
            raise UsageError(f"{path}: features {document.get('features')} are not {list(FEATURES)}")
        if "lurch_coef" in document and document.get("lurch_features") != list(LURCH_FEATURES):
            raise UsageError(f"{path}: lurch_features {document.get('lurch_features')} are not "
                             f"{list(LURCH_FEATURES)}")
        if ("shortfall_coef" in document
                and document.get("shortfall_features") != list(SHORTFALL_FEATURES)):
            raise UsageError(f"{path}: shortfall_features {document.get('shortfall_features')} "
                             f"are not {list(SHORTFALL_FEATURES)}")
        return cls(document["coef"], document.get("meta", {}), document.get("tail", "gaussian"),
                   tuple(document.get("lurch_coef", (0.0,) * len(LURCH_FEATURES))),
                   float(document.get("lurch_spread_m", 0.0)),
                   tuple(document.get("shortfall_coef", (0.0,) * len(SHORTFALL_FEATURES))))


def _logistic(z) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-z))


def _gaussian_2d(e, spread) -> np.ndarray:
    """(n,) the density of isotropic 2-D Gaussian errors e (n, 2), per-axis spreads (n,)."""
    s2 = np.asarray(spread, float) ** 2
    return np.exp(-0.5 * np.sum(e ** 2, axis=1) / s2) / (2.0 * np.pi * s2)
