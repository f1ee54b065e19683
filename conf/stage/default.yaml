# Per-stage weights and solver settings, one node per stage.
motion: {}
