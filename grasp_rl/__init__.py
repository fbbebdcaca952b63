"""grasp_rl: learn grasps for a Barrett-like hand by reinforcement learning in MuJoCo.

Importing the package registers the search environment as ``grasp_rl/GraspSearch-v0`` with
Gymnasium (as Gymnasium's own plug-in packages do), by name only: MuJoCo, the models and
Rerun load when an env is made, not on import.
"""

__version__ = "0.1.0"

ENV_ID = "grasp_rl/GraspSearch-v0"


def _register_env() -> None:
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="grasp_rl.env.search_env:make_env")


_register_env()
