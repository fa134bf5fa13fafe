# The paper's terrains (Taouil et al., IROS 2023, Fig. 4), placed as issue 2 specifies.
# x is a gap's or step's near edge along +x; all on a 1.2 m walkway whose floor top is z = 0.
# Format: docs/scenario-format.md (defaults live in src/quadstep/scenario.py).
# No planner: blocks: every scenario gets PlannerConfig's defaults, as a user's own does
# (analysis/table2.py also runs them with the paper's own action set, forward speeds only).

scenario_1:
  description: Two symmetric gaps across the walkway, 10 cm at x = 1.00 and 15 cm at x = 2.00.
  start: {x: 0.0, y: 0.0, yaw: 0.0}
  goal: {x: 3.0, y: 0.0}
  terrain:
    features:
    - !Gap {x: 1.00, width: 0.10}
    - !Gap {x: 2.00, width: 0.15}

scenario_2:
  description: >-
    A 15 cm gap under the left side at x = 1.00, a 15 cm gap under the right side at
    x = 1.60, and a 6 cm step from x = 2.30 to 2.90.
  start: {x: 0.0, y: 0.0, yaw: 0.0}
  goal: {x: 3.4, y: 0.0}
  terrain:
    features:
    - !Gap {x: 1.00, width: 0.15, y_min: 0.0}
    - !Gap {x: 1.60, width: 0.15, y_max: 0.0}
    - !Step {x: 2.30, length: 0.60, height: 0.06}

scenario_3:
  description: >-
    A symmetric 10 cm gap at x = 0.90, a 12 cm gap on the left at x = 1.50, a 13 cm gap on
    the right at x = 2.00, and 6 cm steps from 2.50 to 2.90 and from 3.30 to 3.70.
  start: {x: 0.0, y: 0.0, yaw: 0.0}
  goal: {x: 4.2, y: 0.0}
  terrain:
    # 6.5 m long (to x = 5.5), not the default 5.5 m: the default walkway ends 0.30 m past
    # this goal, where the front feet land as the robot arrives; the paper's terrain does
    # not drop off there.
    length: 6.5
    features:
    - !Gap {x: 0.90, width: 0.10}
    - !Gap {x: 1.50, width: 0.12, y_min: 0.0}
    - !Gap {x: 2.00, width: 0.13, y_max: 0.0}
    - !Step {x: 2.50, length: 0.40, height: 0.06}
    - !Step {x: 3.30, length: 0.40, height: 0.06}

stairs:
  description: Three 5 cm risers at x = 1.00, 1.30 and 1.60 up to a 15 cm landing 1.00 m long.
  start: {x: 0.0, y: 0.0, yaw: 0.0}
  goal: {x: 2.3, y: 0.0}
  terrain:
    features:
    - !Step {x: 1.00, length: 0.30, height: 0.05}
    - !Step {x: 1.30, length: 0.30, height: 0.10}
    - !Step {x: 1.60, length: 1.00, height: 0.15}

flat: {}
