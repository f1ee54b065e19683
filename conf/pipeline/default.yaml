# The DAG. Each stage: the callable that runs it (inside the `stages` package), the stages it
# needs, and exactly the config nodes it reads (these and the upstream keys make its cache key).
stages:
  motion:
    _target_: stages.motion.run
    needs: []
    reads: [task, object, profile.motion]
    summary: [frames, duration, path_length, rotation_deg]
  floating:
    _target_: stages.floating.run
    needs: [motion]
    reads: [task, object, stage.floating, profile.floating, seed]
    summary: [iterations, ne_force_max, friction_ratio_max, final_position_error, final_orientation_error_deg]
validators:
  - stages.tasks.validate.check_task
  - stages.hands.validate.check_hand
