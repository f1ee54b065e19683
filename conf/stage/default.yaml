# Per-stage weights and solver settings, one node per stage.
motion: {}
floating:
  # term weights (000 "Step 1" terms); 0 switches a term off
  weights:
    task: 1.0e+5
    ceTracking: 1.0e+4
    linMomentum: 1.0
    angMomentum: 1.0e+3
    forceReg: 1.0e-3
    # strong enough that a contact the optimiser scales down (small c, large f) still keeps
    # its force in the cone: the exact force programme after it has to find a balance there
    frictionCone: 1.0
    ci_object: 1.0e+6
    ci_environment: 1.0e+6
    floatingContactAccel: 1.0e-7
    accelerationRegularization: 1.0e-5
    angularAccelerationRegularization: 1.0e-3
    # an active hand contact's speed over the object (per 10 mm/s), and a table contact
    # that sticks or slides with kinetic friction opposing the slide
    contactVelocity: 1.0
    tableCoulomb: 1.0e+1
    # every finger stays on the object it holds (1 - c per hand contact and frame): a plan
    # without gravity otherwise lets fingers go wherever the object can coast, on a pinch
    # of a hundredth of a newton or one finger alone, which no disturbance leaves on plan
    keepContact: 1.0
  # continuation: task terms first, physics (linMomentum, angMomentum, frictionCone) raised
  schedule:
    - {physics: 0.01, iterations: 30, noise: 0.0}
    - {physics: 0.1, iterations: 30, noise: 1.0e-3}
    - {physics: 1.0, iterations: 60, noise: 1.0e-3}
  # a plan that falls short (a frame that cannot be balanced, contacts that race over the
  # surface) is solved again from the initial guess, in this order, until one holds; the
  # plan kept names its recovery (metrics.json `recovery`, "none" for the first attempt)
  recoveries:
    # the physics raised in five steps rather than three: contacts follow the motion
    # gradually instead of jumping where the full momentum balance first pulls them
    - name: gentle_continuation
      schedule:
        - {physics: 0.01, iterations: 30, noise: 0.0}
        - {physics: 0.03, iterations: 30, noise: 1.0e-3}
        - {physics: 0.1, iterations: 30, noise: 1.0e-3}
        - {physics: 0.3, iterations: 30, noise: 1.0e-3}
        - {physics: 1.0, iterations: 60, noise: 1.0e-3}
    # contacts held ten times harder to a walking pace over the surface, then a hundred times:
    # nearly fixed on the object, the fingertips carry it round with forces solved exactly
    - name: slow_contacts
      weight_factors: {contactVelocity: 10.0}
    - name: held_contacts
      weight_factors: {contactVelocity: 100.0}
    # another noise stream between the continuation steps, three times longer at full physics
    - name: reseeded_longer
      seed_offset: 1
      schedule:
        - {physics: 0.01, iterations: 30, noise: 0.0}
        - {physics: 0.1, iterations: 30, noise: 1.0e-2}
        - {physics: 1.0, iterations: 180, noise: 1.0e-2}
  # friction-cone sharpening alpha, c regulariser in square roots, |f_t| smoothing; alpha and
  # eps_f are per unit of the task's force scale (the weight, or the peak inertial load)
  alpha: 20.0
  eta: 1.0e-3
  eps_f: 1.0e-3
  # task residual: metres per radian of orientation error
  rot_scale: 0.05
  # inward force the initial static balance starts from, per unit of the force scale
  squeeze: 0.5
  # post-processing: a contact with c above this may be kept active to balance a frame
  c_keep: 0.005
  # the object follows the commanded path: its pose is held at every goal frame (every frame
  # of a segment unless the segment says track: false), so the plan finds contacts and
  # forces that realise the task's motion rather than a motion of its own
  hold_path: true
  solver:
    ftol: 1.0e-10
    gtol: 1.0e-12
    # safeguards in scaled variables: largest step, and the damping floor
    max_step: 0.5
    curvature_floor: 1.0e-4
