"""The quality bars of a contact plan, floating or whole-hand, in one place (DESIGN 6.1, 6.3
and 11). The stages
judge their plans by them, and the tests' independent checks (tests/physics.py) read them
from here, so a bar cannot differ between what a stage claims and what is tested."""

#: an active contact within this of the object's surface (and a table contact of the table)
SURFACE_TOL = 1e-3  # m
#: an inactive contact carries at most this
INACTIVE_TOL = 1e-3  # N
#: the goal reached at the end
GOAL_POS_TOL = 2e-3  # m
GOAL_ROT_TOL_DEG = 2.0
#: solver tolerance on ||f_t|| <= mu f_n
CONE_SLACK = 1e-6
#: the commanded path at every goal frame
PATH_POS_TOL = 2e-3  # m
PATH_ROT_TOL_DEG = 3.0
#: no step rotates by more than twice the commanded step plus this
STEP_ROT_SLACK_DEG = 1.0
#: exact balance: Newton-Euler to this fraction of the weight (without gravity: of the
#: task's force scale, its peak inertial load), torque at the largest radius
BALANCE_REL = 1e-6
#: an active hand contact moves over the object at most this fast (a fingertip rolling)
CONTACT_SPEED_MAX = 0.040  # m/s
#: no back-and-forth of a contact over the object larger than this
REVERSAL_MAX = 0.5e-3  # m
#: a table contact whose material point moves more than this in a step slides, and its
#: friction is then kinetic: |f_t| >= KINETIC_RATIO_MIN mu f_n, within KINETIC_ANGLE_MAX_DEG
#: of opposing the slide
SLIDE_STEP = 0.5e-3  # m
KINETIC_RATIO_MIN = 0.95
KINETIC_ANGLE_MAX_DEG = 15.0
#: the table's friction power on the object, at most (a passive table only resists)
TABLE_POWER_MAX = 1e-9  # W

# --- whole-hand plans (DESIGN 6.3 and 11) -----------------------------------------------
#: the fingertip point within this of its contact
TIP_TOL = 1e-3  # m
#: no body penetrates another by more than this, at a frame or between frames
PENETRATION_TOL = 1e-3  # m
#: points checked between consecutive frames (q linear, the object's pose interpolated)
SUBFRAME_SAMPLES = 8
#: joint positions within their limits up to this
LIMIT_TOL = 0.01  # rad
#: no joint turns more than this in one frame, whatever its speed limit
JOINT_STEP_MAX_DEG = 30.0
#: an active contact at most this far from the fingertip's axis (its front hemisphere; a
#: fingertip that is a full sphere is usable all round)
TIP_ANGLE_MAX_DEG = 90.0
#: solver tolerance on the fingertip friction ratio
FINGER_CONE_SLACK = 1e-6
#: the rolling fingertip: true sliding per contact over a task below this counts as rolling
ROLLING_SLIDE_MAX = 10e-3  # m
#: of the catalogue on the designed hand under profile=ci, at least this many whole-hand
#: plans valid, and at least this many of them rolling
CATALOGUE_VALID_MIN = 20
CATALOGUE_ROLLING_MIN = 15
