"""The black-box controller surrogate: a blind velocity-tracking trot (see trot.py).

Nothing in planning/, motion_models/ or perception/ imports this package: they see the
robot only through the high-level state (quadstep.sensing) and the velocity command.

- `robot.AddBlindRobot(builder, world, scenario, seed)` adds and wires the controller, the foot
  forces, the stance detector and the high-level state to a `quadstep.world.MakeWorld` world;
  connect the velocity command to `BlindRobot.velocity_command_input`.
- `surrogate.ControllerSurrogate`: the LeafSystem (ports velocity_command, robot_state,
  foot_forces -> desired_state, feedforward_torque, reference_velocity, clamped_command,
  command_status, gait_state).
- The algorithm, plain numpy: `trot.TrotController` (one tick), `gait` (scheduler with the
  full-stance phase), `swing` (lift/travel/descend, Raibert footholds), `stance` (weighted
  force distribution), `response` (clamping, NaN guard, lag + acceleration limit).
- `track`: `quadstep track` and `RunTracking(scenario, schedule, duration_s)`.
Configuration: `quadstep.scenario.ControllerConfig` (and SensingConfig for the sensing).
"""
