"""A learned correction of the footstep from a run's first touchdown: the trot starting up.

Every run, and every collected episode, begins with the robot standing. The footstep from
the first full-stance touchdown is then one the models never saw: the data keep a sample
only where the touchdown before it is known (motion_models/touchdowns.py drops the first as
`no_history`), so that footstep's inputs, a CoM already moving and a previous CoM velocity
of zero, lie outside everything they were fitted on. It is also the same footstep in every
run: the robot starts from the same stance with the same first command. On the surrogate it
lands systematically short: 3.9 cm at a command of 1.0 m/s, 1.1 cm at 0.7 (the hinged
models; walks over the random-terrain benchmark's distribution, analysis/start_correction.py),
by an amount a line in the speed change predicts to a millimetre.

The correction adds to the 8 predicted values of that footstep (motion_models/attitude.py's
OUTPUTS: CDM dx, dy, dyaw; FDM dx, dy; CVM vx, vy, yaw rate; base frame) a linear function of

    features = (1, max(dv, 0) / SPEED_SCALE_MPS, max(-dv, 0) / SPEED_SCALE_MPS)

dv being the footstep's forward speed change (its command's vx minus the CoM's forward speed
at the touchdown), one function per swing diagonal, fitted by least squares on closed-loop
starts (analysis/start_correction.py) and stored as ``start.json`` beside the model set's
cdm/fdm/cvm.json. It holds only where it was measured: dv is clipped to the range of speed
changes it was fitted on (`speed_change_range_mps`), a slope is fitted only where at least
MIN_SLOPE_SAMPLES starts speed up (or slow down) and their speed changes span at least
SPEED_SCALE_MPS, and a diagonal that never started a run gets none. (On the surrogate every
start had the CoM at 0.63 m/s and commands of 0.6-1.0 m/s: a command of 0.3 there gets the
correction of 0.6, not a slope extrapolated from one start.)

The planner applies it to a search's first footstep when the start is a run's first
touchdown (`is_first_touchdown`: a command has been executed, and the previous CoM velocity
is exactly zero, as the high-level state holds it before any touchdown; not the standing
start itself, whose footstep the data do not hold either). PlannerConfig.start_correction
turns it off.
"""

import dataclasses as dc
import os

import numpy as np

from quadstep.errors import UsageError
from quadstep.motion_models.attitude import OUTPUTS, SPEED_SCALE_MPS, attitude_features
from quadstep.motion_models.terrain import checked_weights

START_FILE = "start.json"
FEATURE_NAMES = ("1", "speed_up", "slow_down")
# The starts that speeding up (or slowing down) needs before it gets a slope.
MIN_SLOPE_SAMPLES = 3


def start_features(speed_change) -> np.ndarray:
    """(n, 3) features (module docstring) from forward speed changes dv (n,) (m/s): the
    attitude correction's constant and speed change terms."""
    return attitude_features(0.0, 0.0, speed_change)[:, [0, 3, 4]]


def is_first_touchdown(v_com_prev_B, v_ref) -> bool:
    """Whether a state is a run's first touchdown: a command has been executed (v_ref, the
    command of the swing that ended there, is not zero: the robot is past its standing
    start) and no touchdown came before it (its previous CoM velocity is exactly zero, what
    the high-level state holds until its first touchdown)."""
    return (not np.any(np.asarray(v_com_prev_B, float))
            and bool(np.any(np.asarray(v_ref, float))))


