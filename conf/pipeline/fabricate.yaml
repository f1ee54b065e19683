# The default DAG and, beside it, the printable parts of the hand it designed: one solid per
# link and the palm (STL, millimetres), the assembly at the plan's first frame, a bill of
# materials with each drive sized from the plan and the simulations, and the export checked
# against the hand model (python -m pipeline pipeline=fabricate task=...).
defaults:
  - default
  - _self_

stages:
  fabricate:
    _target_: stages.fabricate.run
    # the drives are sized from the simulation's runs: simulate's, where it has an entry;
    # where its nominal run falls short, the same runs are made here, so that such a hand
    # is exported too
    needs: [whole_hand]
    uses: [simulate]
    reads: [task, object, stage.simulate, profile.simulate, robustness, stage.fabricate]
    summary: [parts, mass, mass_ratio, frame_error_max, overlap_outside_joints, drives_covered]
