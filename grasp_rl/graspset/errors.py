"""The grasp-set error: a grasp file the user gave cannot be read, or cannot be written."""

from __future__ import annotations

from grasp_rl.core.errors import GraspRLError


class GraspSetError(GraspRLError):
    """A grasp file is missing, corrupt, foreign or inconsistent, or cannot be written."""
