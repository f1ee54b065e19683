# Cutkosky 15 (non-prehensile: hook, platform, push), platform: a box resting on the flat
# hand, palm up; the fingers stay straight and the weight presses the box onto them. No force
# closure: it holds against gravity (and disturbances that do not lift it) only.
name: platform
taxonomy: {kind: power, prehensile: false, form: flat, number: 15}
object: {name: box_60x100x20mm, shape: box, half_extents: [0.03, 0.05, 0.01], mass: 0.15}
# the box under the palmar side (-z), 0.1 mm from the digits' links; palm up, so gravity
# points from the box towards the palm (+z)
pose: {pos: [0.004, 0.075, -0.0171]}
fingers: [index, middle, ring, small]
closing:
  index: [0.0, 0.0, 0.0, 0.0, 0.0]
  middle: [0.0, 0.0, 0.0, 0.0, 0.0]
  ring: [0.0, 0.0, 0.0, 0.0, 0.0]
  small: [0.0, 0.0, 0.0, 0.0, 0.0]
gravity: [0.0, 0.0, 1.0]
