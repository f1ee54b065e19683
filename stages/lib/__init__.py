"""The shared models the stages are built from (DESIGN 3): geometry, hands, the floating
contact model, the mechanism model, grasp analysis, the optimisation core, MuJoCo physics,
tasks and visualisation. A stage imports from here, never from another stage."""
