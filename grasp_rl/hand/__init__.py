"""The Barrett-like hand: its constants (names, limits, sources) and its TorqueSwitch closing.

`from grasp_rl import hand` then `hand.PALM_BODY`, `hand.get_spec()`, `hand.TorqueSwitch`.
"""

from grasp_rl.hand.constants import *  # noqa: F403
from grasp_rl.hand.constants import __all__ as _constants
from grasp_rl.hand.torqueswitch import TorqueSwitch, TorqueSwitchSettings

__all__ = [*_constants, "TorqueSwitch", "TorqueSwitchSettings"]
