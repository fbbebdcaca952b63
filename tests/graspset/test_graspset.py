"""Grasp sets: exact HDF5/JSON round trips, ACRONYM compatibility, bad files, clustering."""

from __future__ import annotations

import json
import math
import os

import h5py
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from grasp_rl.core.errors import GraspRLError
from grasp_rl.core.pose import pose_matrix
from grasp_rl.graspset import (
    JOINT_NAMES,
    Contacts,
    Grasp,
    GraspSet,
    GraspSetError,
    cluster_grasps,
    distinct,
    export_grasp_set,
    load_h5,
    load_json,
    n_distinct,
    save_h5,
    save_json,
)
from grasp_rl.graspset import hdf5 as hdf5_module
from grasp_rl.objects.model import GraspObject

SAVERS = {"h5": (save_h5, load_h5), "json": (save_json, load_json)}


def _same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _same_float(a: float, b: float) -> bool:
    return type(a) is float and type(b) is float and _same_bits(np.float64(a), np.float64(b))


def assert_identical(a: GraspSet, b: GraspSet) -> None:
    for name in ("name", "file", "source", "gripper_type", "metadata"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("scale", "mass", "friction", "torque_scale"):
        assert _same_float(getattr(a, name), getattr(b, name)), name
    assert _same_bits(a.com, b.com)
    assert len(a) == len(b)
    for i, (g, h) in enumerate(zip(a, b, strict=True)):
        assert _same_bits(g.transform, h.transform), i
        assert _same_bits(g.joint_positions, h.joint_positions), i
        for name in ("spread", "epsilon", "volume", "reward", "object_in_gripper"):
            assert _same_float(getattr(g, name), getattr(h, name)), (i, name)
        for name in ("episode", "trial", "state", "lift_ok"):
            assert getattr(g, name) == getattr(h, name), (i, name)
            assert type(getattr(g, name)) is type(getattr(h, name)), (i, name)
        assert (g.hold is None) == (h.hold is None)
        if g.hold is not None:
            assert _same_bits(g.hold, h.hold)
        for name in ("positions", "normals", "forces"):
            assert _same_bits(getattr(g.contacts, name), getattr(h.contacts, name)), (i, name)
        assert g.contacts.links == h.contacts.links


def _random_grasp(rng: np.random.Generator, k: int, **kwargs) -> Grasp:
    transform = pose_matrix(rng.uniform(-0.2, 0.2, 3), rng.uniform(-np.pi, np.pi, 3))
    contacts = Contacts(
        positions=rng.normal(size=(k, 3)),
        normals=rng.normal(size=(k, 3)),
        forces=rng.uniform(0, 5, k),
        links=tuple(rng.choice(["f1_distal", "f2_proximal", "palm", "dédo_3"], k)),
    )
    fields = dict(
        transform=transform,
        spread=float(rng.uniform(0, np.pi)),
        joint_positions=rng.uniform(0, 2.4, 8),
        contacts=contacts,
        epsilon=float(rng.uniform(0, 0.3)),
        volume=float(rng.uniform(0, 1e-3)),
        reward=float(rng.uniform(0, 0.3)),
    )
    fields.update(kwargs)
    return Grasp(**fields)


def _grasp_at(position, rpy=(0.0, 0.0, 0.0), spread=0.5) -> Grasp:
    return Grasp(pose_matrix(position, rpy), spread, np.zeros(8))


def _rich_set(n_contacts=(0, 1, 3, 60)) -> GraspSet:
    rng = np.random.default_rng(7)
    variants = [
        dict(episode=0, trial=0, state=(1, -2, 3, 0), lift_ok=True, object_in_gripper=1.0,
             hold=np.array([1, 1, 0, 1, 1, 1], bool)),
        dict(epsilon=math.nan, volume=-0.0, state=(), lift_ok=False, object_in_gripper=0.0,
             hold=np.zeros(6, bool)),
        dict(episode=12, trial=345, lift_ok=None, object_in_gripper=0.5, spread=math.nan),
        dict(reward=-100.0, epsilon=0.0, joint_positions=np.full(8, math.nan), state=(7,)),
    ]  # fmt: skip
    grasps = [
        _random_grasp(rng, k, **variants[i % len(variants)]) for i, k in enumerate(n_contacts)
    ]
    return GraspSet(
        name="mug",
        file="mug.obj",
        scale=0.001,
        mass=0.3125,
        com=[0.01, -0.0, 0.047],
        friction=0.8,
        torque_scale=0.0712345678901234,
        source="builtin:mug",
        metadata={"method": "td_lambda", "seed": 3, "config": {"beta": 0.95, "ok": True,
                  "stages": [1, 2], "note": "Größe ∅ 7 cm", "none": None}},
        grasps=grasps,
    )  # fmt: skip


@pytest.fixture(params=sorted(SAVERS))
def fmt(request):
    return request.param


# --- data model ---------------------------------------------------------------------------


def test_set_queries_rank_by_epsilon():
    rng = np.random.default_rng(0)
    eps = [0.1, math.nan, 0.3, 0.2, 0.3]
    held = [1.0, 1.0, 0.0, math.nan, 1.0]
    gs = GraspSet(name="x")
    for e, h in zip(eps, held, strict=True):
        gs.add(_random_grasp(rng, 2, epsilon=e, object_in_gripper=h))
    assert len(gs) == 5 and list(gs) == gs.grasps
    order = [gs.grasps.index(g) for g in gs.sorted_by_epsilon()]
    assert order == [2, 4, 3, 0, 1]  # ties keep input order, NaN last
    assert gs.best() is gs[2]
    assert [gs.grasps.index(g) for g in gs.filter(min_epsilon=0.2)] == [2, 4, 3]
    assert [gs.grasps.index(g) for g in gs.filter(verified_only=True)] == [4, 0, 1]
    assert [gs.grasps.index(g) for g in gs.filter(verified_only=True, top=2)] == [4, 0]
    assert len(gs) == 5  # queries return copies
    with pytest.raises(GraspSetError, match="empty"):
        GraspSet(name="none").best()
    with pytest.raises(TypeError):
        gs.add("not a grasp")


def test_grasp_validates_its_fields():
    rng = np.random.default_rng(1)
    sheared = np.eye(4)
    sheared[0, 1] = 0.1
    mirrored = np.diag([1.0, 1.0, -1.0, 1.0])
    for bad in (sheared, mirrored, np.eye(3)):
        with pytest.raises(ValueError):
            _random_grasp(rng, 1, transform=bad)
    for field, value in [("joint_positions", np.zeros(7)), ("epsilon", math.inf),
                         ("episode", -1), ("state", (1.5,)), ("lift_ok", 1),
                         ("object_in_gripper", 2.0), ("hold", np.zeros(5, bool))]:  # fmt: skip
        with pytest.raises(ValueError):
            _random_grasp(rng, 1, **{field: value})
    with pytest.raises(ValueError, match="shape"):
        Contacts(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2), ("a",))
    with pytest.raises(ValueError, match="plain"):
        GraspSet(name="x", metadata={"f": math.nan})
    assert GraspSet(name="x", metadata={"t": (1, np.int64(2))}).metadata == {"t": [1, 2]}


