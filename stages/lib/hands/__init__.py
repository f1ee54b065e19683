"""Hand models: morphology, batched kinematics, pinocchio/URDF/MJCF, reference hands, finger
assignment."""
