# The controller surrogate calibrated to the footstep dataset data/aliengo_real/train
# (sha256 16a9e2664412) by `quadstep calibrate`; baseline e7c5237bdc21.
# Use its controller block in any scenario; the report is models/controller/aliengo_real.json.
calibrated:
  controller:
    foothold_offset_m: [-0.0097, -0.0073, -0.0044]
    foothold_offset_per_speed_s: [0.0, 0.0132, -0.0067]
    forward_gain_speeds_mps: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    forward_gain_values: [0.7986, 0.8443, 0.9241, 0.9398, 0.956, 0.9785, 0.9718, 0.9918,
      0.9882, 0.9651]
    raibert_feedforward_s: 0.1307
    response_acceleration_limit: [5.5, 1.5, 3.0]
    response_time_constant_s: 0.06
    stance_length_offset_m: 0.0077
    swing_duration_s: 0.26
  description: the controller surrogate calibrated to data/aliengo_real/train
  terrain: {open_ground: true}
