"""The quadstep footstep dataset: one sample per full-stance touchdown (format version 1).

A dataset is a folder holding two files (documented in data/README.md):

- ``footsteps.csv``: one header line naming every column (units in the names),
  then one line per footstep sample. Column order is `COLUMNS`.
- ``meta.json``: ``format`` ("quadstep-footsteps"), ``format_version`` (1),
  ``n_samples``, ``columns`` (name -> unit), ``footsteps_sha256`` (the hash of
  footsteps.csv, also the dataset's identity for fitted models), ``source``
  (where the samples came from), ``controller`` (the black box that produced them:
  at least an ``id``), and whatever else the writer adds (drop counts, protocol).

A sample at touchdown t (the start of a full stance) holds the state of the
paper's equation (1) and what happened by the next full-stance touchdown t+1:

- inputs: v_com(t), v_com(t-1) (CoM velocity at this and the previous touchdown,
  base frame), v_ref(t) (the command sent at this touchdown: the action),
  v_ref(t-1) (the command sent at the previous touchdown), the feet x, y relative to
  the CoM at t in the base frame (FL, FR, RL, RR);
- labels: CoM displacement dx, dy, dyaw from t to t+1 in the heading (yaw) frame at t;
  each foot's displacement dx, dy from t to t+1 in the same frame and the mean of the
  swinging diagonal's two feet; the CoM velocity at t+1 (base frame at t+1).

Rule: a sample whose command changed in the middle of its swing (anywhere strictly
between touchdowns t and t+1) is dropped by the producer; commands change only at
touchdowns in a valid dataset. Samples are never learned across session breaks.
"""

import json
import os
import shutil

import numpy as np

from quadstep.errors import UsageError
from quadstep.files import file_digest, make_folder_beside, replace_folder_atomically
from quadstep.interfaces import DIAGONAL_FEET, FEET

FORMAT = "quadstep-footsteps"
FORMAT_VERSION = 1
CSV_NAME = "footsteps.csv"
META_NAME = "meta.json"

# FEET and DIAGONAL_FEET (0 = FL + RR, 1 = FR + RL: indices into FEET) come from the contract.

_VEL = (("vx", "mps"), ("vy", "mps"), ("yaw_rate", "radps"))


def _velocity_columns(prefix):
    return [f"{prefix}_{c}_{u}" for c, u in _VEL]


V_COM = _velocity_columns("v_com")
V_COM_PREV = _velocity_columns("v_com_prev")
V_REF = _velocity_columns("v_ref")
V_REF_PREV = _velocity_columns("v_ref_prev")
FEET_REL = [f"foot_{f}_{a}_m" for f in FEET for a in ("x", "y")]
INPUT_COLUMNS = V_COM + V_COM_PREV + V_REF + V_REF_PREV + FEET_REL   # the model input x (20)

COM_DISPLACEMENT = ["com_dx_m", "com_dy_m", "com_dyaw_rad"]
SWING_FOOT_DISPLACEMENT = ["swing_foot_dx_m", "swing_foot_dy_m"]
FOOT_DISPLACEMENT = [f"foot_{f}_d{a}_m" for f in FEET for a in ("x", "y")]
V_COM_NEXT = _velocity_columns("v_com_next")
LABEL_COLUMNS = COM_DISPLACEMENT + SWING_FOOT_DISPLACEMENT + FOOT_DISPLACEMENT + V_COM_NEXT

ID_COLUMNS = ["run_id", "time_s", "dt_s", "swing_diagonal"]
COLUMNS = ID_COLUMNS + INPUT_COLUMNS + LABEL_COLUMNS
NUMERIC_COLUMNS = COLUMNS[1:]


def _unit(name):
    if name == "run_id":
        return "-"
    if name == "swing_diagonal":
        return "0 = FL+RR, 1 = FR+RL"
    for suffix, unit in (("_mps", "m/s"), ("_radps", "rad/s"), ("_rad", "rad"), ("_m", "m"), ("_s", "s")):
        if name.endswith(suffix):
            return unit
    raise AssertionError(name)


UNITS = {name: _unit(name) for name in COLUMNS}


