name: ellipsoid
shape: ellipsoid
semi_axes: [0.04, 0.03, 0.025]
density: 500.0
