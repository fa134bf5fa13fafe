# Blind step-down terrains (analysis/blind_stepdown.py).

stairs_down:
  description: 4 cm risers 0.30 m apart up to 12 cm and down again (x = 1.0 to 2.5)
  start: {x: 0.0, y: 0.0, yaw: 0.0}
  goal: {x: 3.3, y: 0.0}
  time_limit: 25.0
  terrain:
    features:
    - !Step {x: 1.0, length: 0.3, height: 0.04}
    - !Step {x: 1.3, length: 0.3, height: 0.08}
    - !Step {x: 1.6, length: 0.3, height: 0.12}
    - !Step {x: 1.9, length: 0.3, height: 0.08}
    - !Step {x: 2.2, length: 0.3, height: 0.04}
platform_7cm:
  description: a 0.6 m platform 7 cm high (x = 1.0 to 1.6)
  start: {x: 0.0, y: 0.0, yaw: 0.0}
  goal: {x: 2.4, y: 0.0}
  time_limit: 25.0
  terrain:
    features:
    - !Step {x: 1.0, length: 0.6, height: 0.07}
platform_5cm:
  description: a 0.6 m platform 5 cm high (x = 1.0 to 1.6)
  start: {x: 0.0, y: 0.0, yaw: 0.0}
  goal: {x: 2.4, y: 0.0}
  time_limit: 25.0
  terrain:
    features:
    - !Step {x: 1.0, length: 0.6, height: 0.05}
