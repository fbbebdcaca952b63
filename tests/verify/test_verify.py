"""`grasp-rl verify` and the physics behind it: lift and six-direction hold on a small trained
run, determinism across worker counts, a grasp known to hold and one known to slip, Ctrl-C
keeping what was verified, and bad input."""

from __future__ import annotations

import math
import re
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh
from conftest import GRASP_RL, assert_one_error_line, grasp_rl

from grasp_rl.graspset import GraspSet, export_grasp_set, load_h5, load_json
from grasp_rl.objects import load_object
from grasp_rl.sim.executor import GraspExecutor, pose_from_rpy
from grasp_rl.sim.hold import FULL_HOLD, hold_test
from grasp_rl.verify.verifier import (
    DIRECTIONS,
    GraspVerifier,
    apply_verifications,
    verification_object,
    verify_grasps,
)

# The side power grasp of tests/sim/test_executor.py: palm 9 cm from the axis, facing it.
POWER_GRASP = pose_from_rpy([-0.09, 0.0, 0.06], [0.0, math.pi / 2, 0.0])


def verdicts(gs: GraspSet) -> list[tuple]:
    return [
        (g.lift_ok, None if g.hold is None else tuple(g.hold.tolist()), g.object_in_gripper)
        for g in gs
    ]


def copy_run(run_dir: Path, dest: Path) -> Path:
    dest.mkdir()
    for name in ("grasps.h5", "grasps.obj"):
        shutil.copy(run_dir / name, dest / name)
    return dest / "grasps.h5"


@pytest.fixture(scope="module")
def verified_once(cylinder_run, tmp_path_factory) -> GraspSet:
    """The run's grasps verified by `grasp-rl verify --workers 1`."""
    path = copy_run(cylinder_run, tmp_path_factory.mktemp("w1") / "run")
    code, out, err = grasp_rl("verify", path, "--workers", 1, "-q")
    assert code == 0, err
    n = len(load_h5(path))
    assert f"done: verified {n} of {n} grasps" in out
    assert f"epsilon and contact count re-simulated exactly for {n} of {n}" in out
    return load_h5(path)


def test_every_grasp_gets_lift_and_hold_results(cylinder_run, verified_once):
    original = load_h5(cylinder_run / "grasps.h5")
    assert len(verified_once) == len(original)
    for before, after in zip(original, verified_once, strict=True):
        assert np.isnan(before.object_in_gripper) and before.hold is None
        assert isinstance(after.lift_ok, bool)
        assert after.hold.shape == (6,) and after.hold.dtype == bool
        assert after.object_in_gripper == float(after.hold.all())
        # Everything else is kept as it was.
        assert np.array_equal(after.transform, before.transform)
        assert (after.epsilon, after.spread, after.state) == (
            before.epsilon,
            before.spread,
            before.state,
        )
        assert np.array_equal(after.contacts.positions, before.contacts.positions)


def test_results_do_not_depend_on_the_number_of_workers(cylinder_run, verified_once, tmp_path):
    path = copy_run(cylinder_run, tmp_path / "run")
    code, out, err = grasp_rl("verify", path, "--workers", 2, "-q")
    assert code == 0, err
    assert "with 2 workers" in out
    assert verdicts(load_h5(path)) == verdicts(verified_once)
    # A second run finds nothing left to do and leaves the file alone.
    data = path.read_bytes()
    code, out, err = grasp_rl("verify", path)
    assert code == 0 and "verified already" in out, out + err
    assert path.read_bytes() == data


def test_a_json_grasp_file_verifies_the_same(cylinder_run, verified_once, tmp_path):
    source = load_h5(cylinder_run / "grasps.h5")
    path = tmp_path / "grasps.json"
    export_grasp_set(source, path, source.mesh_path())
    code, _, err = grasp_rl("verify", path, "--workers", 1, "-q")
    assert code == 0, err
    assert verdicts(load_json(path)) == verdicts(verified_once)


def test_the_power_grasp_holds_and_a_heavy_slippery_cylinder_slides_along_its_axis():
    held = GraspVerifier(load_object("cylinder")).verify(POWER_GRASP, 0.0)
    assert held.lift_ok and held.hold.all() and held.object_in_gripper == 1.0
    assert np.all(held.hold_displacement < 0.005)
    # Ten times less friction and six times the weight: the wrap still holds the cylinder
    # sideways (±x, ±y), but along its axis (±z) only friction holds it, and it slides out.
    slips = GraspVerifier(load_object("cylinder", friction=0.1, mass=2.0)).verify(POWER_GRASP, 0.0)
    assert slips.hold.tolist() == [True, True, True, True, False, False]
    assert np.all(slips.hold_displacement[4:] >= 0.02) and slips.object_in_gripper == 0.0
    assert slips.lift_ok is False


