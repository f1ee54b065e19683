# Cutkosky 11, power sphere: a ball held in the whole hand, every digit wrapped round it and
# the ball against the palm.
name: power_sphere
taxonomy: {kind: power, prehensile: true, form: circular, number: 11}
object: {name: ball_70mm, shape: sphere, radius: 0.035, mass: 0.2}
# the ball under the palm (the palmar side is -z), its top 0.5 mm from the palm's links
pose: {pos: [0.0, 0.09, -0.0425]}
fingers: [thumb, index, middle, ring, small]
