# Full budgets: what a researcher runs.
name: full
motion:
  # multiplies the task's time step (coarser plans are cheaper for every later stage)
  dt_scale: 1.0
contacts:
  # automatic contacts: surface samples, seeded starts, coordinate-ascent rounds per start,
  # samples tried per contact and round
  samples: 600
  starts: 12
  rounds: 8
  candidates: 48
floating:
  # multiplies the iterations of every continuation step
  iteration_scale: 1.0
synthesis:
  # keyframes at least (contact changes are always keyframes)
  keyframes: 12
  iteration_scale: 1.0
shared_design:
  # the one design over several tasks (python -m pipeline multitask=...): keyframes per task
  # (all: every frame). Synthesis checks collisions at its keyframes only, and a hand shared
  # by several tasks is cramped enough that, between sparse keyframes, it passes one finger
  # through another (a detour at a single keyframe) in a way the whole-hand plan cannot undo
  keyframes: all
  iteration_scale: 1.0
whole_hand:
  iteration_scale: 1.0
grasp_quality:
  # analyse every stride-th frame (and the last); the exact-cone and L-infinity epsilons on
  # every exact_every-th analysed frame (and the last)
  stride: 1
  exact_every: 1
simulate:
  # the record keeps every record_every-th simulation step (1 ms)
  # perturbed runs beside the nominal one (the first draws of the robustness group's
  # held-out set); their success rate is reported, not judged
  perturbed: 16
  # frames of the rendered run (run.webp)
  animation_frames: 40
  record_every: 5
refine:
  # the training draws each candidate runs on (apart from the robustness set it is judged on),
  # candidates per generation, generations
  samples: 12
  popsize: 6
  generations: 3
# sizes refused before anything runs (a plan's frames; variables of one trajectory solve)
limits:
  max_frames: 5000
  max_variables: 1000000
