"""Exceptions of the agents package.

`NoActionAvailable` is not a user error: it is a condition of the learning problem (every
action of a state was removed by the cutoff or is masked by the environment) that the
caller handles, usually by ending the episode.
"""

from __future__ import annotations

from collections.abc import Hashable


class NoActionAvailable(LookupError):
    """No action can be chosen in `state`: all are masked or removed."""

    def __init__(self, state: Hashable) -> None:
        super().__init__(f"no action is available in state {state!r}")
        self.state = state
