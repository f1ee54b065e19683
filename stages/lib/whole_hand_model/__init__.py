"""The whole-hand model of 000 ("Step 3"): the floating plan, the joint trajectories and the
fingertip contact points of a fixed hand as one optimisation, its solver and its checks."""
