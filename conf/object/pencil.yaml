# A pencil as a capsule along the object z axis.
name: pencil
shape: capsule
radius: 0.004
half_height: 0.07
density: 700.0
