"""Physics simulation in MuJoCo: the scene of a hand, its object and the table (:mod:`.scene`),
the controllers that drive the hand (:mod:`.controllers`) and the closed loop that runs them
(:mod:`.loop`)."""
