"""Two helpers for quadstep's LeafSystems: named views of state vectors, and acting once
per footstep on the stance detector's `touchdown_count`."""

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import EventStatus


def BlockView(name: str, blocks) -> type:
    """A pydrake namedview of a vector laid out as named blocks.

    Args:
        name: the class's name.
        blocks: (field, width) pairs, in the vector's order. A block of width 1 is a
            scalar field (`view.x`); a wider block is a (width,) array aliasing the
            vector (`view.q`, assignable), and its elements are the namedview's fields
            `q_0`, `q_1`, ...

    Returns:
        The view class, with `size` (the vector's length) and `slices` (field -> slice,
        for arrays whose rows are such vectors, e.g. a log).
    """
    fields, slices, start = [], {}, 0
    for field, width in blocks:
        fields += [field] if width == 1 else [f"{field}_{i}" for i in range(width)]
        slices[field] = slice(start, start + width)
        start += width
    members = {field: _block_property(s) for field, s in slices.items() if s.stop - s.start > 1}
    members.update(size=start, slices=slices, Zero=classmethod(lambda cls: cls(np.zeros(start))))
    return type(name, (namedview(name, fields),), members)


def _block_property(s: slice):
    def get(self):
        return self[s]

    def set(self, value):
        self[s] = value
    return property(get, set)


def DeclareTouchdownTrigger(system, period_s: float, on_touchdown, *,
                            count_seen: float = -1.0, unrestricted: bool = False):
    """Makes `system` act once per footstep: when its `touchdown_count` input has risen.

    Declares on `system` the vector input port `touchdown_count` (1: the stance
    detector's count of full-stance touchdowns, which only increases), a discrete state
    holding the last count acted on, and a periodic update event (every `period_s`, from
    t = 0) that calls `on_touchdown(context, state)` when the count is above it.
    `on_touchdown` writes its own state and returns True when it acted, or False to look
    again at the next poll (the count stays unseen); between touchdowns the event does
    nothing.

    Args:
        system: the LeafSystem, in its constructor.
        period_s: how often the count is looked at (s).
        on_touchdown: (context, state) -> bool; `state` is the DiscreteValues of a
            discrete update, or the State of an unrestricted one.
        count_seen: the count taken as already seen at the start: -1 acts at the first
            poll (count 0), 0 only at the first touchdown.
        unrestricted: an unrestricted update (for systems with abstract state).

    Returns:
        The input port.
    """
    port = system.DeclareVectorInputPort("touchdown_count", 1)
    seen_index = system.DeclareDiscreteState(np.array([float(count_seen)]))

    def update(context, state):
        count = float(port.Eval(context)[0])
        if count <= context.get_discrete_state(seen_index).value()[0]:
            return EventStatus.DidNothing()
        if not on_touchdown(context, state):
            return EventStatus.DidNothing()
        seen = (state.get_mutable_discrete_state(seen_index) if unrestricted
                else state.get_mutable_vector(seen_index))
        seen.SetFromVector([count])
        return EventStatus.Succeeded()

    if unrestricted:
        system.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, update)
    else:
        system.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, update)
    return port