def make_samples(*, run_id, time_s, dt_s, swing_diagonal, v_com_B, v_com_prev_B, v_ref, v_ref_prev,
                 feet_rel_B, com_displacement_B, feet_displacement_B, v_com_next_B):
    """Builds the column dict that `write_dataset` takes, from arrays.

    Args:
        run_id: (n,) str, or one str for all: the run (session) each sample belongs to.
        time_s: (n,) time of touchdown t. dt_s: (n,) time from t to t+1.
        swing_diagonal: (n,) 0 (FL+RR) or 1 (FR+RL): the diagonal that swings from t to t+1.
        v_com_B, v_com_prev_B, v_ref, v_ref_prev: (n,3) = (vx, vy, yaw_rate).
        feet_rel_B: (n,8) or (n,4,2+) feet x, y relative to the CoM at t, base frame, FL FR RL RR.
        com_displacement_B: (n,3) dx, dy, dyaw from t to t+1, heading frame at t.
        feet_displacement_B: (n,4,2) or (n,8) each foot's dx, dy from t to t+1, heading frame at t.
        v_com_next_B: (n,3) CoM velocity at t+1 in the base frame at t+1.
    Returns:
        dict column name -> (n,) array, with the swinging diagonal's mean displacement filled in.
    """
    time_s = np.asarray(time_s, float).reshape(-1)
    n = time_s.shape[0]
    feet_rel = np.asarray(feet_rel_B, float)
    feet_rel = feet_rel[..., :2].reshape(n, 8) if feet_rel.ndim == 3 else feet_rel.reshape(n, 8)
    feet_d = np.asarray(feet_displacement_B, float).reshape(n, 4, 2)
    diag = np.asarray(swing_diagonal).astype(int).reshape(n)
    if not np.all((diag == 0) | (diag == 1)):
        raise UsageError("swing_diagonal must be 0 (FL+RR) or 1 (FR+RL) for every sample")
    pair = np.array(DIAGONAL_FEET)[diag]                          # (n, 2)
    swing_mean = 0.5 * (feet_d[np.arange(n), pair[:, 0]] + feet_d[np.arange(n), pair[:, 1]])
    cols = {"run_id": np.broadcast_to(np.asarray(run_id, dtype=object), (n,)).astype(str),
            "time_s": time_s, "dt_s": np.asarray(dt_s, float).reshape(n), "swing_diagonal": diag}
    for names, value in ((V_COM, v_com_B), (V_COM_PREV, v_com_prev_B), (V_REF, v_ref),
                         (V_REF_PREV, v_ref_prev), (FEET_REL, feet_rel),
                         (COM_DISPLACEMENT, com_displacement_B),
                         (SWING_FOOT_DISPLACEMENT, swing_mean), (FOOT_DISPLACEMENT, feet_d.reshape(n, 8)),
                         (V_COM_NEXT, v_com_next_B)):
        value = np.asarray(value, float).reshape(n, len(names))
        for k, name in enumerate(names):
            cols[name] = value[:, k]
    return cols


def concatenate_samples(parts):
    """Concatenates several column dicts (from `make_samples`) into one."""
    parts = [p for p in parts if len(p["time_s"])]
    if not parts:
        return {name: np.zeros(0, dtype=str if name == "run_id" else float) for name in COLUMNS}
    return {name: np.concatenate([np.asarray(p[name]) for p in parts]) for name in COLUMNS}


sha256_file = file_digest  # the hex sha256 of a file's bytes

# What v_com (and the CVM's label) is when a dataset's meta does not say: the robot's
# velocity estimate at the touchdown, as `collect` and the closed loop's high-level state give it.
DEFAULT_VELOCITY_DEFINITION = "sample"


def velocity_definition(meta):
    """The velocity definition of a dataset's or a model set's meta (`velocity_definition`)."""
    return (meta or {}).get("velocity_definition") or DEFAULT_VELOCITY_DEFINITION


def check_velocity_definition(models_meta, data_meta, models_what, data_what):
    """UsageError unless the models and the data define the CoM velocity the same way."""
    a, b = velocity_definition(models_meta), velocity_definition(data_meta)
    if a != b:
        raise UsageError(f"{models_what} use velocity definition {a!r} but {data_what} uses {b!r}: "
                         f"re-import it with --velocity {a}")


