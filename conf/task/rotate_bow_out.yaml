# @package _global_
# 000 "Rotate and Bow Out": a cylinder swung up and outwards about an axis beside it.
defaults:
  - override /object: cylinder

task:
  name: rotate_bow_out
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
  description: rotate a cylinder 90 degrees about an x axis 50 mm to its side (it swings up and out)
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [1.0, 0.0, 0.0], angle_deg: -90.0, point: [0.0, 0.05, 0.12], duration: 3.0}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.025, 0.0, 0.0]
    - [-0.025, 0.0, 0.0]
    - [0.0, 0.0, -0.045]