def test_from_object_then_export_stands_alone(tmp_path):
    mesh = trimesh.creation.box(extents=[0.04, 0.06, 0.1])
    mesh.apply_translation([0, 0, 0.05])
    obj = GraspObject(
        name="box", mesh=mesh, convex_parts=(mesh,), mass=0.2, com=np.array([0, 0, 0.05]),
        inertia=np.eye(3) * 1e-4, friction=0.7, source="builtin:box",
    )  # fmt: skip
    gs = GraspSet.from_object(obj, metadata={"seed": 1})
    assert (gs.name, gs.mass, gs.friction, gs.source, gs.scale) == (
        "box",
        0.2,
        0.7,
        "builtin:box",
        1.0,
    )
    assert gs.torque_scale == pytest.approx(np.linalg.norm([0.02, 0.03, 0.05]))
    gs.add(_grasp_at([0.0, -0.08, 0.05], rpy=(-np.pi / 2, 0, 0)))
    written = export_grasp_set(gs, tmp_path / "box.h5", obj.mesh)
    # Move the pair elsewhere: the grasp file finds its mesh by the relative name.
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    for name in ("box.h5", written.file):
        (tmp_path / name).rename(moved / name)
    back = load_h5(moved / "box.h5")
    assert back.mesh_path() == moved / "box.obj"
    assert np.allclose(back.load_mesh().vertices, mesh.vertices, atol=1e-12)
    assert back.metadata == {"seed": 1} and back.best().position[1] == -0.08


# --- round trips ----------------------------------------------------------------------------


