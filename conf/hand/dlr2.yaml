# The DLR Hand II (004: four fingers with 3 DOF each). Dimensions from DLR's public data
# sheet of the DLR Hand II (DLR Institute of Robotics and Mechatronics): four identical
# fingers, four joints and three degrees of freedom each, the medial and distal joints
# coupled 1:1; proximal link 75 mm, medial 40 mm, distal 40 mm; proximal joint
# abduction/adduction +-37 degrees and extension/flexion -55/75 degrees, medial and distal
# -20/105 degrees; Harmonic Drive gears of 1.8 N m (taken as the torque limit). Assumed here:
# the palm's extra degree of freedom held fixed, finger bases 120 mm apart across the palm
# (the thumb opposite three fingers 40 mm apart), fingers pointing along the palm normal (+z)
# at zero angles and flexing towards the palm centre, fingertip hemispheres of 12 mm radius,
# link radius 10 mm, joint speed and acceleration limits of 6 rad/s and 200 rad/s^2 (the data
# sheet used here gives none; these are what its brushless drives do at least). Joint 0 is abduction, joint 1 proximal flexion, joints 2 and 3 the
# coupled medial and distal flexion (coordinate 2).
name: dlr2
kind: reference
# the DAG stage that provides this hand
stage: reference_hand
density: 1500.0
palm_radius: 0.08
fingers:
  - name: thumb
    base_pos: [0.0, -0.06, 0.0]
    base_x: [0.0, 0.0, 1.0]
    base_z: [0.0, 1.0, 0.0]
    axes: [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]]
    lengths: [0.0, 0.075, 0.040, 0.040]
    source: [0, 1, 2, 2]
    ratio: [1.0, 1.0, 1.0, 1.0]
    limits_deg: true
    q_min: [-37.0, -55.0, -20.0]
    q_max: [37.0, 75.0, 105.0]
    tau_max: [1.8, 1.8, 1.8]
    v_max: [6.0, 6.0, 6.0]
    a_max: [200.0, 200.0, 200.0]
    link_radius: 0.010
    tip_radius: 0.012
  - name: fore
    base_pos: [-0.04, 0.06, 0.0]
    base_x: [0.0, 0.0, 1.0]
    base_z: [0.0, -1.0, 0.0]
    axes: [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]]
    lengths: [0.0, 0.075, 0.040, 0.040]
    source: [0, 1, 2, 2]
    ratio: [1.0, 1.0, 1.0, 1.0]
    limits_deg: true
    q_min: [-37.0, -55.0, -20.0]
    q_max: [37.0, 75.0, 105.0]
    tau_max: [1.8, 1.8, 1.8]
    v_max: [6.0, 6.0, 6.0]
    a_max: [200.0, 200.0, 200.0]
    link_radius: 0.010
    tip_radius: 0.012
  - name: middle
    base_pos: [0.0, 0.06, 0.0]
    base_x: [0.0, 0.0, 1.0]
    base_z: [0.0, -1.0, 0.0]
    axes: [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]]
    lengths: [0.0, 0.075, 0.040, 0.040]
    source: [0, 1, 2, 2]
    ratio: [1.0, 1.0, 1.0, 1.0]
    limits_deg: true
    q_min: [-37.0, -55.0, -20.0]
    q_max: [37.0, 75.0, 105.0]
    tau_max: [1.8, 1.8, 1.8]
    v_max: [6.0, 6.0, 6.0]
    a_max: [200.0, 200.0, 200.0]
    link_radius: 0.010
    tip_radius: 0.012
  - name: ring
    base_pos: [0.04, 0.06, 0.0]
    base_x: [0.0, 0.0, 1.0]
    base_z: [0.0, -1.0, 0.0]
    axes: [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]]
    lengths: [0.0, 0.075, 0.040, 0.040]
    source: [0, 1, 2, 2]
    ratio: [1.0, 1.0, 1.0, 1.0]
    limits_deg: true
    q_min: [-37.0, -55.0, -20.0]
    q_max: [37.0, 75.0, 105.0]
    tau_max: [1.8, 1.8, 1.8]
    v_max: [6.0, 6.0, 6.0]
    a_max: [200.0, 200.0, 200.0]
    link_radius: 0.010
    tip_radius: 0.012
