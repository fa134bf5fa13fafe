"""The black-box controller surrogate: a blind velocity-tracking trot (see trot.py).

Nothing in planning/, motion_models/ or perception/ imports this package: they see the
robot only through the high-level state (quadstep.sensing) and the velocity command.
"""
