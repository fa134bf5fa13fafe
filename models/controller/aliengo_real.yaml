# The controller surrogate calibrated to the footstep dataset data/aliengo_real/train
# (sha256 16a9e2664412) by `quadstep calibrate`; baseline e7c5237bdc21.
# Use its controller block in any scenario; the report is models/controller/aliengo_real.json.
calibrated:
  controller:
    foothold_offset_m: [-0.0172, -0.008, -0.0038]
    foothold_offset_per_speed_s: [0.0, 0.0155, -0.0055]
    forward_gain_speeds_mps: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    forward_gain_values: [0.9463, 0.9544, 0.9525, 0.9436, 0.9447, 0.9454, 0.9441,
      0.9488, 0.9329, 0.9254]
    raibert_feedforward_s: 0.1469
    response_acceleration_limit: [6.0, 1.5, 3.0]
    response_time_constant_s: 0.06
    stance_length_offset_m: 0.0081
    swing_duration_s: 0.26
  description: the controller surrogate calibrated to data/aliengo_real/train
  terrain: {open_ground: true}
