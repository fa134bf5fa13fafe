"""Footstep samples from a sequence of full-stance touchdowns of the robot's high-level state.

This is how quadstep's own runs (data collection and closed-loop traversals)
become samples of the footstep dataset (`dataset.py`): at every full-stance
touchdown the high-level state is recorded, together with the command that was
in effect during the swing that just ended. Consecutive records give a sample
when they belong to one run and the command did not change mid-swing.

Only the high-level state enters here (what the paper's planner reads from the
robot's API), so the same function serves any robot whose state is logged this
way.
"""

import dataclasses as dc
import typing

import numpy as np

from quadstep.interfaces import wrap_angle
from quadstep.motion_models.dataset import DIAGONAL_FEET, FOOT_DISPLACEMENT, make_samples


@dc.dataclass
class TouchdownRecord:
    """The high-level state at one full-stance touchdown."""
    time_s: float
    p_com_W: np.ndarray  # (3,)
    yaw: float
    v_com_B: np.ndarray  # (3,) vx, vy, yaw rate
    feet_rel_B: np.ndarray  # (4, 3) FL, FR, RL, RR relative to the CoM, base frame
    R_WB: np.ndarray  # (3, 3)
    # The diagonal whose touchdown began this full stance (0 FL+RR, 1 FR+RL, -1 unknown).
    swing_diagonal: int
    # The command in effect during the swing that ended here (v_ref(t-1) seen from here).
    command_before: np.ndarray  # (3,)
    # Whether the command changed strictly between the previous touchdown and this one.
    command_changed_mid_swing: bool = False

    @property
    def feet_W(self) -> np.ndarray:
        """(4, 3) the feet in the world frame, FL, FR, RL, RR."""
        return self.p_com_W + (self.R_WB @ self.feet_rel_B.T).T


# The swinging diagonal's feet must have moved at least this much more than the stance
# pair's (mean displacement, m) when the two disagree with the stance detector's label.
DIAGONAL_MARGIN_M = 0.01


def drop_mismatched_diagonals(samples):
    """Drops the samples whose labelled swing diagonal is not the pair that moved.

    The stance detector names the diagonal that lifted before a full stance; in rare
    steps (a foot that lifts early during a hard turn) it names the stance pair, and the
    swing-foot label would then be the stance feet's few millimetres. Such a sample is
    dropped when the other pair moved more than DIAGONAL_MARGIN_M further.

    Returns:
        (samples, number dropped).
    """
    n = len(samples["time_s"])
    if n == 0:
        return samples, 0
    feet = np.stack([np.asarray(samples[c], dtype=float) for c in FOOT_DISPLACEMENT],
                    axis=1).reshape(n, 4, 2)
    moved = np.linalg.norm(feet, axis=2)
    pair_moved = np.stack([moved[:, list(pair)].mean(axis=1) for pair in DIAGONAL_FEET], axis=1)
    label = np.asarray(samples["swing_diagonal"]).astype(int)
    swing = pair_moved[np.arange(n), label]
    other = pair_moved[np.arange(n), 1 - label]
    keep = ~(other > swing + DIAGONAL_MARGIN_M)
    return {name: np.asarray(column)[keep] for name, column in samples.items()}, int(n - keep.sum())


def samples_from_touchdowns(records: typing.Sequence[TouchdownRecord], run_id: str,
                            max_step_s: float = 0.6, standing_start: bool = False):
    """Turns touchdown records into dataset samples (a column dict of `make_samples`).

    Sample k describes the step from record k to record k + 1. Its command v_ref(t)
    is the command in effect during that step (record k + 1's `command_before`) and
    v_ref(t-1) the one before (record k's). A sample needs records k - 1, k and k + 1;
    it is dropped when the step took longer than `max_step_s` (a stall, not a
    footstep), when the command changed mid-swing, or when the swinging diagonal is
    unknown, or when the labelled swing diagonal is not the pair that moved
    (`drop_mismatched_diagonals`).

    With `standing_start` (the run began with the robot standing still, as every closed-loop
    run and every collected episode does) the footstep from the first touchdown is a sample
    too: its previous CoM velocity is the standing robot's, zero. Without it that footstep,
    the second of every run, would be missing from the data, and it is the one where the
    trunk is still catching up with its first command.

    Returns:
        (samples, dropped) with dropped a dict reason -> count.
    """
    n = len(records)
    dropped = {"no_history": 0, "command_changed_mid_swing": 0, "long_step": 0,
               "unknown_diagonal": 0, "swing_diagonal_mismatch": 0}
    keep = []
    first = 0 if standing_start else 1
    for k in range(first, n - 1):
        step_s = records[k + 1].time_s - records[k].time_s
        before_s = records[k].time_s - records[k - 1].time_s if k > 0 else 0.0
        if records[k + 1].command_changed_mid_swing or records[k].command_changed_mid_swing:
            dropped["command_changed_mid_swing"] += 1
        elif step_s > max_step_s or before_s > max_step_s:
            dropped["long_step"] += 1
        elif records[k + 1].swing_diagonal not in (0, 1):
            dropped["unknown_diagonal"] += 1
        else:
            keep.append(k)
    dropped["no_history"] = min(n, 1 if standing_start else 2)
    if not keep:
        return make_samples(
            run_id=run_id, time_s=np.zeros(0), dt_s=np.zeros(0), swing_diagonal=np.zeros(0),
            v_com_B=np.zeros((0, 3)), v_com_prev_B=np.zeros((0, 3)), v_ref=np.zeros((0, 3)),
            v_ref_prev=np.zeros((0, 3)), feet_rel_B=np.zeros((0, 8)),
            com_displacement_B=np.zeros((0, 3)), feet_displacement_B=np.zeros((0, 8)),
            v_com_next_B=np.zeros((0, 3))), dropped
    i = np.array(keep)

    def stack(name, index):
        return np.array([np.asarray(getattr(records[j], name), dtype=float) for j in index])

    t = stack("time_s", i)
    yaw, yaw_next = stack("yaw", i), stack("yaw", i + 1)
    c, s = np.cos(yaw), np.sin(yaw)
    R_yaw_T = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)  # heading frame at t
    p, p_next = stack("p_com_W", i)[:, :2], stack("p_com_W", i + 1)[:, :2]
    com_displacement = np.concatenate(
        [np.einsum("kij,kj->ki", R_yaw_T, p_next - p), wrap_angle(yaw_next - yaw)[:, None]], axis=1)

    def feet_world(index):
        R = stack("R_WB", index)
        rel = stack("feet_rel_B", index)
        return stack("p_com_W", index)[:, None, :2] + np.einsum("kij,kfj->kfi", R, rel)[:, :, :2]

    feet_displacement = np.einsum("kij,kfj->kfi", R_yaw_T, feet_world(i + 1) - feet_world(i))
    samples = make_samples(
        run_id=run_id, time_s=t, dt_s=stack("time_s", i + 1) - t,
        swing_diagonal=stack("swing_diagonal", i + 1).astype(int),
        v_com_B=stack("v_com_B", i),
        v_com_prev_B=np.where((i > 0)[:, None], stack("v_com_B", np.maximum(i - 1, 0)), 0.0),
        v_ref=stack("command_before", i + 1), v_ref_prev=stack("command_before", i),
        feet_rel_B=stack("feet_rel_B", i)[:, :, :2], com_displacement_B=com_displacement,
        feet_displacement_B=feet_displacement, v_com_next_B=stack("v_com_B", i + 1))
    return samples, dropped
