# @package _global_
# 000 "Hemisphere (with gravity)": the box centre sweeps over a hemisphere and back to its top.
defaults:
  - override /object: box

task:
  name: hemisphere
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
  description: sweep a box over a 30 mm hemisphere (down to 30 degrees elevation, 180 degrees round)
  gravity: true
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: hemisphere, normal: [0.0, 0.0, 1.0], radius: 0.03, sweep_deg: 180.0, min_elevation_deg: 30.0, duration: 4.0}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.03, 0.0, 0.0]
    - [-0.03, 0.0, 0.0]
    - [0.0, 0.0, -0.03]
