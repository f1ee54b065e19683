# @package _global_
# A long object flipped end over end in the hand.
defaults:
  - override /object: capsule
task:
  name: capsule_flip
  description: flip a capsule 180 degrees end over end about x
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [1.0, 0.0, 0.0], angle_deg: 180.0, duration: 3.0}
    - {type: hold, duration: 0.25}
  contacts: auto
  n_contacts: 3
