# Cutkosky 13, precision sphere: a ball held away from the palm by the distal phalanges of the
# thumb and the four fingers round it.
name: precision_sphere
taxonomy: {kind: precision, prehensile: true, form: circular, number: 13}
object: {name: ball_50mm, shape: sphere, radius: 0.025, mass: 0.08}
pose: {pos: [0.005, 0.09, -0.065]}
fingers: [thumb, index, middle, ring, small]
closing:
  # the thumb's abduction turns it towards the fingers while it flexes
  thumb: [0.5, 1.0, 0.0, 1.0, 1.0]
