# Cutkosky 14, tripod: a small ball held by the thumb, index and middle fingers, away from the
# palm.
name: tripod
taxonomy: {kind: precision, prehensile: true, form: circular, number: 14}
object: {name: ball_30mm, shape: sphere, radius: 0.015, mass: 0.03}
pose: {pos: [-0.025, 0.105, -0.065]}
fingers: [thumb, index, middle]
closing:
  # the thumb's abduction turns it towards the fingers while it flexes
  thumb: [0.5, 1.0, 0.0, 1.0, 1.0]
