"""The bars a designed hand is held to at its keyframes, in one place: the synthesis stage
judges its design by them and the run report shows its figures against them. Tracking and
controllability bars are the synthesis config's (``track_tol``, ``ratio_tol``)."""

#: no finger body penetrates the object, the palm, the table or another finger by more than
#: this at a keyframe
KEYFRAME_PENETRATION_TOL = 1e-3  # m
#: keyframe joint positions within their ranges up to this
KEYFRAME_LIMIT_TOL = 0.01  # rad
