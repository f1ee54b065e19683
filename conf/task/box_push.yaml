# @package _global_
# A push: a box slid 40 mm along a table, with kinetic friction under it.
defaults:
  - override /object: box
task:
  name: box_push
  description: slide a box 40 mm along x on a table
  table: {height: 0.0, mu: 0.3}
  start: {pos: [0.0, 0.0, 0.03], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: translate, delta: [0.04, 0.0, 0.0], duration: 2.0}
    - {type: hold, duration: 0.25}
  contacts: auto
  n_contacts: 3
  environment_contacts:
    - [0.03, 0.03, -0.03]
    - [-0.03, 0.03, -0.03]
    - [-0.03, -0.03, -0.03]
    - [0.03, -0.03, -0.03]
