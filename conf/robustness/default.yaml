# The perturbation set (stages.lib.physics.perturb): `samples` seeded draws of how the bench differs
# from the nominal model the plan was made for, each one simulation of the plan under
# stage.simulate's controller, which is not told. Draws are uniform within the ranges (the
# start offsets within a ball), the torque noise Gaussian and white.
samples: 16
seed: 0
# scale of the object's mass and inertia
mass: [0.8, 1.2]
# scale of the friction coefficient (fingertips and table)
friction: [0.6, 1.2]
# the object's start position within `position` (m) of the plan's, and its start
# orientation within rotation_deg (deg) of it, about any axis
position: 0.003
rotation_deg: 3.0
# manufacturing tolerance: every fingertip radius and every link length within +- (m)
tip_radius: 0.0005
link_length: 0.0005
# each drive's torque noise, its standard deviation as a fraction of the drive's limit
torque_noise: 0.02
