# Small budgets for the regression over the whole catalogue (CI); physics bounds still hold.
name: ci
motion:
  dt_scale: 2.0
floating:
  iteration_scale: 1.0
synthesis:
  # keyframes at least (contact changes are always keyframes)
  keyframes: 6
  iteration_scale: 1.0
whole_hand:
  iteration_scale: 1.0
