# @package _global_
# A pivot: a box tipped 30 degrees onto one bottom edge, the edge staying on the table.
defaults:
  - override /object: box
task:
  name: box_tip_edge
  description: tip a box 30 degrees about its bottom edge at +x
  table: {height: 0.0, mu: 0.6}
  start: {pos: [0.0, 0.0, 0.03], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [0.0, 1.0, 0.0], angle_deg: 30.0, point: [0.03, 0.0, 0.0],
       duration: 2.0}
    - {type: hold, duration: 0.25}
  # on the face that lifts and the two beside it: their friction lifts the -x side, as the
  # contacts the stage would choose for the start pose alone (all for epsilon at rest) do not
  contacts:
    - [-0.03, 0.0, 0.0]
    - [0.0, 0.03, 0.0]
    - [0.0, -0.03, 0.0]
  environment_contacts:
    - [0.03, 0.03, -0.03]
    - [0.03, -0.03, -0.03]
    - [-0.03, 0.03, -0.03]
    - [-0.03, -0.03, -0.03]
