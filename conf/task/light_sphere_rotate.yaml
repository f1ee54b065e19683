# @package _global_
# A light object: a 20 g sphere turned 90 degrees about z.
defaults:
  - override /object: sphere
object: {mass: 0.02}
task:
  name: light_sphere_rotate
  description: turn a light sphere 90 degrees about z
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [0.0, 0.0, 1.0], angle_deg: 90.0, duration: 2.0}
    - {type: hold, duration: 0.25}
  contacts: auto
  n_contacts: 3
