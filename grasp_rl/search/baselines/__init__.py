"""The sampling baselines a user would pick instead of the learners, as plain samplers (the
runs that drive them through the one loop are in grasp_rl.training.baselines):

- `uniform`: cells of the lattice uniformly at random, without replacement (`random`);
- `surface`: a point on the object's surface, the palm on its outward normal (`surface`);
- `energy` and `annealing`: GraspIt!'s contact energy and its simulated-annealing planner
  in continuous palm pose and spread (`annealing`).
"""