@pytest.mark.parametrize("n_contacts", [(), (0,), (60,), (0, 1, 3, 60, 0, 2, 5, 11)])
def test_round_trip_is_exact(tmp_path, fmt, n_contacts):
    save, load = SAVERS[fmt]
    gs = _rich_set(n_contacts)
    path = save(gs, tmp_path / f"g.{fmt}")
    back = load(path)
    assert_identical(gs, back)
    assert back.path == path
    # A second trip through the other format changes nothing either.
    other_save, other_load = SAVERS["json" if fmt == "h5" else "h5"]
    assert_identical(gs, other_load(other_save(back, tmp_path / "again")))


def test_json_writes_null_for_nan(tmp_path):
    path = save_json(_rich_set((1, 1)), tmp_path / "g.json")
    doc = json.loads(path.read_text())
    assert doc["grasps"][1]["epsilon"] is None and doc["grasps"][0]["state"] == [1, -2, 3, 0]
    assert doc["quality_flex_object_in_gripper"] == [1.0, 0.0]


def test_saving_a_non_rigid_transform_raises(tmp_path, fmt):
    save, _ = SAVERS[fmt]
    gs = _rich_set((1, 2))
    gs[1].transform[:3, :3] *= 1.01  # arrays stay writable; save checks again
    with pytest.raises(ValueError, match="grasp 1: transform is not rigid"):
        save(gs, tmp_path / f"g.{fmt}")
    assert list(tmp_path.iterdir()) == []


def test_loading_a_non_rigid_transform_raises(tmp_path):
    path = save_h5(_rich_set((1, 2)), tmp_path / "g.h5")
    with h5py.File(path, "r+") as f:
        f["grasps/transforms"][1, 0, 0] = 1.5
    with pytest.raises(GraspSetError, match="grasp 1: transform is not rigid"):
        load_h5(path)
    path = save_json(_rich_set((1, 2)), tmp_path / "g.json")
    doc = json.loads(path.read_text())
    doc["grasps"][0]["transform"][3][3] = 2.0
    path.write_text(json.dumps(doc))
    with pytest.raises(GraspSetError, match="grasp 0: transform is not rigid"):
        load_json(path)


# --- ACRONYM compatibility ------------------------------------------------------------------


def test_acronym_reader_sees_transforms_and_object(tmp_path):
    gs = _rich_set((2, 0, 4))
    path = save_h5(gs, tmp_path / "g.h5")
    # Read the way ACRONYM's acronym_tools does (load_grasps / load_mesh).
    with h5py.File(path, "r") as data:
        transforms = np.array(data["grasps/transforms"])
        success = np.array(data["grasps/qualities/flex/object_in_gripper"])
        mesh_fname = data["object/file"][()]
        mesh_scale = data["object/scale"][()]
        mass = data["object/mass"][()]
        com = np.array(data["object/com"])
        gripper = data["gripper/type"][()]
    assert transforms.shape == (3, 4, 4) and transforms.dtype == np.float64
    assert np.array_equal(transforms, [g.transform for g in gs])
    assert np.array_equal(success, [1.0, 0.0, 0.5])
    assert mesh_fname.decode() == "mug.obj" and mesh_scale == 0.001 and mass == 0.3125
    assert np.array_equal(com, gs.com) and gripper.decode() == "barrett_bh8_like"
    # The ACRONYM keys of the JSON file, the way load_grasps reads JSON.
    data = json.loads(save_json(gs, tmp_path / "g.json").read_text())
    assert np.array_equal(np.array(data["transforms"]), transforms)
    assert data["object"] == "mug.obj" and data["object_scale"] == 0.001


def test_plain_acronym_file_loads(tmp_path):
    rng = np.random.default_rng(3)
    transforms = np.stack([pose_matrix(rng.normal(size=3), rng.normal(size=3)) for _ in range(5)])
    path = tmp_path / "Mug_10f6_0.00027.h5"
    with h5py.File(path, "w") as f:  # only what an ACRONYM file is sure to hold
        f["object/file"] = np.bytes_(b"meshes/Mug/10f6.obj")  # fixed-length bytes
        f["object/scale"] = 0.00027
        f["object/mass"] = 0.1
        f["gripper/type"] = "franka_panda"
        f["grasps/transforms"] = transforms
        f["grasps/qualities/flex/object_in_gripper"] = np.array([1, 0, 1, 1, 0], np.int64)
    gs = load_h5(path)
    assert len(gs) == 5 and gs.name == "10f6" and gs.file == "meshes/Mug/10f6.obj"
    assert gs.scale == 0.00027 and gs.mass == 0.1 and gs.gripper_type == "franka_panda"
    assert np.isnan(gs.com).all() and math.isnan(gs.friction) and gs.metadata == {}
    assert _same_bits(np.stack([g.transform for g in gs]), transforms)
    assert [g.object_in_gripper for g in gs] == [1.0, 0.0, 1.0, 1.0, 0.0]
    g = gs[0]
    assert math.isnan(g.spread) and np.isnan(g.joint_positions).all() and len(g.contacts) == 0
    assert g.episode is None and g.state is None and g.lift_ok is None and g.hold is None
    assert gs.mesh_path() == tmp_path / "meshes/Mug/10f6.obj"


