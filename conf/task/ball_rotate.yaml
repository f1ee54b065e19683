# @package _global_
# 004 section V, rotation step: the ball (0.11 m, 0.1 kg) turned 0.6 rad about z on the DLR
# Hand II (four fingers, 3 DOF each). Contacts 20 degrees below the equator: the thumb on -y,
# three fingers on +y.
defaults:
  - override /object: ball

task:
  name: ball_rotate
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
  description: rotate a 0.11 m ball 0.6 rad (34.38 degrees) about z (004's rotation step)
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [0.0, 0.0, 1.0], angle_deg: 34.377468, duration: 1.5}
    - {type: hold, duration: 0.5}
  contacts:
    - [0.0, -0.051683, -0.018811]
    - [0.036545, 0.036545, -0.018811]
    - [0.0, 0.051683, -0.018811]
    - [-0.036545, 0.036545, -0.018811]
