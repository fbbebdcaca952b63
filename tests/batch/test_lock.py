"""One `grasp-rl batch` per dataset: a second one is refused while the first runs, with the
holder named, the dataset untouched; the lock goes with its process, however it ends."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from grasp_rl.batch import LOCK, BatchError, dataset_lock
from grasp_rl.cli import main

HOLD = """
import sys, time
from grasp_rl.batch import dataset_lock
with dataset_lock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(120)
"""


def test_the_lock_is_exclusive_and_released_after_use(tmp_path):
    out = tmp_path / "dataset"
    with dataset_lock(out) as path:
        assert path == out / LOCK and path.is_file()
        with pytest.raises(BatchError, match="being written by another grasp-rl batch \\(pid"):
            with dataset_lock(out):
                pass
    with dataset_lock(out):  # free again
        pass


def test_a_second_batch_is_refused_while_another_process_holds_the_dataset(tmp_path, capsys):
    pytest.importorskip("ray")  # the command asks for Ray before anything else
    out = tmp_path / "dataset"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        before = sorted(p.name for p in out.iterdir())
        with pytest.raises(SystemExit) as exit_:
            main(["batch", "cylinder", "--out", str(out), "--budget", "2", "-q"])
        lines = capsys.readouterr().err.strip().splitlines()
        assert exit_.value.code == 2 and len(lines) == 1
        assert lines[0].startswith("grasp-rl: error: ")
        assert f"(pid {holder.pid} on " in lines[0] and "another --out" in lines[0]
        assert sorted(p.name for p in out.iterdir()) == before == [LOCK]  # nothing written
        holder.send_signal(signal.SIGKILL)  # dies without cleaning up...
        holder.wait(timeout=10)
        deadline = time.monotonic() + 5
        while True:  # ...and the system releases its lock
            try:
                with dataset_lock(out):
                    break
            except BatchError:
                assert time.monotonic() < deadline
                time.sleep(0.05)
    finally:
        holder.kill()
        holder.wait(timeout=10)
