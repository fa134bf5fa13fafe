"""The planner's discrete action sets: velocity commands (vx, vy, yaw_rate) in the base frame.

The paper's set is forward speeds 0.0..1.0 m/s in steps of 0.1 (11 actions). The
widened set adds lateral speeds and yaw rates as a product:
forward x ({0} + lateral) x ({0} + yaw), the lateral speeds only with the forward speeds
near rest (PlannerConfig.lateral_max_forward_speed_mps).
"""

import dataclasses as dc
import functools
import math
import typing

import numpy as np


@dc.dataclass(frozen=True)
class ActionSet:
    """M velocity commands and which of them may follow a zero command.

    Attributes:
        commands: (M, 3) float array of (vx, vy, yaw_rate), base frame (m/s, m/s, rad/s).
        from_rest: (M,) bool, True where |command| is at most one action step in every
            component (the original implementation's rule: from 0.0 the next is 0.1 m/s).
        forward_only (derived): no lateral or yaw-rate command.
        turning (derived): (M,) bool, True where the command has a lateral or yaw-rate part.
        yaw_rates (derived): some command has a yaw rate.
    """
    commands: np.ndarray
    from_rest: np.ndarray

    def __post_init__(self):
        # Python copies for the search's inner loop.
        object.__setattr__(self, "commands_list", np.asarray(self.commands).tolist())
        object.__setattr__(self, "forward_only", bool(np.all(self.commands[:, 1:] == 0.0)))
        turning = np.ascontiguousarray(np.any(self.commands[:, 1:] != 0.0, axis=1))
        turning.setflags(write=False)
        object.__setattr__(self, "turning", turning)
        object.__setattr__(self, "yaw_rates", bool(np.any(self.commands[:, 2] != 0.0)))

    def __len__(self) -> int:
        return len(self.commands)


def _grid(minimum: float, maximum: float, step: float) -> np.ndarray:
    if step <= 0 or maximum < minimum:
        raise ValueError(f"empty forward-speed range [{minimum}, {maximum}] step {step}")
    count = int(np.floor((maximum - minimum) / step + 1e-9)) + 1
    # Rounded so that 0.30000000000000004 becomes 0.3 (duplicate keys and printing).
    return np.round(minimum + step * np.arange(count), 9)


def make_action_set(forward_speeds_mps: typing.Sequence[float],
                    lateral_speeds_mps: typing.Sequence[float] = (),
                    yaw_rates_radps: typing.Sequence[float] = (),
                    lateral_max_forward_mps: float = math.inf) -> ActionSet:
    """The product forward x ({0} + lateral) x ({0} + yaw), forward-major, duplicates removed;
    a lateral speed only with forward speeds of magnitude at most `lateral_max_forward_mps`."""
    forward = np.unique(np.asarray(forward_speeds_mps, float))
    lateral = np.unique(np.concatenate([[0.0], np.asarray(lateral_speeds_mps, float)]))
    yaw = np.unique(np.concatenate([[0.0], np.asarray(yaw_rates_radps, float)]))
    vx, vy, wz = np.meshgrid(forward, lateral, yaw, indexing="ij")
    commands = np.stack([vx.ravel(), vy.ravel(), wz.ravel()], axis=1)
    keep = (commands[:, 1] == 0.0) | (np.abs(commands[:, 0]) <= lateral_max_forward_mps + 1e-9)
    commands = np.ascontiguousarray(commands[keep])

    def smallest_step(values):
        magnitudes = np.unique(np.abs(values[values != 0.0]))
        return magnitudes[0] if len(magnitudes) else 0.0

    limits = np.array([smallest_step(forward), smallest_step(lateral), smallest_step(yaw)])
    from_rest = np.all(np.abs(commands) <= limits + 1e-9, axis=1)
    commands.setflags(write=False)
    from_rest.setflags(write=False)
    return ActionSet(commands=commands, from_rest=from_rest)


def action_set_from_config(config) -> ActionSet:
    """The action set that a PlannerConfig describes (memoised on its values)."""
    return _cached_action_set(
        float(config.forward_speed_min_mps), float(config.forward_speed_max_mps),
        float(config.forward_speed_step_mps), tuple(map(float, config.lateral_speeds_mps)),
        tuple(map(float, config.yaw_rates_radps)), float(config.lateral_max_forward_speed_mps))


@functools.lru_cache(maxsize=32)
def _cached_action_set(vx_min, vx_max, vx_step, lateral, yaw, lateral_max_forward) -> ActionSet:
    return make_action_set(_grid(vx_min, vx_max, vx_step), lateral, yaw, lateral_max_forward)
