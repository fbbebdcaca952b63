"""The grasp search environment (Gymnasium), registered as ``grasp_rl/GraspSearch-v0``."""

from grasp_rl.env.search_env import EnvConfig, GraspSearchEnv, make_env, register

register()

__all__ = ["EnvConfig", "GraspSearchEnv", "make_env", "register"]
