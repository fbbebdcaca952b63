"""One batch at a time per dataset: ``OUT/batch.lock``.

Two `grasp-rl batch` commands on one dataset would run the same tasks twice and rewrite each
other's index. The command holds an exclusive lock on ``OUT/batch.lock`` (`fcntl.flock`) for
as long as it runs; the operating system releases it when the process ends in any way (even
killed), so a lock is never left stale. The file keeps the holder's pid and host, for the
message that refuses a second command.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import socket
from collections.abc import Iterator
from pathlib import Path

from grasp_rl.batch.errors import BatchError

LOCK = "batch.lock"


@contextlib.contextmanager
def dataset_lock(root: str | os.PathLike[str]) -> Iterator[Path]:
    """Hold the lock of the dataset folder `root` (created if missing) while the block runs;
    BatchError (one line, naming the holder) when another process holds it."""
    root = Path(root)
    path = root / LOCK
    try:
        root.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise BatchError(f"cannot create the dataset folder {root}: {exc.strerror}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            raise BatchError(
                f"{root} is being written by another grasp-rl batch ({holder}); wait for it to "
                "end (or stop it), or use another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        yield path
    finally:
        os.close(fd)  # releases the lock
