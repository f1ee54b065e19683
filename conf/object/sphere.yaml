name: sphere
shape: sphere
radius: 0.04
density: 500.0