def _format_value(name, value):
    if name == "run_id":
        text = str(value)
        if "," in text or "\n" in text or '"' in text:
            raise UsageError(f"run_id {text!r} contains a comma, quote or newline")
        return text
    if name == "swing_diagonal":
        return str(int(value))
    return repr(float(value))


# The files that make a folder a dataset (files.check_replaceable_folder).
DATASET_FILES = (META_NAME, CSV_NAME)


def check_dataset_output(path, flag="--out", force=False, make_parent=False):
    """Before the work: UsageError (exit 2) unless a dataset can be written at `path`
    without replacing an existing dataset (that takes `force`) or anything else."""
    from quadstep.files import check_replaceable_folder
    check_replaceable_folder(path, flag, what="dataset", markers=DATASET_FILES, force=force,
                             make_parent=make_parent)


def write_dataset(path, samples, meta):
    """Writes a dataset folder atomically (a temporary folder, then renamed into place).

    Args:
        path: the dataset folder; replaced if it exists.
        samples: dict column name -> (n,) array holding every name in `COLUMNS` (see `make_samples`).
        meta: dict with at least "source" and "controller" (a dict with an "id"); the format
            fields, columns, counts and hash are filled in here.
    Returns:
        the meta dict as written.
    """
    missing = [c for c in COLUMNS if c not in samples]
    if missing:
        raise UsageError(f"dataset {path}: samples lack columns {missing}")
    n = len(samples["time_s"])
    for name in COLUMNS:
        if len(samples[name]) != n:
            raise UsageError(f"dataset {path}: column {name} has {len(samples[name])} values, expected {n}")
    for name in NUMERIC_COLUMNS:
        if not np.all(np.isfinite(np.asarray(samples[name], float))):
            raise UsageError(f"dataset {path}: column {name} has NaN or infinite values")
    if "controller" not in meta or "id" not in meta.get("controller", {}):
        raise UsageError(f"dataset {path}: meta needs a controller with an id")
    path = os.path.abspath(path)
    tmp = make_folder_beside(path)
    try:
        csv_path = os.path.join(tmp, CSV_NAME)
        columns = [samples[name] for name in COLUMNS]
        with open(csv_path, "w", newline="\n") as f:
            f.write(",".join(COLUMNS) + "\n")
            for i in range(n):
                f.write(",".join(_format_value(name, col[i]) for name, col in zip(COLUMNS, columns)) + "\n")
        full_meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "n_samples": int(n),
                     "n_runs": int(len(set(np.asarray(samples["run_id"]).tolist()))),
                     "footsteps_sha256": file_digest(csv_path), "columns": UNITS}
        full_meta.update({k: v for k, v in meta.items() if k not in full_meta})
        with open(os.path.join(tmp, META_NAME), "w") as f:
            json.dump(full_meta, f, indent=2)
            f.write("\n")
        replace_folder_atomically(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return full_meta


class FootstepDataset:
    """A dataset read from disk: `columns` (name -> array), `meta`, and array views.

    Attributes (n = number of samples):
        run_id (n,) str, time_s (n,), dt_s (n,), swing_diagonal (n,) int,
        v_com_B, v_com_prev_B, v_ref, v_ref_prev (n,3), feet_rel_B (n,8),
        com_displacement_B (n,3), swing_foot_displacement_B (n,2), feet_displacement_B (n,4,2),
        v_com_next_B (n,3), inputs (n,20) in `INPUT_COLUMNS` order; outputs_B (n,8): what
        the models predict, measured (CDM, FDM, CVM, in the order of `predict_inputs`).
    """

    def __init__(self, columns, meta, path=None):
        self.columns = columns
        self.meta = meta
        self.path = path
        c = columns
        stack = lambda names: np.stack([c[name] for name in names], axis=1)  # noqa: E731
        self.run_id = c["run_id"]
        self.time_s = c["time_s"]
        self.dt_s = c["dt_s"]
        self.swing_diagonal = c["swing_diagonal"].astype(int)
        self.v_com_B = stack(V_COM)
        self.v_com_prev_B = stack(V_COM_PREV)
        self.v_ref = stack(V_REF)
        self.v_ref_prev = stack(V_REF_PREV)
        self.feet_rel_B = stack(FEET_REL)
        self.inputs = stack(INPUT_COLUMNS)
        self.com_displacement_B = stack(COM_DISPLACEMENT)
        self.swing_foot_displacement_B = stack(SWING_FOOT_DISPLACEMENT)
        self.feet_displacement_B = stack(FOOT_DISPLACEMENT).reshape(-1, 4, 2)
        self.v_com_next_B = stack(V_COM_NEXT)

    def __len__(self):
        return len(self.time_s)

    @property
    def outputs_B(self) -> np.ndarray:
        """(n, 8) the measured CoM displacement, swing feet's displacement and next CoM
        velocity, the columns a model set's `predict_inputs` gives."""
        return np.concatenate([self.com_displacement_B, self.swing_foot_displacement_B,
                               self.v_com_next_B], axis=1)

    @property
    def sha256(self):
        return self.meta["footsteps_sha256"]

    def subset(self, mask):
        """A new dataset with the samples where `mask` (bool or indices) selects."""
        return FootstepDataset({k: v[mask] for k, v in self.columns.items()}, self.meta, self.path)


def read_dataset(path, *, check_hash=True):
    """Reads and validates a dataset folder (or the path of its footsteps.csv).

    Any problem (missing folder or file, other format or version, missing columns,
    unparsable or non-finite values, no samples, hash mismatch) raises UsageError naming it.
    """
    if os.path.isfile(path) and os.path.basename(path) == CSV_NAME:
        path = os.path.dirname(path)
    if not os.path.isdir(path):
        raise UsageError(f"dataset {path}: no such folder")
    meta_path = os.path.join(path, META_NAME)
    csv_path = os.path.join(path, CSV_NAME)
    for p in (meta_path, csv_path):
        if not os.path.isfile(p):
            raise UsageError(f"dataset {path}: missing {os.path.basename(p)}")
    try:
        with open(meta_path) as f:
            meta = json.load(f)
    except (OSError, ValueError) as e:
        raise UsageError(f"dataset {path}: {META_NAME} is not valid JSON ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise UsageError(f"dataset {path}: {META_NAME} format is {meta.get('format') if isinstance(meta, dict) else meta!r}, expected {FORMAT!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise UsageError(f"dataset {path}: format_version {meta.get('format_version')!r} is not supported (this quadstep reads {FORMAT_VERSION})")
    if check_hash and meta.get("footsteps_sha256") != file_digest(csv_path):
        raise UsageError(f"dataset {path}: {CSV_NAME} does not match the sha256 in {META_NAME} (edited or truncated?)")
    with open(csv_path) as f:
        header = f.readline().strip().split(",")
        lines = [line.rstrip("\n") for line in f if line.strip()]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise UsageError(f"dataset {path}: {CSV_NAME} lacks columns {missing}")
    if not lines:
        raise UsageError(f"dataset {path}: {CSV_NAME} has no samples")
    index = {name: header.index(name) for name in COLUMNS}
    raw = []
    for k, line in enumerate(lines):
        fields = line.split(",")
        if len(fields) != len(header):
            raise UsageError(f"dataset {path}: {CSV_NAME} line {k + 2} has {len(fields)} fields, expected {len(header)}")
        raw.append(fields)
    raw = np.array(raw, dtype=object)
    columns = {"run_id": raw[:, index["run_id"]].astype(str)}
    for name in NUMERIC_COLUMNS:
        try:
            values = raw[:, index[name]].astype(float)
        except ValueError:
            raise UsageError(f"dataset {path}: column {name} has a value that is not a number") from None
        if not np.all(np.isfinite(values)):
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            raise UsageError(f"dataset {path}: column {name} is NaN or infinite at line {bad + 2}")
        columns[name] = values
    if not np.all(np.isin(columns["swing_diagonal"], (0.0, 1.0))):
        raise UsageError(f"dataset {path}: swing_diagonal must be 0 or 1")
    return FootstepDataset(columns, meta, path)