def test_exported_mesh_sits_beside_the_file(tmp_path, fmt):
    mesh = trimesh.creation.cylinder(radius=0.035, height=0.1, sections=24)
    mesh.apply_translation([0, 0, 0.05])
    out = tmp_path / "out" / f"mug.v2.{fmt}"
    out.parent.mkdir()
    written = export_grasp_set(_rich_set((3,)), out, mesh)
    assert written.file == "mug.v2.obj" and (out.parent / "mug.v2.obj").is_file()
    back = (load_h5 if fmt == "h5" else load_json)(out)
    assert back.file == "mug.v2.obj"
    loaded = trimesh.load(out.parent / back.file, force="mesh", process=False)
    assert np.allclose(loaded.vertices, mesh.vertices, atol=1e-11)
    assert np.array_equal(loaded.faces, mesh.faces)
    assert np.allclose(back.load_mesh().vertices, mesh.vertices * 0.001, atol=1e-13)
    # A mesh file is copied, and the copy is what object/file names.
    stl = tmp_path / "source.STL"
    mesh.export(stl)
    written = export_grasp_set(back, tmp_path / "copy.h5", stl)
    assert written.file == "copy.stl"
    assert (tmp_path / "copy.stl").read_bytes() == stl.read_bytes()
    with pytest.raises(GraspSetError, match="unknown grasp file type"):
        export_grasp_set(back, tmp_path / "g.txt", mesh)
    with pytest.raises(GraspSetError, match="does not exist"):
        export_grasp_set(back, tmp_path / "g.h5", tmp_path / "nope.obj")


# --- bad files ------------------------------------------------------------------------------


def test_bad_files_raise_clear_errors(tmp_path):
    assert issubclass(GraspSetError, GraspRLError)
    with pytest.raises(GraspSetError, match="no such grasp file"):
        load_h5(tmp_path / "missing.h5")
    with pytest.raises(GraspSetError, match="no such grasp file"):
        load_json(tmp_path / "missing.json")
    junk = tmp_path / "junk.h5"
    junk.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(GraspSetError, match="not an HDF5 file"):
        load_h5(junk)
    with pytest.raises(GraspSetError, match="not a JSON file"):
        load_json(junk)
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(save_h5(_rich_set(), tmp_path / "ok.h5").read_bytes()[:3000])
    with pytest.raises(GraspSetError, match="truncated.h5"):
        load_h5(truncated)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["images/rgb"] = np.zeros((2, 4, 4, 3))
    with pytest.raises(GraspSetError, match=r"no dataset 'grasps/transforms'.*images"):
        load_h5(foreign)
    with h5py.File(foreign, "w") as f:
        f["grasps/transforms"] = np.zeros((3, 3, 3))
    with pytest.raises(GraspSetError, match=r"shape \(3, 3, 3\), expected \(N, 4, 4\)"):
        load_h5(foreign)
    path = save_h5(_rich_set((1, 2)), tmp_path / "g.h5")
    with h5py.File(path, "r+") as f:
        del f["grasps/qualities/epsilon"]
        f["grasps/qualities/epsilon"] = np.zeros(3)
    with pytest.raises(GraspSetError, match=r"'grasps/qualities/epsilon' has shape \(3,\)"):
        load_h5(path)
    (tmp_path / "other.json").write_text('{"transforms": []}')
    with pytest.raises(GraspSetError, match="not a grasp set"):
        load_json(tmp_path / "other.json")


def test_inconsistent_files_raise(tmp_path):
    path = save_h5(_rich_set((2, 3)), tmp_path / "g.h5")
    with h5py.File(path, "r+") as f:
        f["grasps/barrett/n_contacts"][0] = 1
    with pytest.raises(GraspSetError, match="n_contacts"):
        load_h5(path)
    path = save_h5(_rich_set((2, 3)), tmp_path / "g.h5")
    with h5py.File(path, "r+") as f:
        f["grasps/barrett/joint_positions"].attrs["joint_names"] = list(JOINT_NAMES[::-1])
    with pytest.raises(GraspSetError, match="order"):
        load_h5(path)
    path = save_json(_rich_set((2, 3)), tmp_path / "g.json")
    doc = json.loads(path.read_text())
    doc["transforms"][0][0][3] += 0.01
    path.write_text(json.dumps(doc))
    with pytest.raises(GraspSetError, match="'transforms' disagrees"):
        load_json(path)


