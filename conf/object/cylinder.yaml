name: cylinder
shape: cylinder
radius: 0.025
half_height: 0.045
density: 500.0
