# A capsule (a marker pen): radius 12 mm, 80 mm between the caps' centres.
name: capsule
shape: capsule
radius: 0.012
half_height: 0.04
density: 800.0
