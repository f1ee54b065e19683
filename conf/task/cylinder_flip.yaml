# @package _global_
# A cylinder turned end over end by 90 degrees, lying down at the end.
defaults:
  - override /object: cylinder
task:
  name: cylinder_flip
  description: turn a standing cylinder 90 degrees about x onto its side
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [1.0, 0.0, 0.0], angle_deg: 90.0, duration: 2.5}
    - {type: hold, duration: 0.25}
  contacts: auto
  n_contacts: 3
