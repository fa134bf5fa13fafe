"""The controller's tick is pinned: its outputs for recorded inputs are those of the tick
before it was made faster (commit bb067f5), bit for bit.

tests/data/controller_ticks.npz holds 263 ticks recorded in a scenario_3 run (every fourth
tick of a truth-map A* run, seed 1: swing, stance, late contact, the bounded force
distribution's active set), 60 perturbed copies (noisy states, random contact forces,
clamped and non-finite commands, uninitialised memory) and 10 ticks of a scenario_2 run
(seed 1, N = 3), two of them at the swing phase 0.8125, where Python's (1 - u) ** 2 (libm's
pow) and the compiled x * x differ in the last bit; with the memory that tick returned and
the controller configuration it ran with.
"""

import json
import pathlib

import numpy as np

DATA = pathlib.Path(__file__).parent / "data" / "controller_ticks.npz"


def test_tick_equals_the_pinned_outputs():
    from quadstep.controller.trot import TrotController
    from quadstep.scenario import ControllerConfig

    data = np.load(DATA)
    # The pins predate the friction-cone force distribution: they hold for the distribution
    # they were recorded with (test_controller.py tests the cone's own solve).
    config = {"force_distribution_friction_cone": False, **json.loads(str(data["config"]))}
    dut = TrotController(ControllerConfig(**config))
    got = np.array([dut.tick(*inputs) for inputs in zip(
        data["memory"], data["time_s"], data["robot_state"], data["foot_forces"],
        data["command"])])
    # Bit for bit: the faster tick does the same floating-point operations in the same order.
    np.testing.assert_array_equal(got, data["expected"])
