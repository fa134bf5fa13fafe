"""What the black box cannot do: how often the controller falls after a footstep.

The motion models say where a footstep goes, not whether the controller survives it. In
closed loop the surrogate falls after footsteps whose swing feet step down a long way at
speed (two stair risers at 1 m/s: the deeper foot lands late while the stance pair has
fallen behind the CoM; analysis/results/fall_footsteps.md). This table gives the falls per
footstep, measured in closed-loop walks, by what the planner knows when it predicts the
footstep: the deeper swing foot's step down at its predicted foothold (against the ground it
left; a change beyond MAX_LEVEL_CHANGE_M, into a gap, or unknown, counts as none) and the
CoM's forward speed. The planner adds `fall_risk_weight` times it to the footstep's cost
(PlannerConfig). Fitted by analysis/fall_footsteps.py and stored as ``fall_risk.json``
beside a model set.
"""

import dataclasses as dc
import os

import numpy as np

from quadstep.errors import UsageError

FALL_RISK_FILE = "fall_risk.json"
# The table's shape: 3 step-down bins x 3 speed bins, each by its 4 edges.
N_BINS = 3


@dc.dataclass(frozen=True)
class FallRiskTable:
    down_edges_m: np.ndarray      # (4,) increasing: a step down d is in bin i if e[i] < d <= e[i+1]
    speed_edges_mps: np.ndarray   # (4,) increasing, likewise for the CoM's forward speed
    rates: np.ndarray             # (3, 3) falls per footstep, [down bin, speed bin]
    meta: dict = dc.field(default_factory=dict)

    def __post_init__(self):
        for name, shape in (("down_edges_m", (N_BINS + 1,)), ("speed_edges_mps", (N_BINS + 1,)),
                            ("rates", (N_BINS, N_BINS))):
            value = np.asarray(getattr(self, name), float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise UsageError(f"fall risk table: {name} must be {shape} finite numbers, "
                                 f"got {np.asarray(getattr(self, name)).tolist()}")
            if name != "rates" and not np.all(np.diff(value) > 0):
                raise UsageError(f"fall risk table: {name} must increase, got {value.tolist()}")
            if name == "rates" and (np.any(value < 0) or np.any(value > 1)):
                raise UsageError(f"fall risk table: rates must be in [0, 1], got {value.tolist()}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def parameters(self) -> tuple:
        """(*down edges, *speed edges, *rates row by row): what the planner's search reads."""
        return (*self.down_edges_m.tolist(), *self.speed_edges_mps.tolist(),
                *self.rates.ravel().tolist())

    def rate(self, step_down_m, com_vx_mps) -> np.ndarray:
        """Falls per footstep (n,) for the deeper swing foot's step down and the CoM's speed;
        0 outside the table."""
        d = np.atleast_1d(np.asarray(step_down_m, float))
        v = np.atleast_1d(np.asarray(com_vx_mps, float))
        i = np.searchsorted(self.down_edges_m, d, side="left") - 1
        j = np.searchsorted(self.speed_edges_mps, v, side="left") - 1
        inside = (i >= 0) & (i < N_BINS) & (j >= 0) & (j < N_BINS)
        out = np.zeros(np.broadcast(d, v).shape)
        out[inside] = self.rates[i[inside], j[inside]]
        return out

    def save(self, folder) -> str:
        from quadstep.files import write_json_atomic
        path = os.path.join(folder, FALL_RISK_FILE)
        write_json_atomic(path, {"down_edges_m": self.down_edges_m.tolist(),
                                 "speed_edges_mps": self.speed_edges_mps.tolist(),
                                 "rates": self.rates.tolist(), "meta": self.meta})
        return path

    @classmethod
    def load(cls, folder):
        """The folder's table, or None when it has none."""
        from quadstep.files import read_json_if_present
        path = os.path.join(folder, FALL_RISK_FILE)
        document = read_json_if_present(path)
        if document is None:
            return None
        try:
            return cls(document["down_edges_m"], document["speed_edges_mps"], document["rates"],
                       document.get("meta") or {})
        except (KeyError, TypeError, ValueError) as e:
            raise UsageError(f"{path}: not a fall risk table ({e})") from None
        except UsageError as e:
            raise UsageError(f"{path}: {e}") from None
