# Cutkosky 12, precision disk: a disk (a jar's lid) held flat by the distal phalanges of the
# thumb and the four fingers spread round its rim, away from the palm.
name: precision_disk
taxonomy: {kind: precision, prehensile: true, form: circular, number: 12}
object: {name: disk_60x12mm, shape: cylinder, radius: 0.03, half_height: 0.006, mass: 0.05}
# the disk's axis along the palm's normal, under the fingers
pose: {pos: [-0.01, 0.075, -0.065]}
fingers: [thumb, index, middle, ring, small]
closing:
  # the thumb's abduction turns it towards the fingers while it flexes
  thumb: [0.5, 1.0, 0.0, 1.0, 1.0]
