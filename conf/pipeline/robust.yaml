# The default DAG and, after it, the plan's robustness over a perturbation set (the
# `robustness` config group) and a CMA-ES refinement of the controller's settings that
# raises it: motion -> ... -> whole_hand -> simulate, robustness -> refine.
defaults:
  - default
  - _self_

stages:
  robustness:
    _target_: stages.robustness.run
    needs: [whole_hand]
    reads: [task, object, stage.simulate, robustness]
    summary: [success_rate, position_error_p90, orientation_error_p90_deg, failures]
  refine:
    _target_: stages.refine.run
    needs: [motion, contacts, whole_hand, robustness]
    reads: [task, object, hand, stage.simulate, stage.refine, robustness, profile.refine,
            stage.floating, stage.whole_hand]
    summary: [success_before, success_after, cost_nominal, cost_best, evaluations,
              hand_changed]
