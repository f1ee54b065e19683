# @package _global_
# 000 "Pencil Pickup": a pencil lying on a table is picked up and stood upright.
# Lying along world x (rpy 0, 90, 0), the object's +x axis points down, -x up.
defaults:
  - override /object: pencil

task:
  name: pencil_pickup
  description: lift a pencil lying on a table by 50 mm and turn it upright
  table: {height: 0.0, mu: 0.4}
  start: {pos: [0.0, 0.0, 0.004], rpy_deg: [0.0, 90.0, 0.0]}
  motion:
    - {type: translate, delta: [0.0, 0.0, 0.05], duration: 1.5}
    - {type: rotate, axis: [0.0, 1.0, 0.0], angle_deg: -90.0, duration: 2.0}
    - {type: hold, duration: 0.25}
  # two pinches along the pencil: friction at +-25 mm gives the torque that turns it upright
  contacts:
    - [0.0, 0.004, 0.025]
    - [0.0, -0.004, 0.025]
    - [0.0, 0.004, -0.025]
    - [0.0, -0.004, -0.025]
  environment_contacts:
    - [0.004, 0.0, 0.06]
    - [0.004, 0.0, -0.06]
  base: {pos: [0.0, 0.0, 0.22], rpy_deg: [180.0, 0.0, 0.0], radius: 0.04}
