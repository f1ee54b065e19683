# @package _global_
# A hand from above: a box picked off a table and lifted 40 mm.
defaults:
  - override /object: box
task:
  name: box_lift_from_above
  description: lift a box 40 mm off a table, the hand above it
  table: {height: 0.0, mu: 0.5}
  start: {pos: [0.0, 0.0, 0.03], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: translate, delta: [0.0, 0.0, 0.04], duration: 2.0}
    - {type: hold, duration: 0.25}
  contacts: auto
  n_contacts: 3
  environment_contacts:
    - [0.03, 0.03, -0.03]
    - [-0.03, 0.03, -0.03]
    - [-0.03, -0.03, -0.03]
    - [0.03, -0.03, -0.03]
  base: {pos: [0.0, 0.0, 0.18], rpy_deg: [180.0, 0.0, 0.0], radius: 0.05}
