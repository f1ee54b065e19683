# A narrower set than the default: a well-calibrated bench.
defaults:
  - default
  - _self_

mass: [0.9, 1.1]
friction: [0.8, 1.1]
position: 0.001
rotation_deg: 1.0
tip_radius: 0.0002
link_length: 0.0002
torque_noise: 0.01
