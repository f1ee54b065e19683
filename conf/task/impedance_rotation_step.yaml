# @package _global_
# Wimböck et al.'s experiment A (section V): the ball of their experiments (0.11 m,
# 0.1 kg) held by the four fingers of the DLR Hand II under their object-level impedance
# controller with the Table I gains, and a step of 0.6 rad about the virtual object frame's z axis
# commanded at t = 10 ms; 1 s simulated. The plan is the grasp held still; the step is the
# controller's (stage.simulate.object_impedance.step).
defaults:
  - override /object: ball
  - override /hand: dlr2

task:
  name: impedance_rotation_step
  base: {pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}
  description: hold the 0.11 m ball on the DLR Hand II; a rotation step of 0.6 rad about the virtual object's z axis at 10 ms
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: hold, duration: 1.0}
  # the thumb on -y, three fingers on +y, 20 degrees below the equator
  contacts:
    - [0.0, -0.051683, -0.018811]
    - [0.036545, 0.036545, -0.018811]
    - [0.0, 0.051683, -0.018811]
    - [-0.036545, 0.036545, -0.018811]

stage:
  simulate:
    controller: object_impedance
    object_impedance:
      # the grasp force Wimböck et al. set by hand: at least 2 N on each connecting spring
      preload_min: 2.0
      step: {at: 0.01, rotation: [0.0, 0.0, 0.6], translation: [0.0, 0.0, 0.0]}
