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


@contextlib.contextmanager
def sigint_blocked() -> Iterator[None]:
    """SIGINT blocked while worker processes start. They inherit the mask, so a Ctrl-C (sent
    to the whole process group) cannot kill one during its imports; here it waits and is
    handled once unblocked. Starting a spawned worker blocks until the worker has read its
    arguments, so this lasts as long as the workers take to start."""
    if not hasattr(signal, "pthread_sigmask"):  # not POSIX
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def ignore_sigint() -> None:
    """In a worker process: leave Ctrl-C (sent to the whole process group) to the parent,
    which stops handing out work and keeps what is done."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
