# @package _global_
# 000 "Sphere translate": a sphere carried 50 mm along x.
defaults:
  - override /object: sphere

task:
  name: sphere_translate
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
  description: translate a sphere 50 mm along x
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: translate, delta: [0.05, 0.0, 0.0], duration: 2.0}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.0, 0.034641, -0.02]
    - [-0.03, -0.0173205, -0.02]
    - [0.03, -0.0173205, -0.02]
