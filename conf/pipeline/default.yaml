# The DAG. Each stage: the callable that runs it (inside the `stages` package), the stages it
# needs, and exactly the config nodes it reads (these and the upstream keys make its cache key).
stages:
  motion:
    _target_: stages.motion.run
    needs: []
    reads: [task, object, profile.motion]
    summary: [frames, duration, path_length, rotation_deg]
validators:
  - stages.tasks.validate.check_task
