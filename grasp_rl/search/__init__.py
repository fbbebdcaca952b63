"""What every search method shares: the lattice (`grid`), the method's reward and outcome
scoring (`reward`, `evaluation`), the per-cell evaluation cache and grasp collector, and the
non-learning baselines (`brute_force`)."""
