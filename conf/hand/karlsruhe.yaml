# The Karlsruhe Dextrous Hand (002, section 5): three identical fingers with three revolute
# joints each, bases at the corners of an equilateral triangle around the hand frame C_h.
#
# From 002: link lengths l1 = 20, l2 = 55, l3 = 54 mm (eq. 5.2); hemispherical fingertips of
# r = 10 mm centred at the end of link three; the first joint turns about the base z axis and
# the other two about parallel axes, so that the end of link three is at
#   (c1 (l3 c23 + l2 c2 + l1), s1 (l3 c23 + l2 c2 + l1), l3 s23 + l2 s2)   (eq. 5.3),
# i.e. joints 2 and 3 turn about -y of the frame after joint 1.
# Inferred from the garbled eq. 5.1 (the extraction lost its layout): bases at 50 mm from the
# centre, at 90, -30 and 210 degrees, 80 mm below C_h (h_r_b1 = (0, 50, -80) mm,
# h_r_b2,3 = (+-50 cos 30, -50 sin 30, -80) mm); each finger points down (base x = -z of C_h)
# with its first joint about the outward radial direction (base z), so fingers 1..3 are the
# same finger turned by 0, -120 and +120 degrees about the z axis of C_h. Not stated in 002
# and chosen here: joint ranges of +-90 degrees (+-135 for the third joint, which 002's egg
# grasp needs: its fingertips close to 35 mm from the hand axis), joint torque limits of
# 0.5 N m, link radius 8 mm, joint speed and acceleration limits of 6 rad/s and 200 rad/s^2.
# 002 describes hemispherical fingertips; at 002's egg contacts on the equator no pose of
# this model touches within 90 degrees of the tip's axis (the nearest is 119 degrees, over
# every joint range up to +-180 degrees for the third joint), so the fingertips are modelled
# here as full spheres, usable all round (tip_surface: sphere).
name: karlsruhe
kind: reference
# the DAG stage that provides this hand
stage: reference_hand
density: 1200.0
palm_radius: 0.06
tip_surface: sphere
fingers:
  - name: finger1
    base_pos: [0.0, 0.05, -0.08]
    base_x: [0.0, 0.0, -1.0]
    base_z: [0.0, 1.0, 0.0]
    axes: [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]]
    lengths: [0.020, 0.055, 0.054]
    limits_deg: true
    q_min: [-90.0, -90.0, -135.0]
    q_max: [90.0, 90.0, 135.0]
    tau_max: [0.5, 0.5, 0.5]
    v_max: [6.0, 6.0, 6.0]
    a_max: [200.0, 200.0, 200.0]
    link_radius: 0.008
    tip_radius: 0.010
  - name: finger2
    base_pos: [0.0433013, -0.025, -0.08]
    base_x: [0.0, 0.0, -1.0]
    base_z: [0.8660254, -0.5, 0.0]
    axes: [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]]
    lengths: [0.020, 0.055, 0.054]
    limits_deg: true
    q_min: [-90.0, -90.0, -135.0]
    q_max: [90.0, 90.0, 135.0]
    tau_max: [0.5, 0.5, 0.5]
    v_max: [6.0, 6.0, 6.0]
    a_max: [200.0, 200.0, 200.0]
    link_radius: 0.008
    tip_radius: 0.010
  - name: finger3
    base_pos: [-0.0433013, -0.025, -0.08]
    base_x: [0.0, 0.0, -1.0]
    base_z: [-0.8660254, -0.5, 0.0]
    axes: [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]]
    lengths: [0.020, 0.055, 0.054]
    limits_deg: true
    q_min: [-90.0, -90.0, -135.0]
    q_max: [90.0, 90.0, 135.0]
    tau_max: [0.5, 0.5, 0.5]
    v_max: [6.0, 6.0, 6.0]
    a_max: [200.0, 200.0, 200.0]
    link_radius: 0.008
    tip_radius: 0.010
