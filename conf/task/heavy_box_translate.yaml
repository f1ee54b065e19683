# @package _global_
# A heavy object: a box of 0.43 kg (density 2000) carried 40 mm sideways.
defaults:
  - override /object: box
object: {density: 2000.0}
task:
  name: heavy_box_translate
  description: carry a heavy box 40 mm along y
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: translate, delta: [0.0, 0.04, 0.0], duration: 2.0}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.03, 0.0, 0.0]
    - [-0.03, 0.0, 0.0]
    - [0.0, 0.0, -0.03]
