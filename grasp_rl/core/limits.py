"""The memory a command may use: one limit, from ``GRASP_RL_MAX_MEMORY_MB`` or the machine.

A run stops, saved, when its process's peak resident memory passes the limit
(`grasp_rl.training.limits`), and the convex decomposition's process may not map more than it
(`grasp_rl.objects.decompose`): so no input grows until the machine gives out.
"""

from __future__ import annotations

import math
import os
import resource
import sys

from grasp_rl.core.errors import ConfigError

DEFAULT_MEMORY_LIMIT_MB = 8192
"""Upper bound of the default limit (a default run on a built-in peaks near 300 MB)."""
MEMORY_LIMIT_ENV = "GRASP_RL_MAX_MEMORY_MB"
"""Environment variable that sets the limit, in MB."""


def memory_limit_mb() -> float:
    """The memory limit, MB: ``GRASP_RL_MAX_MEMORY_MB`` if set, else half the machine's
    memory, at most `DEFAULT_MEMORY_LIMIT_MB`."""
    text = os.environ.get(MEMORY_LIMIT_ENV, "").strip()
    if text:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{MEMORY_LIMIT_ENV} must be a positive number of MB, got {text!r}")
        return value
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**20
    except (ValueError, OSError, AttributeError):
        return float(DEFAULT_MEMORY_LIMIT_MB)
    return min(float(DEFAULT_MEMORY_LIMIT_MB), total / 2)


def peak_rss_mb() -> float:
    """The peak resident memory of this process so far, MB."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024  # bytes there, KiB here
