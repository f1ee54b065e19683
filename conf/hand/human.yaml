# A human hand after 003 (Santos hand): each digit a Denavit-Hartenberg chain of five
# revolute joints, with 003's D-H table (theta = q + offset, d = 0, a = (0, l1, 0, l2, l3),
# alpha = (-90, 90, -90, 0, 0) degrees) and its ranges of motion, scaled by hand length HL
# and breadth HB (003's 95 % male: HL = 190 mm, HB = 90 mm).
# From 003: the D-H table and ranges (given for the index finger, used for every digit); the
# ring finger's segments at HL = 200 mm (metacarpal 67.56, proximal 60.81, middle 33, distal
# 21.4 mm), kept as fractions of HL. Assumed here: l1 = metacarpal, l2 = proximal,
# l3 = middle + distal; the other digits' segment fractions from the anthropometric
# literature (Buchholz, Armstrong and Goldstein 1992, quoted, not re-checked here); digit
# bases at the wrist, spread across the breadth (fractions of HB along x); the D-H base frame
# of every digit is the palm frame; no coupling; torque limits of 2 N m; joint speed and
# acceleration limits of 6 rad/s and 200 rad/s^2 (well within a human finger's).
name: human
kind: reference
# the DAG stage that provides this hand
stage: reference_hand
builder: dh
hand_length: 0.190
hand_breadth: 0.090
# the table is the right hand's; left is its mirror image through the palm's yz plane (the
# digits' bases and axes reflected, flexion positive on both)
side: right
density: 1100.0
# digits 14 mm wide: the bases are 14.4 mm apart at HB = 90 mm (ring to small), so wider
# digits would overlap side by side at rest
link_radius: 0.007
tip_radius: 0.007
tau_max: 2.0
v_max: 6.0
a_max: 200.0
dh:
  theta_offset_deg: [90.0, 0.0, 0.0, 0.0, 0.0]
  alpha_deg: [-90.0, 90.0, -90.0, 0.0, 0.0]
  q_min_deg: [0.0, -25.0, 0.0, -10.0, -15.0]
  q_max_deg: [60.0, 35.0, 60.0, 55.0, 80.0]
digits:
  # segments (metacarpal, proximal, middle, distal) / HL; base (x / HB, y / HL)
  # the thumb's base is turned so that it opposes the fingers (its flexion carries its tip
  # across the palm, towards +x and the palmar side, -z) and points along (-0.36, 0.86,
  # -0.35) at rest: the index finger's table alone would make it a sixth parallel finger
  thumb: {segments: [0.251, 0.196, 0.0, 0.158], base: [-0.40, 0.05],
          base_rpy_deg: [-30.0, -45.0, 45.0]}
  index: {segments: [0.374, 0.265, 0.143, 0.097], base: [-0.22, 0.0]}
  middle: {segments: [0.373, 0.277, 0.170, 0.108], base: [-0.05, 0.0]}
  ring: {segments: [0.3378, 0.3041, 0.165, 0.107], base: [0.12, 0.0]}
  small: {segments: [0.295, 0.206, 0.117, 0.093], base: [0.28, 0.0]}
