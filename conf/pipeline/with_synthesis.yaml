# The default DAG plus mechanism synthesis (select with pipeline=with_synthesis). Synthesis
# joins the default DAG once every catalogue task yields a valid design under profile=ci.
defaults:
  - default
  - _self_

stages:
  synthesis:
    _target_: stages.synthesis.run
    needs: [floating]
    reads: [task, object, stage.synthesis, profile.synthesis, seed]
    summary: [joints_total, tracking_max, penetration_max, controllability_max]
