# @package _global_
# 000 "Sphere Rotation + xy translation": a rotation, then translations along x and y.
defaults:
  - override /object: sphere

task:
  name: sphere_rotate_xy_translate
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
  description: rotate a sphere 90 degrees about z, then translate it 30 mm along x and 30 mm along y
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [0.0, 0.0, 1.0], angle_deg: 90.0, duration: 2.0}
    - {type: translate, delta: [0.03, 0.0, 0.0], duration: 1.25}
    - {type: translate, delta: [0.0, 0.03, 0.0], duration: 1.25}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.0, 0.034641, -0.02]
    - [-0.03, -0.0173205, -0.02]
    - [0.03, -0.0173205, -0.02]
