# @package _global_
# 002 section 5: an egg (a = 40 mm, b = 25 mm) with its origin C_o at (0, 0, -0.150) m in the
# hand frame C_h, turned 45 degrees about x, is rotated -90 degrees about the x axis through
# C_o, on the Karlsruhe Dextrous Hand (three fingers pointing down from the hand frame).
# The object frame is the egg's centre of mass, 5.625 mm from C_o along the egg axis, so the
# start position is C_o + Rx(45 deg) (0, 0, 0.005625).
defaults:
  - override /object: egg

task:
  name: egg_rotate
  description: rotate an egg -90 degrees about x (002's example on the Karlsruhe hand)
  mu: 0.5
  start: {pos: [0.0, -0.0039775, -0.1460225], rpy_deg: [45.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [1.0, 0.0, 0.0], angle_deg: -90.0, point: [0.0, 0.0, -0.15], duration: 3.0}
    - {type: hold, duration: 0.25}
  # on the equator (egg z = 0, object z = -5.625 mm), 120 degrees apart
  contacts:
    - [0.0, 0.025, -0.005625]
    - [-0.0216506, -0.0125, -0.005625]
    - [0.0216506, -0.0125, -0.005625]
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
