# @package _global_
# A user's mesh (PLY): a cone lifted 30 mm and turned 60 degrees, contacts and palm chosen.
defaults:
  - override /object: cone
task:
  name: cone_lift_turn
  description: lift a cone 30 mm and turn it 60 degrees about x
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: translate, delta: [0.0, 0.0, 0.03], duration: 1.0}
    - {type: rotate, axis: [1.0, 0.0, 0.0], angle_deg: 60.0, duration: 2.0}
    - {type: hold, duration: 0.25}
  contacts: auto
  n_contacts: 3
