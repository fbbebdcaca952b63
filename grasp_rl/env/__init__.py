"""The grasp search environment (Gymnasium); ``import grasp_rl`` registers it as
``grasp_rl/GraspSearch-v0``."""

from grasp_rl.env.search_env import EnvConfig, GraspSearchEnv, make_env

__all__ = ["EnvConfig", "GraspSearchEnv", "make_env"]
