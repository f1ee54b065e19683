# @package _global_
# 000 "Circle in plane (without gravity)": the box centre runs once round a horizontal circle.
defaults:
  - override /object: box

task:
  name: circle
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
  description: move a box once round a circle of 30 mm radius in the horizontal plane, without gravity
  gravity: false
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: circle, normal: [0.0, 0.0, 1.0], radius: 0.03, start_dir: [1.0, 0.0, 0.0], duration: 4.0}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.03, 0.0, 0.0]
    - [-0.03, 0.0, 0.0]
    - [0.0, 0.03, 0.0]
