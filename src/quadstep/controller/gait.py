"""The trot gait scheduler: diagonal swings separated by a short full-stance phase.

The gait alternates two modes. In FULL_STANCE all four feet are down; after
`full_stance_duration_s`, and only once all four feet are really down (or after
`max_swing_extension_s` more at most), the next diagonal lifts (the diagonals are
quadstep.interfaces.DIAGONAL_FEET; they alternate). In SWING a diagonal follows its swing
trajectory for `swing_duration_s`; a swing foot that touches down after half its swing
stays down (early touchdown); the gait returns to FULL_STANCE when the swing
time is over and both swing feet are down, or after `max_swing_extension_s` more at most
(late touchdown). Waiting for real contact makes every footstep produce exactly one
full-stance phase, which is what the planner replans on.

Plain numpy; the ControllerSurrogate keeps these values in its Context. The logic is in
numba-compiled functions on scalars (`gait_step_kernel`, `swing_phase_kernel`), which the
controller's compiled tick calls directly; `gait_step` and `swing_phase` wrap them.
"""

import dataclasses as dc
import functools

import numba
import numpy as np

from quadstep.interfaces import DIAGONAL_MASKS

FULL_STANCE = 0
SWING = 1

# The controller's compiled code: cached on disk beside its module; numpy's floating-point
# semantics (a division by zero gives inf, as numpy's does, rather than raising).
jit = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy")
# Diagonal 0 = FL + RR, diagonal 1 = FR + RL (quadstep.interfaces.DIAGONAL_FEET), as a
# (2, 4) bool array the compiled code can read.
DIAGONAL_MASK_ARRAY = np.array(DIAGONAL_MASKS)
DIAGONAL_MASK_ARRAY.setflags(write=False)


@dc.dataclass(frozen=True)
class GaitTiming:
    swing_duration_s: float = 0.28
    full_stance_duration_s: float = 0.04
    max_swing_extension_s: float = 0.10

    @property
    def stance_duration_s(self) -> float:
        """How long each foot stays down per cycle (the other swing and two full stances)."""
        return self.swing_duration_s + 2 * self.full_stance_duration_s


@dc.dataclass
class GaitState:
    mode: int = FULL_STANCE
    # The diagonal swinging (SWING) or that swung last (FULL_STANCE); -1 before the first.
    diagonal: int = -1
    # Time at which the current mode began (s).
    mode_start_s: float = 0.0
    # Footsteps completed (swings that ended in full stance).
    footsteps: int = 0


def gait_step(state: GaitState, time_s: float, feet_down: np.ndarray,
              timing: GaitTiming) -> GaitState:
    """The gait state at `time_s` given which feet are down (4 bools); a new GaitState."""
    after = gait_step_kernel(state.mode, state.diagonal, float(state.mode_start_s),
                             state.footsteps, float(time_s),
                             np.asarray(feet_down, dtype=np.bool_).reshape(4),
                             timing.swing_duration_s, timing.full_stance_duration_s,
                             timing.max_swing_extension_s)
    return state if after == (state.mode, state.diagonal, state.mode_start_s,
                              state.footsteps) else GaitState(*after)


@jit
def gait_step_kernel(mode, diagonal, mode_start_s, footsteps, time_s, feet_down,
                     swing_duration_s, full_stance_duration_s, max_swing_extension_s):
    """gait_step on the state's fields: (mode, diagonal, mode_start_s, footsteps) after."""
    # (A tolerance, so that a period that is a whole number of ticks is not one tick late.)
    elapsed = time_s - mode_start_s + 1e-9
    if mode == FULL_STANCE:
        # Wait for all four feet, but not for ever (a foot over a hole: the blind robot steps on).
        waited = elapsed >= full_stance_duration_s + max_swing_extension_s
        if (elapsed >= full_stance_duration_s and np.all(feet_down)) or waited:
            next_diagonal = 0 if diagonal != 0 else 1
            return SWING, next_diagonal, time_s, footsteps
        return mode, diagonal, mode_start_s, footsteps
    swing_over = elapsed >= swing_duration_s
    landed = True
    for leg in range(4):
        if DIAGONAL_MASK_ARRAY[diagonal, leg] and not feet_down[leg]:
            landed = False
    if (swing_over and landed) or elapsed >= swing_duration_s + max_swing_extension_s:
        return FULL_STANCE, diagonal, time_s, footsteps + 1
    return mode, diagonal, mode_start_s, footsteps


def swing_phase(state: GaitState, time_s: float, timing: GaitTiming) -> float:
    """Fraction of the swing elapsed, in [0, inf) (above 1 during a late touchdown); 0 in full stance."""
    return swing_phase_kernel(state.mode, float(state.mode_start_s), float(time_s),
                              timing.swing_duration_s)


@jit
def swing_phase_kernel(mode, mode_start_s, time_s, swing_duration_s):
    """swing_phase on the state's fields."""
    if mode != SWING:
        return 0.0
    phase = (time_s - mode_start_s) / swing_duration_s
    return phase if phase > 0.0 else 0.0


def swing_legs(state: GaitState) -> np.ndarray:
    """Which legs are scheduled to swing now (4 bools)."""
    if state.mode != SWING:
        return np.zeros(4, dtype=bool)
    return DIAGONAL_MASKS[state.diagonal].copy()
