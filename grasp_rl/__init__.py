"""grasp_rl: learn grasps for a Barrett-like hand by reinforcement learning in MuJoCo."""

__version__ = "0.1.0"
