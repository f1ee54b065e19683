name: box
shape: box
half_extents: [0.03, 0.03, 0.03]
density: 500.0
