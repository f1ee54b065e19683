"""The names of the floating-contact terms, without numerical imports: the config check that
runs before any computation (:func:`stages.params.check_params`) reads them, and the tests
hold them equal to the registry of term classes, :data:`stages.lib.floating_model.terms.TERMS`."""

#: every floating-contact term, in the order the costs add them
TERMS = ("task", "ceTracking", "linMomentum", "angMomentum", "forceReg", "frictionCone",
         "ci_object", "ci_environment", "floatingContactAccel", "accelerationRegularization",
         "angularAccelerationRegularization", "contactVelocity", "tableCoulomb",
         "keepContact")

#: the physics terms, whose weight the floating stage's continuation schedule raises
PHYSICS = ("linMomentum", "angMomentum", "frictionCone")
