# @package _global_
# 004 section V, translation step: the ball (0.11 m, 0.1 kg) moved 0.06 m along y on the
# DLR Hand II.
defaults:
  - override /object: ball

task:
  name: ball_translate
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
  description: translate a 0.11 m ball 0.06 m along y (004's translation step)
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: translate, delta: [0.0, 0.06, 0.0], duration: 1.5}
    - {type: hold, duration: 0.5}
  contacts:
    - [0.0, -0.051683, -0.018811]
    - [0.036545, 0.036545, -0.018811]
    - [0.0, 0.051683, -0.018811]
    - [-0.036545, 0.036545, -0.018811]
