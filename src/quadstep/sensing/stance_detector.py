"""The full-stance detector: foot contact from force with hysteresis, and a short hold.

A foot is in contact from the moment its force reaches `touchdown_force_n` (10 N) until it
falls to `liftoff_force_n` (5 N) or below (the thresholds the paper's authors used on
Aliengo). Full stance is all four feet in contact; the full-stance flag changes only after
the four-feet condition has held its new value for `stance_hold_s` (10 ms), so that impact
bounces (forces of 1-2 kN, then a few ms of near zero) and the single-tick zero reading of
the contact forces before the first plant step neither end nor start a full stance. Each
rising edge of the flag increments the touchdown count: one per footstep.

The swing diagonal of a footstep is the diagonal whose feet spent more updates out of
contact since the previous rising edge (summed over its two feet). A stance foot that
unloads for a moment, as a rear foot does while the trunk pitches onto a step, does not
relabel the step: labelling by the last foot to lift off did, and then the planner
predicted the wrong pair's footholds for the next step.

Other systems act on the rising edge by comparing `touchdown_count` with the last value
they saw (for example in a periodic or per-step discrete update that returns
EventStatus.DidNothing() when it is unchanged).
"""


import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from quadstep.drake_util import BlockView
from quadstep.interfaces import DIAGONAL_OF_FOOT
from quadstep.scenario import SensingConfig

# The detector's state (its discrete state vector).
DetectorState = BlockView("DetectorState", [
    ("foot_contact", 4),          # per foot, with hysteresis (1: in contact)
    ("candidate", 1),             # all four in contact, unfiltered
    ("candidate_since", 1),       # time at which `candidate` took its value (s)
    ("full_stance", 1),
    ("touchdown_count", 1),
    ("last_swing_diagonal", 1),
    ("pending_diagonal", 1),      # the diagonal of the foot that lifted off last (a fallback)
    ("last_touchdown_time", 1),
    ("air_updates", 2),           # per diagonal: foot-updates out of contact since the edge
])


def initial_detector_state() -> np.ndarray:
    """Standing: all feet in contact, in full stance, no touchdown counted yet."""
    x = DetectorState.Zero()
    x.foot_contact = 1.0
    x.candidate = 1.0
    x.full_stance = 1.0
    x.last_swing_diagonal = -1.0
    x.pending_diagonal = -1.0
    x.last_touchdown_time = -1.0
    return x[:]


def detector_step(x, foot_forces, time_s, liftoff_force_n=5.0, touchdown_force_n=10.0,
                  hold_s=0.010) -> np.ndarray:
    """The detector's state after reading `foot_forces` (4,) at `time_s` (a new array)."""
    # Scalar Python on the vector's entries (_D: the fields' indices); the same comparisons
    # and sums as the numpy form, which cost a microsecond each on 4-vectors.
    new = np.array(x, dtype=float)
    forces = np.asarray(foot_forces, dtype=float).tolist()
    contact_at = _D["foot_contact"].start
    was = [v > 0.5 for v in new[contact_at:contact_at + 4].tolist()]
    contact = [True if f >= touchdown_force_n else (False if f <= liftoff_force_n else w)
               for f, w in zip(forces, was)]
    lifted = [leg for leg in range(4) if was[leg] and not contact[leg]]
    if lifted:
        new[_D["pending_diagonal"].start] = DIAGONAL_OF_FOOT[lifted[0]]
    new[contact_at:contact_at + 4] = contact
    air_at = _D["air_updates"].start
    for leg in range(4):
        if not contact[leg]:
            new[air_at + _DIAGONAL_OF_FOOT[leg]] += 1.0
    candidate = float(all(contact))
    candidate_at, since_at = _D["candidate"].start, _D["candidate_since"].start
    if candidate != new[candidate_at]:
        new[candidate_at] = candidate
        new[since_at] = time_s
    stance_at = _D["full_stance"].start
    if candidate != new[stance_at] and time_s - new[since_at] >= hold_s - 1e-9:
        new[stance_at] = candidate
        if candidate:
            new[_D["touchdown_count"].start] += 1
            air_0, air_1 = new[air_at], new[air_at + 1]
            new[_D["last_swing_diagonal"].start] = (
                float(0 if air_0 >= air_1 else 1) if air_0 != air_1
                else new[_D["pending_diagonal"].start])
            new[air_at:air_at + 2] = 0.0
            new[_D["last_touchdown_time"].start] = time_s
    return new


_D = DetectorState.slices
_DIAGONAL_OF_FOOT = tuple(int(d) for d in DIAGONAL_OF_FOOT)


class StanceDetector(LeafSystem):
    """Full stance from the foot forces, with hysteresis and a hold; all state in the Context.

    .. pydrake_system::

        name: StanceDetector
        input_ports:
        - foot_forces
        output_ports:
        - full_stance
        - touchdown_count
        - last_swing_diagonal
        - foot_contact
        - last_touchdown_time

    ``full_stance`` is 1 or 0; ``touchdown_count`` increments once per rising edge of full
    stance; ``last_swing_diagonal`` is the diagonal (quadstep.interfaces.DIAGONAL_FEET) whose
    feet were longest in the air before that edge (-1 before the first); ``foot_contact`` (4)
    the per-foot hysteresis; ``last_touchdown_time`` the time of the last rising edge (-1 before the first).

    Args:
        config: the scenario's SensingConfig (thresholds, hold, update period).
    """

    def __init__(self, config: SensingConfig = None):
        super().__init__()
        config = config or SensingConfig()
        self._liftoff = config.liftoff_force_n
        self._touchdown = config.touchdown_force_n
        self._hold = config.stance_hold_s
        self._forces = self.DeclareVectorInputPort("foot_forces", 4)
        self._state = self.DeclareDiscreteState(initial_detector_state())
        self.DeclarePeriodicDiscreteUpdateEvent(config.sensing_period_s, 0.0, self._update)
        for name in ("full_stance", "touchdown_count", "last_swing_diagonal", "foot_contact",
                     "last_touchdown_time"):
            block = DetectorState.slices[name]
            self.DeclareVectorOutputPort(
                name, block.stop - block.start, self._make_calc(block),
                prerequisites_of_calc={self.discrete_state_ticket(self._state)})

    def _make_calc(self, block: slice):
        def calc(context, output: BasicVector):
            output.SetFromVector(context.get_discrete_state(self._state).value()[block])
        return calc

    def _update(self, context, discrete_state):
        x = context.get_discrete_state(self._state).value()
        forces = self._forces.Eval(context)
        new = detector_step(x, forces, context.get_time(), self._liftoff, self._touchdown,
                            self._hold)
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)
        return EventStatus.Succeeded()
