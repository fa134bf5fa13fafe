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


import numba
import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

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
    return _detector_step(np.asarray(x, dtype=float), np.asarray(foot_forces, dtype=float),
                          float(time_s), float(liftoff_force_n), float(touchdown_force_n),
                          float(hold_s))


# The detector's output ports, each one block of its state.
OUTPUTS = ("full_stance", "touchdown_count", "last_swing_diagonal", "foot_contact",
           "last_touchdown_time")
_D = DetectorState.slices
_CONTACT = _D["foot_contact"].start
_CANDIDATE = _D["candidate"].start
_SINCE = _D["candidate_since"].start
_STANCE = _D["full_stance"].start
_COUNT = _D["touchdown_count"].start
_LAST_DIAGONAL = _D["last_swing_diagonal"].start
_PENDING = _D["pending_diagonal"].start
_TOUCHDOWN_TIME = _D["last_touchdown_time"].start
_AIR = _D["air_updates"].start
_DIAGONAL_OF_FOOT = np.array([int(d) for d in DIAGONAL_OF_FOOT], dtype=np.int64)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _detector_step(x, forces, time_s, liftoff_force_n, touchdown_force_n, hold_s):
    # Compiled (a Python update costs tens of microseconds at 200 Hz); comparisons and
    # increments only, so the state is the same to the bit as the Python form's.
    new = x.copy()
    contact = np.empty(4, dtype=np.bool_)
    lifted = -1
    for leg in range(4):
        was = new[_CONTACT + leg] > 0.5
        f = forces[leg]
        contact[leg] = True if f >= touchdown_force_n else (False if f <= liftoff_force_n
                                                            else was)
        if lifted < 0 and was and not contact[leg]:
            lifted = leg
    if lifted >= 0:
        new[_PENDING] = _DIAGONAL_OF_FOOT[lifted]
    all_down = True
    for leg in range(4):
        new[_CONTACT + leg] = 1.0 if contact[leg] else 0.0
        if not contact[leg]:
            new[_AIR + _DIAGONAL_OF_FOOT[leg]] += 1.0
            all_down = False
    candidate = 1.0 if all_down else 0.0
    if candidate != new[_CANDIDATE]:
        new[_CANDIDATE] = candidate
        new[_SINCE] = time_s
    if candidate != new[_STANCE] and time_s - new[_SINCE] >= hold_s - 1e-9:
        new[_STANCE] = candidate
        if all_down:
            new[_COUNT] += 1
            air_0, air_1 = new[_AIR], new[_AIR + 1]
            if air_0 != air_1:
                new[_LAST_DIAGONAL] = 0.0 if air_0 >= air_1 else 1.0
            else:
                new[_LAST_DIAGONAL] = new[_PENDING]
            new[_AIR] = 0.0
            new[_AIR + 1] = 0.0
            new[_TOUCHDOWN_TIME] = time_s
    return new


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
        # Each output is a copy of its block of the state, kept as a state group of its own
        # and written with it: a state output port is served in C++ (a Python calc of a
        # slice, five of them at every sample, cost more than the detector's step).
        initial = initial_detector_state()
        self._outputs = []
        for name in OUTPUTS:
            block = DetectorState.slices[name]
            group = self.DeclareDiscreteState(initial[block])
            self.DeclareStateOutputPort(name, group)
            self._outputs.append((group, block))

    def _update(self, context, discrete_state):
        x = context.get_discrete_state(self._state).value()
        forces = self._forces.Eval(context)
        new = detector_step(x, forces, context.get_time(), self._liftoff, self._touchdown,
                            self._hold)
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)
        for group, block in self._outputs:
            discrete_state.get_mutable_vector(group).SetFromVector(new[block])
        return EventStatus.Succeeded()