def test_failed_write_leaves_old_file_and_no_temp(tmp_path, fmt, monkeypatch):
    save, load = SAVERS[fmt]
    path = save(_rich_set((1,)), tmp_path / f"g.{fmt}")
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    if fmt == "h5":  # fail between datasets, with the HDF5 file open
        original = hdf5_module.h5py.File.create_dataset
        calls = []

        def create_then_fail(self, name, *args, **kwargs):
            calls.append(name)
            if len(calls) == 9:
                boom()
            return original(self, name, *args, **kwargs)

        monkeypatch.setattr(h5py.Group, "create_dataset", create_then_fail)
    else:
        monkeypatch.setattr(json, "dumps", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        save(_rich_set((4, 5)), path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == [path.name]
    assert len(load(path)) == 1
    # Failing at the very end (the rename) also leaves no temporary file.
    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(RuntimeError):
        save(_rich_set((4, 5)), path)
    monkeypatch.undo()
    assert path.read_bytes() == before and len(list(tmp_path.iterdir())) == 1
    with pytest.raises(GraspSetError, match="does not exist"):
        save(_rich_set((1,)), tmp_path / "no_dir" / f"g.{fmt}")


# --- clustering -----------------------------------------------------------------------------


def test_cluster_analytic_cases():
    a = _grasp_at([0, 0, 0])
    assert list(cluster_grasps([a, _grasp_at([0.005, 0, 0])])) == [0, 0]
    assert list(cluster_grasps([a, _grasp_at([0.02, 0, 0])])) == [0, 1]
    assert list(cluster_grasps([a, _grasp_at([0, 0, 0], rpy=(0, 0, np.pi / 2))])) == [0, 1]
    assert list(cluster_grasps([a, _grasp_at([0, 0, 0], rpy=(0.2, 0, 0))])) == [0, 0]
    assert list(cluster_grasps([a, _grasp_at([0, 0, 0], spread=0.5 + np.radians(12))])) == [0, 1]
    # Single linkage: a-b and b-c are near, a-c (16 mm, 24 degrees) is not; one cluster.
    b = _grasp_at([0.008, 0, 0], rpy=(0, 0, np.radians(12)))
    c = _grasp_at([0.016, 0, 0], rpy=(0, 0, np.radians(24)))
    assert list(cluster_grasps([a, c])) == [0, 1]
    assert list(cluster_grasps([c, a, b])) == [0, 0, 0]
    assert n_distinct([a, c]) == 2 and n_distinct([]) == 0
    assert list(cluster_grasps([a, c], position_tol=0.02, angle_tol=np.radians(25))) == [0, 0]
    with pytest.raises(ValueError):
        cluster_grasps([a], position_tol=-1.0)


def test_cluster_angle_matches_scipy_geodesic():
    rng = np.random.default_rng(5)
    rots = Rotation.random(200, random_state=6)
    angles = (rots[0].inv() * rots).magnitude()
    tol = np.radians(100)
    grasps = [Grasp(pose_matrix([0, 0, 0], r.as_euler("xyz")), 0.0, np.zeros(8)) for r in rots]
    for k in rng.choice(np.arange(1, 200), 40, replace=False):
        expect = 0 if angles[k] <= tol else 1
        assert cluster_grasps([grasps[0], grasps[k]], angle_tol=tol)[1] == expect


def test_cluster_is_invariant_to_order():
    rng = np.random.default_rng(11)
    centres = rng.uniform(-0.3, 0.3, (40, 3))
    grasps = [
        _grasp_at(centres[i % 40] + rng.normal(0, 0.003, 3), rng.normal(0, 0.05, 3))
        for i in range(400)
    ]
    labels = cluster_grasps(grasps)
    assert 30 <= labels.max() + 1 <= 60
    for seed in range(3):
        perm = np.random.default_rng(seed).permutation(len(grasps))
        permuted = cluster_grasps([grasps[i] for i in perm])
        # Same partition: labels agree up to renaming, in both directions.
        pairs = set(zip(labels[perm].tolist(), permuted.tolist(), strict=True))
        assert len(pairs) == labels.max() + 1 == permuted.max() + 1
    gs = GraspSet(name="x", grasps=[g for g in grasps])
    kept = distinct(gs)
    assert len(kept) == labels.max() + 1 and n_distinct(kept) == len(kept)
