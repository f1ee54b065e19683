# @package _global_
# 000 "Vertical Rotate": a box turned 90 degrees about the vertical axis.
defaults:
  - override /object: box

task:
  name: vertical_rotate
  description: rotate a box 90 degrees about the vertical z axis
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [0.0, 0.0, 1.0], angle_deg: 90.0, duration: 2.5}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.03, 0.0, 0.0]
    - [-0.03, 0.0, 0.0]
    - [0.0, 0.0, -0.03]
  # a palm wide enough for the fingers to stand clear of the box's corners as it turns
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.08}
