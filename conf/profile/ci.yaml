# Small budgets for the regression over the whole catalogue (CI); physics bounds still hold.
name: ci
motion:
  dt_scale: 2.0
contacts:
  # automatic contacts: surface samples, seeded starts, coordinate-ascent rounds per start,
  # samples tried per contact and round
  samples: 300
  starts: 4
  rounds: 4
  candidates: 24
floating:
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
  exact_every: 4
simulate:
  # the record keeps every record_every-th simulation step (1 ms)
  # perturbed runs beside the nominal one (the first draws of the robustness group's
  # held-out set); their success rate is reported, not judged
  perturbed: 8
  record_every: 10
  # frames of the rendered run (MuJoCo's software renderer takes about 0.1 s a frame here)
  animation_frames: 12
refine:
  samples: 2
  popsize: 4
  generations: 1
# sizes refused before anything runs (a plan's frames; variables of one trajectory solve)
limits:
  max_frames: 5000
  max_variables: 1000000