@dc.dataclass
class StartCorrection:
    """Weights (2 diagonals, 3 features, 8 outputs) of the correction (module docstring)."""
    weights: np.ndarray
    # The speed changes it was fitted on (m/s): dv is clipped to them.
    speed_change_range_mps: tuple = (0.0, 0.0)
    meta: dict = dc.field(default_factory=dict)

    def __post_init__(self):
        self.weights = np.array(self.weights, float).reshape(2, len(FEATURE_NAMES), len(OUTPUTS))
        self.weights.setflags(write=False)
        lo, hi = (float(v) for v in self.speed_change_range_mps)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
            raise UsageError(f"start correction: speed_change_range_mps must be finite with "
                             f"low <= high, got {list(self.speed_change_range_mps)}")
        self.speed_change_range_mps = (lo, hi)

    def correction(self, speed_change, swing_diagonal) -> np.ndarray:
        """(n, 8) additions to (CDM, FDM, CVM) for first-touchdown footsteps of swing diagonal
        swing_diagonal ((n,) or one) whose command changes the forward speed by
        speed_change (m/s), clipped to the range it was fitted on."""
        X = start_features(np.clip(speed_change, *self.speed_change_range_mps))
        d = np.broadcast_to(np.asarray(swing_diagonal, int), (len(X),))
        return np.einsum("nk,nko->no", X, self.weights[d])

    def save(self, folder) -> str:
        """Writes ``start.json`` into a model-set folder (atomically)."""
        from quadstep.files import write_json_atomic
        path = os.path.join(folder, START_FILE)
        write_json_atomic(path, {"features": list(FEATURE_NAMES), "outputs": list(OUTPUTS),
                                 "speed_scale_mps": SPEED_SCALE_MPS,
                                 "speed_change_range_mps": list(self.speed_change_range_mps),
                                 "weights": self.weights.tolist(), "meta": self.meta})
        return path

    @classmethod
    def load(cls, folder):
        """The folder's correction, or None when it has no ``start.json``."""
        from quadstep.files import read_json_if_present
        path = os.path.join(folder, START_FILE)
        document = read_json_if_present(path)
        if document is None:
            return None
        if (document.get("features") != list(FEATURE_NAMES)
                or document.get("outputs") != list(OUTPUTS)
                or document.get("speed_scale_mps") != SPEED_SCALE_MPS):
            raise UsageError(f"{path}: its features, outputs or speed scale are not this "
                             f"version's ({', '.join(FEATURE_NAMES)}; {', '.join(OUTPUTS)}; "
                             f"{SPEED_SCALE_MPS} m/s)")
        weights = checked_weights(document, path, (2, len(FEATURE_NAMES), len(OUTPUTS)))
        span = document.get("speed_change_range_mps")
        if (not isinstance(span, list) or len(span) != 2
                or not all(isinstance(v, (int, float)) for v in span)):
            raise UsageError(f"{path}: speed_change_range_mps must be a list of two numbers, "
                             f"got {span!r}")
        return cls(weights, tuple(span), document.get("meta", {}))


def fit_start_correction(speed_change, swing_diagonal, residuals) -> StartCorrection:
    """Least squares per swing diagonal: residuals (n, 8) (measured - predicted) ~
    start_features(speed_change) @ W[d]; a slope only where MIN_SLOPE_SAMPLES starts or more
    speed up (slow down) over a span of at least SPEED_SCALE_MPS (else the constant alone),
    nothing for a diagonal without starts. Its range: the speed changes fitted on."""
    X = start_features(speed_change)
    Y = np.asarray(residuals, float).reshape(-1, len(OUTPUTS))
    D = np.asarray(swing_diagonal, int).reshape(-1)
    if Y.shape[0] != len(X) or D.shape != (len(X),):
        raise ValueError(f"speed_change (n,), swing_diagonal (n,) and residuals (n, "
                         f"{len(OUTPUTS)}) expected, got {X.shape[0]}, {D.shape} and {Y.shape}")
    W = np.zeros((2, len(FEATURE_NAMES), len(OUTPUTS)))
    counts = [0, 0]
    for d in (0, 1):
        rows = D == d
        counts[d] = int(np.count_nonzero(rows))
        if not counts[d]:
            continue
        # Only the terms the data measure: a slope needs starts that span a speed scale.
        used = [0] + [k for k in (1, 2)
                      if np.count_nonzero(X[rows, k]) >= MIN_SLOPE_SAMPLES
                      and np.ptp(X[rows, k]) >= 1.0]
        coef, *_ = np.linalg.lstsq(X[rows][:, used], Y[rows], rcond=None)
        W[d, used] = coef
    dv = np.asarray(speed_change, float).reshape(-1)
    return StartCorrection(W, (float(dv.min()), float(dv.max())) if len(dv) else (0.0, 0.0),
                           {"samples": counts})
