"""Ctrl-C as a request to stop cleanly: the first SIGINT sets a flag, a second one interrupts."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

EXIT_INTERRUPTED = 130
"""Exit code of a command stopped by Ctrl-C (128 + SIGINT), after it saved what it had."""


@dataclass
class Interrupt:
    """Set by the first Ctrl-C; long work checks it at its next safe point."""

    requested: bool = False


@contextlib.contextmanager
def deferred_interrupt(immediate: Callable[[], bool] | None = None) -> Iterator[Interrupt]:
    """Turn the first SIGINT into a flag (so the work can save and stop cleanly); a second
    SIGINT raises KeyboardInterrupt at once, and so does the first while `immediate()` is
    true (nothing to save yet: waiting would only delay the stop). Outside the main thread:
    no signal handling."""
    flag = Interrupt()
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum: int, frame: Any) -> None:
        if flag.requested or (immediate is not None and immediate()):
            signal.signal(signal.SIGINT, previous)
            raise KeyboardInterrupt
        flag.requested = True

    try:
        signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread
        yield flag
        return
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)
