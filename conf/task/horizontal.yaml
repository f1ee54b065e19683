# @package _global_
# 000 "Horizontal (without gravity)": a motion built from primitives, out and back along x.
defaults:
  - override /object: box

task:
  name: horizontal
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
  description: translate a box 40 mm along x and back, without gravity
  gravity: false
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: translate, delta: [0.04, 0.0, 0.0], duration: 1.5}
    - {type: translate, delta: [-0.04, 0.0, 0.0], duration: 1.5}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.0, 0.03, 0.0]
    - [0.0, -0.03, 0.0]
    - [-0.03, 0.0, 0.0]
