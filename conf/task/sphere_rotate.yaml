# @package _global_
# 000 "Sphere Rotation": a sphere turned 90 degrees about the vertical axis.
defaults:
  - override /object: sphere

task:
  name: sphere_rotate
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
  description: rotate a 40 mm sphere 90 degrees about z
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [0.0, 0.0, 1.0], angle_deg: 90.0, duration: 2.5}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.0, 0.034641, -0.02]
    - [-0.03, -0.0173205, -0.02]
    - [0.03, -0.0173205, -0.02]
