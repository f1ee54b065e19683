# @package _global_
# 000 "Vertical flip": a box turned over (180 degrees about a horizontal axis) in the hand.
defaults:
  - override /object: box

task:
  name: vertical_flip
  description: flip a box 180 degrees about the horizontal x axis
  dt: 0.05
  gravity: true
  mu: 0.8
  start:
    pos: [0.0, 0.0, 0.12]
    rpy_deg: [0.0, 0.0, 0.0]
  motion:
    - {type: rotate, axis: [1.0, 0.0, 0.0], angle_deg: 180.0, duration: 3.0}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.03, 0.0, 0.0]
    - [-0.03, 0.0, 0.0]
    - [0.0, 0.0, -0.03]
  base:
    pos: [0.0, 0.0, 0.0]
    rpy_deg: [0.0, 0.0, 0.0]
    radius: 0.05
