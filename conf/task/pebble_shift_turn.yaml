# @package _global_
# A user's mesh (OBJ): a pebble shifted 30 mm and turned 45 degrees about z.
defaults:
  - override /object: pebble
task:
  name: pebble_shift_turn
  description: shift a pebble 30 mm along y while turning it 45 degrees about z
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: translate, delta: [0.0, 0.03, 0.0], duration: 1.5}
    - {type: rotate, axis: [0.0, 0.0, 1.0], angle_deg: 45.0, duration: 1.5}
    - {type: hold, duration: 0.25}
  contacts: auto
  n_contacts: 3