def test_the_hold_test_leaves_the_executor_as_it_was():
    obj = load_object("cylinder")
    executor = GraspExecutor(obj)
    gravity = executor.model.opt.gravity.copy()
    table = executor.index.table_geom
    flags = executor.model.geom_contype[table], executor.model.geom_conaffinity[table]
    result = hold_test(executor, POWER_GRASP, 0.0, 3.0 * DIRECTIONS[:2], FULL_HOLD)  # normalised
    assert result.held.tolist() == [True, True] and result.steps == 1000
    assert np.array_equal(executor.model.opt.gravity, gravity)
    assert (executor.model.geom_contype[table], executor.model.geom_conaffinity[table]) == flags
    after = executor.execute(POWER_GRASP, 0.0, lift=True)
    fresh = GraspExecutor(obj).execute(POWER_GRASP, 0.0, lift=True)
    assert after.contacts == fresh.contacts and after.lift_displacement == fresh.lift_displacement
    # A grasp that touches nothing holds nowhere and is not simulated.
    miss = hold_test(executor, pose_from_rpy([-0.3, 0, 0.06], [0, math.pi / 2, 0]), 0.0, DIRECTIONS)
    assert not miss.held.any() and np.all(np.isnan(miss.displacement)) and miss.steps == 0


def test_stopping_keeps_the_verified_part(cylinder_run, verified_once, tmp_path):
    source = load_h5(cylinder_run / "grasps.h5")
    n = len(source)
    tripled = source.with_grasps(list(source) * 3)
    seen: list[int] = []
    result = verify_grasps(
        tripled,
        verification_object(source),
        workers=2,
        on_result=lambda i, v: seen.append(i),
        should_stop=lambda: len(seen) >= 1,
    )
    assert result.interrupted and 1 <= len(result.results) < 3 * n
    assert sorted(seen) == sorted(result.results)
    partial = apply_verifications(tripled, result.results)
    for i, grasp in enumerate(partial):
        if i in result.results:
            assert verdicts(partial.with_grasps([grasp])) == [verdicts(verified_once)[i % n]]
        else:
            assert np.isnan(grasp.object_in_gripper) and grasp.hold is None
            assert grasp.lift_ok is None


def test_ctrl_c_saves_what_was_verified(cylinder_run, verified_once, tmp_path):
    source = load_h5(cylinder_run / "grasps.h5")
    n = 3 * len(source)
    path = tmp_path / "many.h5"
    export_grasp_set(source.with_grasps(list(source) * 3), path, source.mesh_path())
    proc = subprocess.Popen(
        [*GRASP_RL, "verify", str(path), "--workers", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    progress: list[str] = []
    reader = threading.Thread(target=lambda: progress.extend(iter(lambda: proc.stderr.read(1), "")))
    reader.start()
    deadline = time.monotonic() + 120
    while not re.search(rf"\b[1-9]\d*/{n}\b", "".join(progress)):
        assert proc.poll() is None and time.monotonic() < deadline, "".join(progress)
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    out = proc.stdout.read()
    assert proc.wait(timeout=60) == 130, "".join(progress)
    reader.join()
    assert "interrupted: verified" in out and "stay unverified" in out, out
    partial = load_h5(path)
    done = [i for i, g in enumerate(partial) if g.verified]
    assert 1 <= len(done) < n
    reference = verdicts(verified_once)
    for i in done:
        assert verdicts(partial.with_grasps([partial[i]])) == [reference[i % len(source)]]
    assert all(partial[i].hold is None for i in range(n) if i not in done)


def test_bad_input_fails_in_one_line_and_touches_nothing(cylinder_run, tmp_path):
    obj = load_object("cylinder")
    empty = tmp_path / "empty"
    empty.mkdir()
    export_grasp_set(GraspSet.from_object(obj), empty / "grasps.h5", obj.mesh)
    code, _, err = grasp_rl("verify", empty)
    assert_one_error_line(code, err, 3, "holds no grasps: nothing to verify")

    corrupt = tmp_path / "corrupt.h5"
    corrupt.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))
    code, _, err = grasp_rl("verify", corrupt)
    assert_one_error_line(code, err, 2, "corrupt.h5")

    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["grasps/poses"] = np.zeros((3, 7))
    code, _, err = grasp_rl("verify", foreign)
    assert_one_error_line(code, err, 2, "not a grasp file")

    meshless = tmp_path / "meshless"
    meshless.mkdir()
    shutil.copy(cylinder_run / "grasps.h5", meshless / "grasps.h5")
    before = (meshless / "grasps.h5").read_bytes()
    code, _, err = grasp_rl("verify", meshless)
    assert_one_error_line(code, err, 2, "grasps.obj is missing")
    assert (meshless / "grasps.h5").read_bytes() == before

    moved = copy_run(cylinder_run, tmp_path / "moved")
    mesh = trimesh.load(moved.parent / "grasps.obj", force="mesh", process=False)
    mesh.apply_translation([0.0, 0.0, 0.05])
    mesh.export(moved.parent / "grasps.obj")
    code, _, err = grasp_rl("verify", moved)
    assert_one_error_line(code, err, 2, "not in the object frame")

    code, _, err = grasp_rl("verify", cylinder_run, "--workers", 0)
    assert_one_error_line(code, err, 2, "--workers must be >= 1")
    assert load_h5(cylinder_run / "grasps.h5")[0].hold is None  # the run itself untouched
