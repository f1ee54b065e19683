# @package _global_
# A hand from the side: a cylinder twisted 90 degrees about its own axis.
defaults:
  - override /object: cylinder
task:
  name: cylinder_twist_side
  description: twist a standing cylinder 90 degrees about z, the hand beside it
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [0.0, 0.0, 1.0], angle_deg: 90.0, duration: 2.0}
    - {type: hold, duration: 0.25}
  contacts: auto
  n_contacts: 3
  base: {pos: [0.0, -0.12, 0.12], rpy_deg: [-90.0, 0.0, 0.0], radius: 0.05}
