"""`grasp-rl export` on a real small run: exact round trips, ACRONYM keys read with plain h5py,
filters, re-simulation of the exported grasps bit for bit, and bad input."""

from __future__ import annotations

import math
import os
import shutil
import subprocess

import h5py
import numpy as np
import trimesh
from conftest import GRASP_RL, assert_one_error_line, grasp_rl

from grasp_rl.graspset import (
    GraspSet,
    export_grasp_set,
    load_h5,
    load_json,
    n_distinct,
)
from grasp_rl.objects import load_object
from grasp_rl.search.evaluation import score_outcome
from grasp_rl.sim.executor import GraspExecutor
from grasp_rl.verify.verifier import verification_object


def same_grasp(a, b) -> bool:
    return (
        np.array_equal(a.transform, b.transform)
        and np.array_equal(a.joint_positions, b.joint_positions, equal_nan=True)
        and a.spread == b.spread
        and a.epsilon == b.epsilon
        and a.volume == b.volume
        and a.reward == b.reward
        and (a.episode, a.trial, a.state, a.lift_ok) == (b.episode, b.trial, b.state, b.lift_ok)
        and np.array_equal(a.contacts.positions, b.contacts.positions)
        and np.array_equal(a.contacts.normals, b.contacts.normals)
        and np.array_equal(a.contacts.forces, b.contacts.forces)
        and a.contacts.links == b.contacts.links
    )