synthesis:
  # term weights (000 "Synthesis Objective Terms"); 0 switches a term off
  weights:
    eeTarget: 1.0e+5
    fingerContactDistSurface: 1.0e+5
    collision: 1.0e+6
    fingerLengthRegularization: 1.0e-2
    fingerMinLengthCost: 1.0e+2
    # strong enough to hold the keyframe poses inside the joint ranges against the rate and
    # fingertip terms
    jointLimits: 1.0e+4
    fingerAcceleration: 1.0e-6
    fingerPositions: 1.0e+3
    axisNorm: 1.0
    jacNull: 1.0e+1
    torque: 1.0e-3
    # the joints move from keyframe to keyframe within their speed limit; contacts on the
    # front hemisphere of the tip
    jointVelocityLimits: 1.0e+2
    fingertipFront: 1.0e+2
  # design loop: joints per finger at the start and at most; multi-start count. Three
  # joints at least: a fingertip rolls along an arbitrary object path only then (Härtl's
  # rolling kinematics: three joint rates from the three no-slip equations)
  start_joints: 3
  max_joints: 5
  starts: 2
  iterations: 60
  # further iterations for the best design when it is still short at the joint cap
  polish_iterations: 120
  # a finger grows a joint while its tracking (m) or controllability ratio exceeds these
  track_tol: 0.002
  ratio_tol: 0.05
  # a design still short of these at the joint cap: "continue" hands it to the whole-hand
  # stage (which re-fits the motion to it and judges the plan on its own bars), "fail" stops
  on_short: continue
  # morphology: shortest segment (m), fingertip and link radii (m), joint range (+-deg),
  # torque limit (N m), density (kg/m^3)
  l_min: 0.01
  tip_radius: 0.008
  link_radius: 0.006
  joint_limit_deg: 150.0
  tau_max: 1.0
  # joint speed (rad/s) and acceleration (rad/s^2) limits of the designed joints: what a
  # small servo-driven finger joint does
  v_max: 6.0
  a_max: 200.0
  density: 1200.0
  # knot of the penalty g (m), damping of the force fit (m)
  eps: 0.0005
  lam: 0.001
  # a design solve stops once its cost falls by less than stall_tol (relative) over
  # stall_window steps: the slow tail of a design the next round grows anyway
  stall_window: 10
  stall_tol: 1.0e-3
whole_hand:
  # term weights (000 "Step 3"): the floating terms, then the hand's; 0 switches a term off.
  # Momentum balance weighs ten times the floating stage's: the hand terms pull against it
  weights:
    task: 1.0e+5
    ceTracking: 1.0e+4
    linMomentum: 10.0
    angMomentum: 1.0e+4
    forceReg: 1.0e-3
    frictionCone: 1.0e-2
    ci_object: 1.0e+6
    ci_environment: 1.0e+6
    floatingContactAccel: 1.0e-7
    accelerationRegularization: 1.0e-5
    angularAccelerationRegularization: 1.0e-3
    contactVelocity: 0.0
    tableCoulomb: 0.0
    # the floating plan it starts from holds every finger on already
    keepContact: 0.0
    ci_finger: 1.0e+6
    fingertipSurface: 1.0e+6
    fingerFrictionCone: 1.0e-2
    jacNull: 1.0e+1
    torque: 1.0e-3
    collision: 1.0e+6
    fingerAcceleration: 1.0e-6
    jointLimits: 1.0e+2
    jointAcceleration: 1.0e-8
    ci_object_slippage: 1.0e-2
    ci_finger_slippage: 1.0e-2
    # the hand's drives: joint speed and acceleration limits; contacts on the tip's front
    # hemisphere; fingertips that roll rather than slide (per 10 mm/s of slip between the
    # material points in contact)
    jointVelocityLimits: 1.0e+4
    jointAccelerationLimits: 1.0e+4
    fingertipFront: 1.0e+4
    noSlip: 1.0
  iterations: 150
  # grip to spare: the fingertips' forces within this fraction of their friction cones
  # where a frame can be balanced so (0.6 holds with 40 % less friction); a fingertip that
  # slides keeps its kinetic friction on the cone's edge
  friction_margin: 0.6
  # and every touching fingertip pressing with at least this (N): a plan without gravity
  # would otherwise press with a hundredth of a newton, and the object float off
  normal_min: 0.3
  # collision samples between consecutive frames (the validity check takes eight)
  substeps: 2
  # knot of the penalty g (m), damping of the force fit (m)
  eps: 0.0005
  lam: 0.001
  solver:
    ftol: 1.0e-10
    gtol: 1.0e-12
    max_step: 2.0
    curvature_floor: 1.0e-4
    # stop once the cost falls by less than stall_tol (relative) over stall_window steps
    stall_window: 10
    stall_tol: 1.0e-3
