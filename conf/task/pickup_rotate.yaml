# @package _global_
# 000 "Pick up and rotate": a box lifted off a table by a hand from above, then turned.
defaults:
  - override /object: box

task:
  name: pickup_rotate
  description: lift a box 60 mm off a table, then rotate it 90 degrees about x
  table: {height: 0.0, mu: 0.5}
  start: {pos: [0.0, 0.0, 0.03], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: translate, delta: [0.0, 0.0, 0.06], duration: 1.5}
    - {type: rotate, axis: [1.0, 0.0, 0.0], angle_deg: 90.0, duration: 2.0}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.03, 0.0, 0.01]
    - [-0.03, 0.0, 0.01]
    - [0.0, 0.03, 0.015]
  environment_contacts:
    - [0.03, 0.03, -0.03]
    - [-0.03, 0.03, -0.03]
    - [-0.03, -0.03, -0.03]
    - [0.03, -0.03, -0.03]
  base: {pos: [0.0, 0.0, 0.22], rpy_deg: [180.0, 0.0, 0.0], radius: 0.05}
