"""Where the shipped assets and scenes are, resolved from the package, never from the CWD."""

from __future__ import annotations

import os
from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent.parent  # grasp_rl/


def _data_root() -> Path:
    # A wheel carries assets/ and scenes/ under grasp_rl/_data; a source checkout (editable
    # install) has them at the repository's top level, next to the package.
    bundled = _PACKAGE_DIR / "_data"
    if (bundled / "assets").is_dir():
        return bundled
    return _PACKAGE_DIR.parent


ASSETS_DIR = _data_root() / "assets"
SCENES_DIR = _data_root() / "scenes"
HAND_DIR = ASSETS_DIR / "barrett_hand"
HAND_XML = HAND_DIR / "barrett_hand.xml"
OBJECTS_DIR = ASSETS_DIR / "objects"
TABLETOP_XML = SCENES_DIR / "tabletop.xml"


def cache_dir() -> Path:
    """Folder for derived data (convex decompositions); `GRASP_RL_CACHE` overrides it."""
    env = os.environ.get("GRASP_RL_CACHE")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "grasp_rl"
