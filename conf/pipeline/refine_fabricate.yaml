# The robust DAG and, after its refinement, the printable parts of the refined hand: the hand
# the refine stage chose in simulation (its mechanism and controller's settings), the plan
# re-fitted to it, its drives sized from runs of that hand with those settings
# (python -m pipeline pipeline=refine_fabricate task=...).
defaults:
  - robust
  - _self_

stages:
  fabricate:
    _target_: stages.fabricate.run
    needs: [whole_hand, refine]
    reads: [task, object, stage.simulate, profile.simulate, robustness, stage.fabricate]
    summary: [parts, mass, mass_ratio, frame_error_max, overlap_outside_joints, drives_covered,
              refined]