def test_export_round_trips_exactly_through_the_command(cylinder_run, tmp_path):
    out = tmp_path / "cyl.h5"
    # The real console entry point, as a user runs it.
    done = subprocess.run(
        [*GRASP_RL, "export", str(cylinder_run), "--out", str(out)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    source = load_h5(cylinder_run / "grasps.h5")
    exported = load_h5(out)
    ranked = source.sorted_by_epsilon()
    assert len(exported) == len(source)
    assert all(same_grasp(a, b) for a, b in zip(exported, ranked, strict=True))
    eps = [g.epsilon for g in exported]
    assert eps == sorted(eps, reverse=True)  # best first
    assert (exported.name, exported.source, exported.mass) == (
        source.name,
        source.source,
        source.mass,
    )
    assert np.array_equal(exported.com, source.com) and exported.file == "cyl.obj"
    assert (tmp_path / "cyl.obj").read_bytes() == (cylinder_run / "grasps.obj").read_bytes()
    assert done.stdout.splitlines()[0] == (
        f"exported {len(source)} of {len(source)} grasps ({n_distinct(source)} physically "
        f"distinct; best epsilon {max(eps):.4f}) to {out}"
    )


def test_json_export_with_filters_and_default_name(cylinder_run):
    source = load_h5(cylinder_run / "grasps.h5")
    eps = sorted((g.epsilon for g in source), reverse=True)
    threshold = eps[len(eps) // 2]  # about half pass...
    code, out, err = grasp_rl(
        "export", cylinder_run, "--format", "json", "--min-epsilon", threshold, "--top", 2
    )
    assert code == 0, err
    path = cylinder_run / "export" / "cylinder_grasps.json"
    exported = load_json(path)
    expected = [g for g in source.sorted_by_epsilon() if g.epsilon >= threshold][:2]
    assert len(exported) == len(expected) and 1 <= len(expected) <= 2
    assert all(same_grasp(a, b) for a, b in zip(exported, expected, strict=True))
    assert exported.load_mesh().vertices.shape == source.load_mesh().vertices.shape
    # ...and the h5 export beside it shares the same mesh without --force.
    code, out, err = grasp_rl("export", cylinder_run)
    assert code == 0, err
    assert len(load_h5(cylinder_run / "export" / "cylinder_grasps.h5")) == len(source)
    # Near-duplicates: a huge tolerance makes every grasp one.
    code, out, err = grasp_rl(
        "export",
        cylinder_run,
        "--out",
        cylinder_run / "export" / "all.h5",
        "--position-tol",
        1.0,
        "--angle-tol",
        180,
        "--spread-tol",
        180,
    )
    assert code == 0 and "(1 physically distinct;" in out, out + err


def test_plain_h5py_reads_transforms_and_object(cylinder_run, tmp_path):
    out = tmp_path / "plain.h5"
    code, _, err = grasp_rl("export", cylinder_run, "--out", out)
    assert code == 0, err
    with h5py.File(out, "r") as f:  # only ACRONYM's keys
        transforms = f["grasps/transforms"][()]
        mesh_file = f["object/file"][()].decode()
        scale = float(f["object/scale"][()])
        oig = f["grasps/qualities/flex/object_in_gripper"][()]
    n = len(load_h5(cylinder_run / "grasps.h5"))
    assert transforms.shape == (n, 4, 4) and oig.shape == (n,) and np.all(np.isnan(oig))
    rot = transforms[:, :3, :3]
    assert np.allclose(np.einsum("nji,njk->nik", rot, rot), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(rot), 1.0, atol=1e-12)
    assert np.array_equal(transforms[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))
    mesh = trimesh.load(out.parent / mesh_file, force="mesh")
    cylinder = load_object("cylinder").mesh
    assert scale == 1.0
    assert np.allclose(mesh.bounds * scale, cylinder.bounds, atol=1e-9)
    assert math.isclose(mesh.volume, cylinder.volume, rel_tol=1e-9)


def test_exported_grasps_resimulate_their_epsilon_exactly(cylinder_run, tmp_path):
    out = tmp_path / "sim.h5"
    assert grasp_rl("export", cylinder_run, "--out", out)[0] == 0
    exported = load_h5(out)
    obj = verification_object(exported)  # from the file alone: builtin:cylinder, its mesh
    executor = GraspExecutor(obj)  # fresh
    for grasp in exported:
        outcome = executor.execute(grasp.transform, grasp.spread)
        _, info = score_outcome(outcome, obj)
        assert info["epsilon"] == grasp.epsilon
        assert outcome.n_contacts == len(grasp.contacts)
        assert np.array_equal(
            np.array([c.position for c in outcome.contacts]), grasp.contacts.positions
        )


def test_a_run_without_grasps_has_nothing_to_export(tmp_path):
    obj = load_object("cylinder")
    export_grasp_set(GraspSet.from_object(obj), tmp_path / "grasps.h5", obj.mesh)
    code, out, err = grasp_rl("export", tmp_path)
    assert_one_error_line(code, err, 3, "holds no grasps: nothing to export")
    assert not (tmp_path / "export").exists()


def test_nothing_passes_the_filters(cylinder_run):
    code, _, err = grasp_rl(
        "export", cylinder_run, "--out", cylinder_run / "none.h5", "--verified-only"
    )
    assert_one_error_line(code, err, 3, "passes the filters (0 verified")
    assert not (cylinder_run / "none.h5").exists()


def test_bad_files_fail_in_one_line(cylinder_run, tmp_path):
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    data = (cylinder_run / "grasps.h5").read_bytes()
    (corrupt / "grasps.h5").write_bytes(data[: len(data) // 3])
    code, _, err = grasp_rl("export", corrupt)
    assert_one_error_line(code, err, 2, "grasps.h5")

    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["images"] = np.zeros((2, 3))
    code, _, err = grasp_rl("export", foreign, "--out", tmp_path / "x.h5")
    assert_one_error_line(code, err, 2, "not a grasp file")

    meshless = tmp_path / "meshless"
    meshless.mkdir()
    shutil.copy(cylinder_run / "grasps.h5", meshless / "grasps.h5")
    code, _, err = grasp_rl("export", meshless)
    assert_one_error_line(code, err, 2, "missing")
    assert not (meshless / "export").exists()

    code, _, err = grasp_rl("export", tmp_path / "nowhere")
    assert_one_error_line(code, err, 2, "no such run folder or grasp file")
    code, _, err = grasp_rl("export", cylinder_run, "--out", tmp_path / "x.txt")
    assert_one_error_line(code, err, 2, "must end in .h5, .hdf5 or .json")
    assert not list(tmp_path.glob("x.*"))


def test_existing_output_is_kept_without_force(cylinder_run, tmp_path):
    out = tmp_path / "keep.h5"
    out.write_bytes(b"precious")
    before = os.stat(out)
    code, _, err = grasp_rl("export", cylinder_run, "--out", out)
    assert_one_error_line(code, err, 2, "already exists; pass --force")
    assert out.read_bytes() == b"precious" and os.stat(out).st_mtime_ns == before.st_mtime_ns
    assert not (tmp_path / "keep.obj").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.h5"]  # no temporary left

    code, _, err = grasp_rl("export", cylinder_run, "--out", out, "--force", "--top", 1)
    assert code == 0, err
    assert len(load_h5(out)) == 1