contacts:
  # where the fingers may first touch (task.contacts: auto chooses them; given ones are
  # measured against the same limits): each contact's outward normal within approach_deg of
  # the direction from the object towards the palm (90: the palm's half-space) and a
  # fingertip of tip_radius on it clear of the table by table_clearance (m), at every frame
  # of the commanded path with the contact carried on the object; contacts more than two tip
  # radii apart and at least edge_margin (m) from an edge of the surface
  approach_deg: 90.0
  tip_radius: ${stage.synthesis.tip_radius}
  table_clearance: 0.002
  edge_margin: ${stage.synthesis.tip_radius}
  # the quality maximised: the grasp-quality stage's exact-cone epsilon (its pyramid edges
  # and tolerance)
  edges: ${stage.grasp_quality.edges}
  exact_tol: ${stage.grasp_quality.exact_tol}
grasp_quality:
  # friction-pyramid edges per contact for the wrench spaces
  edges: 8
  # relative tolerance of the exact-cone epsilon bracket
  exact_tol: 1.0e-3
  # the L-infinity (Minkowski sum) space: epsilon from its support function (fast), or from
  # its exact hull with the volume too (true: seconds per frame for four contacts)
  linf_hull: false
  # grasp forces: exact (second-order cones) or pyramid (002's LP); largest normal force (N)
  cone: exact
  max_normal_force: 10.0
simulate:
  # the hand's drives in the MuJoCo scene: track (joint PD on the whole-hand plan, with the
  # plan's joint torques, the drives' inertia and gravity fed forward) or object_impedance
  # (Wimböck et al.'s object-level impedance on the plan's fingertips)
  controller: track
  # the object held where the plan starts it while the fingers close on it (s): the plan's
  # fingertips may start a fraction of a millimetre off the surface
  settle: 0.3
  scene:
    timestep: 0.001
    # contact settings for manipulation: elliptic cones always; a high impedance ratio for
    # stiff friction; noslip iterations so that a held object does not creep
    impratio: 10.0
    noslip_iterations: 20
    # contact time constant (s) and damping ratio; impedance (MuJoCo's solimp)
    solref: [0.005, 1.0]
    solimp: [0.95, 0.99, 0.001, 0.5, 2.0]
    # per joint: a small geared servo's reflected rotor inertia (kg m^2) and viscous
    # friction (N m s/rad)
    armature: 2.0e-3
    damping: 1.0e-3
  track:
    # soft position gains: kp is the torque limit over this joint error (rad), so that the
    # planned contact forces, fed forward, set the grip rather than position errors
    full_torque_error: 2.0
    # over-damped: a finger driven onto the object by the fed-forward contact force does not
    # bounce off it
    damping_ratio: 3.0
    # an internal squeeze (no net wrench on the object) added to the plan's contact forces
    # so that each lies inside this fraction of its friction cone and presses with at least
    # normal_min (N); null feeds the plan's forces forward as they are. Without it a plan
    # without gravity presses with a hundredth of a newton and the object floats off.
    squeeze: {friction_margin: 0.6, normal_min: 0.3}
    # object-pose feedback, with the object's pose measured every period (s): a corrective
    # wrench from its pose error against the plan, as if the object sat on a spring of
    # natural frequency omega (rad/s) and damping ratio xi, with an integral over
    # integral_time (s), each component within force_max (N) and moment_max (N m); shared
    # over the fingertips that touch it and kept inside friction_margin of their cones.
    # null: the fingers follow the plan whatever the object does
    object_feedback:
      omega: 80.0
      xi: 0.7
      integral_time: 0.3
      force_max: 3.0
      moment_max: 0.1
      friction_margin: 0.8
      period: 0.005
  object_impedance:
    # Wimböck et al.'s object-level impedance, with their Table I gains (the DLR Hand II):
    # object stiffness in the virtual frame, translation (N/m) and rotation (N m/rad), the
    # connecting springs (N/m), and one damping ratio
    K_t: [2000.0, 2000.0, 2000.0]
    K_r: [10.0, 10.0, 10.0]
    K_conn: 150.0
    xi: 0.7
    # each damping capped: translation (N s/m), rotation (N m s/rad), connecting (N s/m)
    damping_max: [300.0, 3.0, 100.0]
    # viscous damping on every coordinate (N m s/rad): a drive's friction, which holds the
    # null space of the shaped coordinates
    joint_damping: 0.01
    # the preload: the smallest balanced squeeze with every fingertip force inside this
    # fraction of the friction cone, each tension within [preload_min, preload_max] (N). The
    # springs pull towards the fingertips' centroid, not along the contact normals, so a
    # narrower cone leaves many grasps without a balanced squeeze
    friction_margin: 0.8
    preload_min: 0.5
    preload_max: 20.0
    # optional: a step on the desired virtual frame {at (s), rotation (rad, virtual frame
    # axes), translation (m, world)}, and a finger lifted off {finger, start, end, distance}
    step: null
    lift: null
