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

Plain numpy; the ControllerSurrogate keeps these values in its Context.
"""

import dataclasses as dc

import numpy as np

from quadstep.interfaces import DIAGONAL_MASKS

FULL_STANCE = 0
SWING = 1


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
    # (A tolerance, so that a period that is a whole number of ticks is not one tick late.)
    elapsed = time_s - state.mode_start_s + 1e-9
    if state.mode == FULL_STANCE:
        # Wait for all four feet, but not for ever (a foot over a hole: the blind robot steps on).
        waited = elapsed >= timing.full_stance_duration_s + timing.max_swing_extension_s
        if (elapsed >= timing.full_stance_duration_s and bool(np.all(feet_down))) or waited:
            next_diagonal = 0 if state.diagonal != 0 else 1
            return GaitState(SWING, next_diagonal, time_s, state.footsteps)
        return state
    swing_legs = DIAGONAL_MASKS[state.diagonal]
    swing_over = elapsed >= timing.swing_duration_s
    landed = bool(np.all(feet_down[swing_legs]))
    if (swing_over and landed) or elapsed >= timing.swing_duration_s + timing.max_swing_extension_s:
        return GaitState(FULL_STANCE, state.diagonal, time_s, state.footsteps + 1)
    return state


def swing_phase(state: GaitState, time_s: float, timing: GaitTiming) -> float:
    """Fraction of the swing elapsed, in [0, inf) (above 1 during a late touchdown); 0 in full stance."""
    if state.mode != SWING:
        return 0.0
    return max(0.0, (time_s - state.mode_start_s) / timing.swing_duration_s)


def swing_legs(state: GaitState) -> np.ndarray:
    """Which legs are scheduled to swing now (4 bools)."""
    if state.mode != SWING:
        return np.zeros(4, dtype=bool)
    return DIAGONAL_MASKS[state.diagonal].copy()
