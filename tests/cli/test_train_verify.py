"""`grasp-rl train` verifies the grasps it found: the summary and the final line say how many
hold, and a Ctrl-C in the verification keeps what was verified, which `--resume` does not
verify again."""

from __future__ import annotations

import dataclasses
import json
import re
import signal
import subprocess
import sys
import threading
import time

from grasp_rl.graspset import load_h5, save_h5
from grasp_rl.verify.run_verify import needs_verifying

TRAIN = [
    "--object",
    "cylinder",
    "--budget",
    "20",
    "--no-rerun",
    "--robust-samples",
    "2",
    "--verify-workers",
    "1",
]
SENTINEL = 0.123
"""A p_force_closure no re-verification can give with 2 samples (it is 0, 0.5 or 1)."""


def test_ctrl_c_in_the_verification_resumes_without_verifying_again(tmp_path):
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "grasp_rl.cli", "train", *TRAIN, "--out", str(run_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    progress: list[str] = []
    reader = threading.Thread(target=lambda: progress.extend(iter(lambda: proc.stderr.read(1), "")))
    reader.start()
    deadline = time.monotonic() + 240
    while not re.search(r"verify:[^\r\n]*?\b[1-9]\d*/\d+\b", "".join(progress)):
        assert proc.poll() is None and time.monotonic() < deadline, "".join(progress)
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    out = proc.stdout.read()
    assert proc.wait(timeout=120) == 130, "".join(progress)
    reader.join()
    assert "verification interrupted, saved" in out and "--resume" in out, out

    partial = load_h5(run_dir / "grasps.h5")
    done = [i for i, g in enumerate(partial) if not needs_verifying(g)]
    n = len(partial)
    assert 1 <= len(done) < n, (done, n)
    # Mark a verified grasp: a second verification of it would overwrite the mark.
    grasps = list(partial)
    grasps[done[0]] = dataclasses.replace(grasps[done[0]], p_force_closure=SENTINEL)
    save_h5(partial.with_grasps(grasps), run_dir / "grasps.h5")

    resumed = subprocess.run(
        [
            sys.executable,
            "-m",
            "grasp_rl.cli",
            "train",
            "--resume",
            str(run_dir),
            "-q",
            "--verify-workers",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    final = load_h5(run_dir / "grasps.h5")
    assert not any(needs_verifying(g) for g in final)
    assert final[done[0]].p_force_closure == SENTINEL
    for i in done[1:]:
        assert final[i].hold.tolist() == partial[i].hold.tolist()
        assert final[i].robust_epsilon == partial[i].robust_epsilon
    held = sum(g.object_in_gripper == 1.0 for g in final)
    last = resumed.stdout.strip().splitlines()[-1]
    assert last.startswith(f"verified: {held} of {n} grasps hold in all six directions"), last
    assert f"{n - len(done)} verified now" in last, last
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["verified_grasps"] == n and summary["held_grasps"] == held
    assert sum(summary["held_per_direction"].values()) == sum(int(g.hold.sum()) for g in final)
    assert summary["held_all_six"]["grasps"] == held

    # Nothing left: a further resume verifies nothing and says the run is finished.
    again = subprocess.run(
        [
            sys.executable,
            "-m",
            "grasp_rl.cli",
            "train",
            "--resume",
            str(run_dir),
            "-q",
            "--verify-workers",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert again.returncode == 0 and "is finished" in again.stderr, again.stderr
