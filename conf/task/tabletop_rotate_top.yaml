# @package _global_
# 000 "Tabletop overtop": a box turned on a table by a hand from above.
defaults:
  - override /object: box

task:
  name: tabletop_rotate_top
  description: rotate a box resting on a table 90 degrees about z, hand above it
  table: {height: 0.0, mu: 0.4}
  start: {pos: [0.0, 0.0, 0.03], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [0.0, 0.0, 1.0], angle_deg: 90.0, duration: 3.0}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.03, 0.0, 0.01]
    - [-0.03, 0.0, 0.01]
    - [0.0, 0.0, 0.03]
  environment_contacts:
    - [0.03, 0.03, -0.03]
    - [-0.03, 0.03, -0.03]
    - [-0.03, -0.03, -0.03]
    - [0.03, -0.03, -0.03]
  base: {pos: [0.0, 0.0, 0.2], rpy_deg: [180.0, 0.0, 0.0], radius: 0.05}
