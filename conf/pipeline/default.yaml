# The DAG. Each stage: the callable that runs it (inside the `stages` package), the stages it
# needs, and exactly the config nodes it reads (these and the upstream keys make its cache key).
# The hand group chooses the hand's provider: mechanism synthesis for the designed hand, a
# reference hand otherwise (`enabled` leaves the other out of the graph).
stages:
  motion:
    _target_: stages.motion.run
    needs: []
    reads: [task, object, profile.motion]
    summary: [frames, duration, path_length, rotation_deg]
  contacts:
    _target_: stages.contacts.run
    needs: [motion]
    reads: [task, object, stage.contacts, profile.contacts, seed]
    summary: [source, epsilon, n_contacts, separation_min, approach_angle_max_deg]
  floating:
    _target_: stages.floating.run
    needs: [motion, contacts]
    reads: [task, object, stage.floating, profile.floating, seed]
    summary: [iterations, ne_force_max, friction_ratio_max, final_position_error, final_orientation_error_deg]
  synthesis:
    _target_: stages.synthesis.run
    enabled: ${eq:${hand.kind},designed}
    # contacts: the palm placement it chose (task.base: auto)
    needs: [floating, contacts]
    reads: [task, object, stage.synthesis, profile.synthesis, seed]
    summary: [joints_total, tracking_max, penetration_max, controllability_max]
  reference_hand:
    _target_: stages.reference_hand.run
    enabled: ${eq:${hand.kind},reference}
    needs: [floating]
    reads: [task, object, hand, seed]
    summary: [fingers, joints_total, reach_miss_max]
  shared_hand:
    _target_: stages.shared_hand.run
    enabled: ${eq:${hand.kind},shared}
    needs: [floating]
    reads: [task, hand]
    summary: [fingers, joints_total, tasks]
  whole_hand:
    _target_: stages.whole_hand.run
    needs: [motion, contacts, floating, "${hand.stage}"]
    reads: [task, object, hand, stage.floating, stage.whole_hand, profile.whole_hand, seed]
    summary: [iterations, tip_contact_distance_max, penetration_max, torque_ratio_max, ne_force_max]
  grasp_quality:
    _target_: stages.grasp_quality.run
    needs: [whole_hand]
    reads: [task.name, object, stage.grasp_quality, profile.grasp_quality]
    summary: [epsilon_min, frames_without_force_closure, worst_margin, peak_torque_ratio]
  simulate:
    _target_: stages.simulate.run
    needs: [whole_hand]
    reads: [task, object, stage.simulate, profile.simulate, robustness]
    summary: [success, success_rate, position_error_max, orientation_error_max_deg,
              torque_ratio_max]
# what a sweep optimises unless `objective=<stage>.<metric>` says otherwise: the hand's joint
# count (its provider's metric; fewer joints, a simpler hand; minimise, Optuna's default
# direction). Runs that stop before the hand stage have no default objective.
objective: ${hand.stage}.joints_total
# the bars each stage's checks hold its figures to, shown in the run report
bars: stages.checks.bars
# what the run report shows first: the verdicts, the hand, key figures, the rendered run
summary: stages.summary.run_summary
# what `python -m pipeline.compare` shows of each hand's run of a task
comparison: stages.lib.hands.comparison.figures
# the one hand `python -m pipeline multitask=[...]` designs for several tasks
shared_design: stages.lib.mechanism.shared.build
validators:
  - stages.lib.tasks.validate.check_task
  - stages.lib.tasks.validate.check_inertia
  - stages.lib.hands.validate.check_hand
  - stages.params.check_params
  - stages.lib.tasks.validate.check_size
