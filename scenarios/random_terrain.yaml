# The random-terrain benchmark's default distribution (`quadstep benchmark`; format:
# docs/benchmark.md, defaults in src/quadstep/evaluation/terrain_suite.py). It follows
# issue 14's held-out suites: gaps of 6-15 cm, either across the walkway or cut under one
# side at a random lateral split; platforms of 3-7 cm that end in a step down; stairs of
# 4 cm risers, up and then down; 2-5 features at least 0.35 m apart. Every [min, max] is
# drawn uniformly; a terrain's draws depend on its seed alone.
# No `base:`: every other section is the default, so the benchmark measures the settings
# that a user's own scenario gets (PlannerConfig's defaults). To measure another planner
# block, point `base:` at a scenario that has it, e.g. {file: paper.yaml, name: scenario_1}
# (a relative file is read from beside this one).

description: Gaps of 6-15 cm, platforms of 3-7 cm, stairs of 4 cm risers; 2-5 features at least 0.35 m apart.
features:
  count: [2, 5]
  spacing_m: [0.35, 0.75]
  gap:
    probability: 0.4
    width_m: [0.06, 0.15]
    one_sided_probability: 0.5
    split_y_m: [-0.10, 0.10]
  platform:
    probability: 0.3
    height_m: [0.03, 0.07]
    length_m: [0.35, 0.70]
  stairs:
    probability: 0.3
    riser_m: [0.04, 0.04]
    steps: [2, 3]
    tread_m: [0.30, 0.30]
    landing_m: [0.30, 0.60]
walkway:
  width_m: 1.2
  behind_start_m: 1.0
  beyond_goal_m: 1.0
placement:
  start_x_m: 0.0
  start_y_m: [0.0, 0.0]
  start_yaw_rad: [0.0, 0.0]
  run_up_m: [0.8, 1.2]
  goal_after_m: [0.4, 0.8]
  goal_y_m: [0.0, 0.0]
time_limit:
  per_m_s: 3.0
  plus_s: 4.0
