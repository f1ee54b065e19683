# @package _global_
# 000 "Translate": a box carried sideways.
defaults:
  - override /object: box

task:
  name: translate
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
  description: translate a box 50 mm along x
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: translate, delta: [0.05, 0.0, 0.0], duration: 2.0}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.0, 0.03, 0.0]
    - [0.0, -0.03, 0.0]
    - [0.0, 0.0, -0.03]
