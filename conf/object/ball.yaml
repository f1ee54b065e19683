# The ball of 004's experiments (DLR Hand II): 0.11 m diameter, 0.1 kg.
name: ball
shape: sphere
radius: 0.055
mass: 0.1
