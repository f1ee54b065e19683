# Entry config of `python -m pipeline`. Groups mirror the code's roles:
#   task/     the catalogue (one in-hand manipulation task per file; selects its object)
#   object/   shapes, sizes and densities
#   hand/     designed (synthesised) or a reference hand
#   stage/    per-stage weights and solver settings
#   profile/  budgets: full (default) or ci (small, for the regression)
#   pipeline/ the DAG: stages, their callables, inputs and the config nodes they read
#   robustness/ perturbation sets (pipeline=robust)
#   grasp/    the grasp taxonomy (pipeline=grasp)
defaults:
  - config_schema
  - object: sphere
  - hand: designed
  - grasp: null
  - stage: default
  - profile: full
  - pipeline: default
  - robustness: default
  - task: vertical_flip
  - override hydra/job_logging: stdout
  # the sweep report at the end of every multirun (pipeline/report)
  - override hydra/callbacks: report
  - _self_

paths:
  outputs: outputs

# where the robustness and refine stages run their simulations when the run is not a Dask
# job already (a sweep's job uses its sweep's cluster): an existing scheduler's address, or
# null for a local cluster of `workers` processes. Results do not depend on it.
dask:
  address: null
  workers: 2

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
  sweep:
    dir: ${paths.outputs}/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