refine:
  # what CMA-ES tunes: stage.simulate's settings (paths under it), each searched within
  # [low, high], on a log scale where `log` says so. The hand and plan stay as they are.
  parameters:
    - {path: track.full_torque_error, low: 0.5, high: 4.0, log: true}
    - {path: track.damping_ratio, low: 1.0, high: 6.0}
    - {path: track.squeeze.friction_margin, low: 0.3, high: 0.9}
    - {path: track.squeeze.normal_min, low: 0.1, high: 2.0, log: true}
    - {path: track.object_feedback.omega, low: 20.0, high: 160.0, log: true}
    - {path: track.object_feedback.force_max, low: 1.0, high: 8.0, log: true}
  # the mechanism too (000's "use the synthesised mechanism as seed"): each link length,
  # finger base coordinate and fingertip radius within +- the bound (m), each joint axis
  # within axis_deg (deg) of the design; every candidate hand gets the designed plan
  # re-fitted to it (the whole-hand solve, warm from the plan, at most `iterations`), and a
  # candidate whose re-fitted plan misses a bar fails. null: the controller's settings only
  hand:
    link_length: 0.003
    base_position: 0.003
    axis_deg: 3.0
    tip_radius: 0.001
    iterations: 60
  # CMA-ES's initial step, as a fraction of every parameter's range
  sigma0: 0.25
  # a candidate's cost over its draws: the failure rate plus error_weight times the mean of
  # each run's largest tracking error over the success bar (position or orientation, the
  # larger, capped at 2)
  error_weight: 0.2
  # seeds CMA-ES's sampling (the draws are seeded by the robustness node)
  seed: 0
fabricate:
  # the joints: a steel shaft through both bosses, fixed in the parent's, turning in a
  # bearing seated in the child's (MR63: 3 mm bore, 6 mm outside, 2.5 mm wide)
  shaft_diameter: 0.003
  shaft_density: 7850.0
  bearing: {name: MR63ZZ, outer_diameter: 0.006, width: 0.0025, mass: 0.0003}
  # the gap between the two halves of a joint, for a printed part's tolerance (m)
  clearance: 0.0003
  segments: 48
  # each drive sized for this multiple of the largest torque and speed that the plan, the
  # nominal simulation and its perturbed runs ask of it
  safety_factor: 1.5
  # the servos a drive is chosen from (datasheet stall torque in N m, speed without load
  # in rad/s, mass in kg): the lightest that covers the drive's need
  servos:
    - {name: SG90 micro servo (4.8 V), torque: 0.176, speed: 10.5, mass: 0.009}
    - {name: MG90S metal-gear micro servo (6 V), torque: 0.216, speed: 13.1, mass: 0.0134}
    - {name: Dynamixel XL330-M288-T (5 V), torque: 0.52, speed: 10.8, mass: 0.018}
    - {name: Dynamixel XL430-W250-T (12 V), torque: 1.4, speed: 6.0, mass: 0.0572}
    - {name: Dynamixel XM430-W350-T (12 V), torque: 4.1, speed: 4.8, mass: 0.082}
grasp:
  # the grasps' contacts: skin on the object (a human finger pad on most materials, 0.5-1)
  mu: 0.5
  # the human digits' table turns (abduction, CMC flexion, abduction, PIP, DIP): a finger
  # closes its flexions, its proximal one a third as fast; one that takes no part stands
  # extended, out of the way
  closing: [0.0, 0.3, 0.0, 1.0, 1.0]
  aside_deg: [0.0, -25.0, 0.0, -10.0, -15.0]
  step_deg: 1.0
  max_steps: 600
  touch: 0.0002
  tolerance: 0.0001
  # 0.5 mm: the bar on a wrapped link's depth in the object
  penetration_max: 0.0005
  disturbance: 1.0
  # a fingertip pad: about 0.1-1 MPa in indentation (soft tissue), nearly incompressible
  pad_modulus: 300000.0
  pad_poisson: 0.45
  torque_length: null
