"""Objects: built-ins (geometry, frame, stability, mass, parts), user meshes (formats, scale,
mass, rest pose, decomposition and its cache), stable-pose statistics, and bad input."""

from __future__ import annotations

import time

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull, Delaunay
from scipy.spatial.transform import Rotation
from trimesh.transformations import translation_matrix

from grasp_rl.core.errors import ObjectLoadError
from grasp_rl.objects import (
    DEFAULT_DENSITY,
    DecompositionParams,
    builtin_info,
    builtin_names,
    load_object,
    stable_poses,
    support_margin,
    support_polygon,
)
from grasp_rl.objects import decompose as decompose_mod
from grasp_rl.objects.catalog import BUILTINS
from grasp_rl.objects.decompose import cache_key
from grasp_rl.objects.hull import convex_hull

NAMES = ("mug", "phone", "box", "cylinder", "sphere", "bottle")


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GRASP_RL_CACHE", str(tmp_path / "cache"))


@pytest.fixture(scope="module")
def builtins():
    return {name: load_object(name) for name in NAMES}


def _rotation(rotvec) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    return t


def _u_shape() -> trimesh.Trimesh:
    """A U of three 3 cm deep boxes: 8 cm wide, 6 cm tall, 2 cm thick walls and base."""
    base = trimesh.creation.box([0.08, 0.03, 0.02], transform=translation_matrix([0, 0, 0.01]))
    left = trimesh.creation.box([0.02, 0.03, 0.06], transform=translation_matrix([-0.03, 0, 0.03]))
    right = trimesh.creation.box([0.02, 0.03, 0.06], transform=translation_matrix([0.03, 0, 0.03]))
    return trimesh.boolean.union([base, left, right], engine="manifold")


def _fan_centroid(points_xy: np.ndarray) -> np.ndarray:
    """Area centroid of the convex hull of 2-D points by a triangle fan (not the shoelace)."""
    p = points_xy[ConvexHull(points_xy).vertices]
    tri = np.stack([np.repeat(p[:1], len(p) - 2, 0), p[1:-1], p[2:]], axis=1)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    return (area[:, None] * tri.mean(axis=1)).sum(0) / area.sum()


# --- built-ins --------------------------------------------------------------------------


def test_builtin_names_match_the_catalogue():
    assert builtin_names() == NAMES == tuple(s.name for s in BUILTINS)


@pytest.mark.parametrize("name", NAMES)
def test_builtin_is_watertight_and_rests_on_its_bottom_face(builtins, name):
    o = builtins[name]
    assert o.mesh.is_watertight and o.mesh.is_volume
    v = o.mesh.vertices
    assert v[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    low = v[v[:, 2] < 1e-6, :2]
    np.testing.assert_allclose(_fan_centroid(low), [0.0, 0.0], atol=2e-4)
    # Stable: the centre of mass projects inside the support polygon (two ways).
    assert Delaunay(low).find_simplex(o.com[:2]) >= 0
    assert support_margin(support_polygon(v), o.com[:2]) > 1e-3
    # The quasi-static analysis agrees that resting on -z is a stable pose.
    normals = np.array([p.normal for p in stable_poses(v, o.com)])
    assert np.any(normals @ [0.0, 0.0, -1.0] > 1.0 - 1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_builtin_mass_matches_metadata_and_shipped_mesh_matches_the_catalogue(builtins, name):
    o, info = builtins[name], builtin_info(name)
    spec = next(s for s in BUILTINS if s.name == name)
    assert o.mass == pytest.approx(info.mass, rel=1e-12) == spec.mass
    assert o.friction == info.friction == spec.friction
    np.testing.assert_allclose(o.extents, info.extents, atol=1e-6)
    fresh = spec.make()  # the shipped STL is this mesh rounded to float32
    np.testing.assert_allclose(o.mesh.bounds, fresh.bounds, atol=1e-7)
    assert o.mesh.volume == pytest.approx(fresh.volume, rel=1e-5)
    # The centre of mass of a uniform solid lies inside its hull.
    assert np.all(convex_hull(o.mesh.vertices).contains([o.com]))


@pytest.mark.parametrize("name", NAMES)
def test_builtin_convex_parts_are_convex_and_cover_the_mesh(builtins, name):
    o = builtins[name]
    assert len(o.convex_parts) == len(builtin_info(name).parts) >= 1
    for part in o.convex_parts:
        assert part.is_volume
        assert part.volume == pytest.approx(ConvexHull(part.vertices).volume, rel=1e-6)
    if len(o.convex_parts) == 1:
        union = o.convex_parts[0]
    else:
        union = trimesh.boolean.union(list(o.convex_parts), engine="manifold")
    inside = trimesh.boolean.intersection([union, o.mesh], engine="manifold").volume
    assert inside >= 0.97 * o.mesh.volume  # the parts cover the object ...
    assert union.volume <= 1.10 * o.mesh.volume  # ... without filling much outside it


def test_builtin_loads_fast():
    load_object("mug")  # imports and file caches warm
    for name in NAMES:
        t0 = time.perf_counter()
        load_object(name)
        assert time.perf_counter() - t0 < 0.5, name


def test_mug_is_hollow_with_a_handle(builtins):
    o = builtins["mug"]
    body_diameter = o.extents[1]
    assert body_diameter == pytest.approx(0.08, abs=1e-4)
    assert o.extents[0] > body_diameter + 0.02  # the handle sticks out on +x
    assert o.mesh.volume < 0.35 * ConvexHull(o.mesh.vertices).volume
    cavity = [[0.0, 0.0, 0.05], [0.03, 0.0, 0.08], [-0.03, 0.01, 0.02]]
    assert not o.mesh.contains(cavity).any()
    # Fingers can enter the cavity in MuJoCo too: no convex part fills it.
    assert not any(p.contains(cavity).any() for p in o.convex_parts)
    # The wall, the bottom and the handle's tube are solid; the handle's eye is not.
    assert o.mesh.contains([[0.0378, 0.0, 0.05], [0.0, 0.0, 0.003], [0.065, 0.0, 0.05]]).all()
    assert not o.mesh.contains([[0.052, 0.0, 0.05]]).any()
    assert 0.0 < o.com[0] < 0.01  # the handle pulls the centre of mass toward +x


def test_phone_handle_bridges_above_the_table(builtins):
    o = builtins["phone"]
    assert o.extents[0] == pytest.approx(0.20, abs=1e-4)
    assert o.mesh.contains([[0.0, 0.0, 0.04]]).all()  # the handle
    assert not o.mesh.contains([[0.0, 0.0, 0.01], [0.0, 0.0, 0.028]]).any()  # room beneath
    assert o.mesh.contains([[-0.073, 0.0, 0.01], [0.075, 0.0, 0.01]]).all()  # the two cups


def test_cylinder_and_box_match_analytic_mass_properties(builtins):
    cyl, box = builtins["cylinder"], builtins["box"]
    np.testing.assert_allclose(cyl.extents, [0.07, 0.07, 0.12], atol=1e-6)
    np.testing.assert_allclose(cyl.com, [0.0, 0.0, 0.06], atol=1e-7)
    m, r, h = cyl.mass, 0.035, 0.12
    # A 64-gon prism: inertia within 0.5 % of the circular cylinder's.
    np.testing.assert_allclose(
        np.diag(cyl.inertia), [m * (3 * r**2 + h**2) / 12] * 2 + [m * r**2 / 2], rtol=5e-3
    )
    a, b, c = box.extents
    np.testing.assert_allclose(
        box.inertia,
        box.mass / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b]),
        atol=1e-12,
    )


def test_builtin_scale_and_mass_overrides():
    base = load_object("bottle")
    big = load_object("bottle", scale=1.5)
    np.testing.assert_allclose(big.extents, 1.5 * base.extents, rtol=1e-9)
    assert big.mass == pytest.approx(base.mass * 1.5**3)  # same density
    np.testing.assert_allclose(big.com, 1.5 * base.com, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(big.convex_parts[0].bounds, 1.5 * base.convex_parts[0].bounds)
    heavy = load_object("bottle", mass=1.0, friction=0.5)
    assert heavy.mass == 1.0 and heavy.friction == 0.5
    np.testing.assert_allclose(heavy.inertia, base.inertia / base.mass, rtol=1e-9)
    dense = load_object("bottle", density=1000.0)
    assert dense.mass == pytest.approx(1000.0 * base.mesh.volume)


# --- stable poses -----------------------------------------------------------------------


def _rectangle_solid_angle(a: float, b: float, d: float) -> float:
    """Solid angle of a 2a x 2b rectangle seen from distance d above its centre."""
    return 4.0 * np.arcsin(a * b / np.sqrt((a * a + d * d) * (b * b + d * d)))


def test_stable_poses_of_a_box_are_its_faces_with_analytic_probabilities():
    box = trimesh.creation.box([1.0, 2.0, 3.0])
    poses = stable_poses(box.vertices, [0.0, 0.0, 0.0])
    assert len(poses) == 6
    assert sum(p.probability for p in poses) == pytest.approx(1.0, abs=1e-12)
    expected = {  # axis of the facet normal -> probability
        0: _rectangle_solid_angle(1.0, 1.5, 0.5) / (4 * np.pi),
        1: _rectangle_solid_angle(0.5, 1.5, 1.0) / (4 * np.pi),
        2: _rectangle_solid_angle(0.5, 1.0, 1.5) / (4 * np.pi),
    }
    for p in poses:
        axis = int(np.argmax(np.abs(p.normal)))
        assert abs(p.normal[axis]) == pytest.approx(1.0)
        assert p.probability == pytest.approx(expected[axis], rel=1e-9)
    assert abs(poses[0].normal[0]) == pytest.approx(1.0)  # most likely: on the largest face


def test_an_overhanging_facet_topples_onto_its_neighbour():
    # A parallelepiped sheared by 2 along x: its centre of mass is not above the base.
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    v = np.vstack([v, v + [2.0, 0.0, 1.0]])
    com = v.mean(axis=0)
    poses = stable_poses(v, com)
    normals = np.array([p.normal for p in poses])
    assert not np.any(np.abs(normals[:, 2]) > 1.0 - 1e-9)  # neither base nor top is stable
    assert sum(p.probability for p in poses) == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ValueError, match="outside"):
        stable_poses(v, [10.0, 0.0, 0.0])


# --- user meshes ------------------------------------------------------------------------

BOX_SIZE = np.array([0.04, 0.06, 0.10])


def _tilted_box() -> trimesh.Trimesh:
    box = trimesh.creation.box(BOX_SIZE)
    box.apply_transform(_rotation([0.3, -0.5, 0.9]))
    return box.apply_translation([1.0, 2.0, 3.0])


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply", ".glb"])
def test_user_mesh_in_every_format_loads_scaled_and_resting(tmp_path, suffix):
    path = tmp_path / f"block{suffix}"
    _tilted_box().export(path)
    o = load_object(path, scale=2.0)
    # Most probable rest: on the largest face, sides turned onto x and y, long side along x.
    np.testing.assert_allclose(o.extents, 2.0 * BOX_SIZE[[2, 1, 0]], atol=1e-6)
    assert o.mesh.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(o.com, [0.0, 0.0, BOX_SIZE[0]], atol=1e-6)
    assert o.mass == pytest.approx(DEFAULT_DENSITY * 8.0 * BOX_SIZE.prod(), rel=1e-5)
    assert len(o.convex_parts) == 1 and o.name == "block" and o.scale == 2.0
    assert o.source == str(path.resolve())


def test_float32_mesh_in_millimetres_far_from_the_origin(tmp_path):
    # STL rounds coordinates near 5000 mm to ~0.5 mm / 2^10: the box's faces are no longer
    # exactly flat, yet it must still come to rest on its largest face.
    box = trimesh.creation.box(1000.0 * BOX_SIZE).apply_transform(_rotation([0.3, -0.5, 0.9]))
    path = tmp_path / "far_mm.stl"
    box.apply_translation([5000.0, -3000.0, 2000.0]).export(path)
    o = load_object(path, scale=0.001)
    np.testing.assert_allclose(o.extents, BOX_SIZE[[2, 1, 0]], atol=2e-6)
    np.testing.assert_allclose(o.com, [0.0, 0.0, BOX_SIZE[0] / 2], atol=2e-6)
    assert len(support_polygon(o.mesh.vertices)) == 4


def test_user_mesh_mass_or_density(tmp_path):
    path = tmp_path / "block.stl"
    _tilted_box().export(path)
    volume = BOX_SIZE.prod()
    assert load_object(path, mass=0.3).mass == pytest.approx(0.3, rel=1e-12)
    assert load_object(path, density=1200.0).mass == pytest.approx(1200.0 * volume, rel=1e-5)
    o = load_object(path, mass=0.3)
    a, b, c = o.extents
    np.testing.assert_allclose(
        np.diag(o.inertia),
        0.3 / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b]),
        rtol=1e-5,
    )


def test_glb_scene_nodes_are_concatenated(tmp_path):
    a = trimesh.creation.box([0.02, 0.02, 0.02])
    b = trimesh.creation.icosphere(subdivisions=1, radius=0.01).apply_translation([0.05, 0, 0])
    path = tmp_path / "two.glb"
    trimesh.Scene([a, b]).export(path)
    o = load_object(path)
    assert len(o.mesh.faces) == len(a.faces) + len(b.faces)
    assert o.mesh.volume == pytest.approx(a.volume + b.volume, rel=1e-5)


def test_keep_orientation_keeps_a_stable_pose_and_refuses_an_unstable_one(tmp_path):
    upright = tmp_path / "upright.stl"
    trimesh.creation.box(BOX_SIZE).export(upright)
    o = load_object(upright, keep_orientation=True)
    np.testing.assert_allclose(o.extents, BOX_SIZE, atol=1e-7)  # still standing up
    assert o.mesh.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    sheared = tmp_path / "sheared.stl"
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    trimesh.convex.convex_hull(np.vstack([v, v + [2.0, 0.0, 1.0]]) * 0.05).export(sheared)
    with pytest.raises(ObjectLoadError, match="tip over"):
        load_object(sheared, keep_orientation=True)
    # Without it, the same mesh is turned onto a stable face.
    o = load_object(sheared)
    assert support_margin(support_polygon(o.mesh.vertices), o.com[:2]) > 0


def test_a_simple_hole_is_closed(tmp_path):
    box = trimesh.creation.box(BOX_SIZE)
    box.update_faces(np.arange(len(box.faces)) != 0)  # one triangle missing
    path = tmp_path / "holed.ply"
    box.export(path)
    o = load_object(path, density=1000.0)
    assert o.mesh.is_volume and "1 hole(s) closed" in o.description
    assert o.mass == pytest.approx(1000.0 * BOX_SIZE.prod(), rel=1e-6)  # float32 file


def test_an_open_mesh_takes_mass_and_collision_from_its_hull(tmp_path, monkeypatch):
    monkeypatch.setattr(decompose_mod, "_run_coacd", None)  # must not be called
    u = _u_shape()
    # Two triangles missing that touch at one vertex only: no simple hole to close.
    faces = u.faces
    i, j = next(
        (i, j)
        for i in range(len(faces))
        for j in range(i + 1, len(faces))
        if len(set(faces[i]) & set(faces[j])) == 1
    )
    u.update_faces(~np.isin(np.arange(len(faces)), [i, j]))
    path = tmp_path / "open.obj"
    u.export(path)
    o = load_object(path, density=1000.0)
    assert not o.mesh.is_watertight and "convex hull" in o.description
    hull_volume = ConvexHull(o.mesh.vertices).volume
    assert hull_volume > 1.5 * _u_shape().volume  # the U's hull is much fuller than the U
    assert o.mass == pytest.approx(1000.0 * hull_volume, rel=1e-9)
    assert len(o.convex_parts) == 1
    assert o.convex_parts[0].volume == pytest.approx(hull_volume, rel=1e-9)


def test_concave_mesh_is_decomposed_once_then_cached(tmp_path, monkeypatch):
    path = tmp_path / "u.stl"
    _u_shape().apply_transform(_rotation([0.2, 0.4, -0.3])).export(path)
    calls = []
    run = decompose_mod._run_coacd
    monkeypatch.setattr(decompose_mod, "_run_coacd", lambda m, p: calls.append(1) or run(m, p))
    o = load_object(path)
    assert len(calls) == 1
    assert len(o.convex_parts) > 1
    # Lying on its side (its largest face), 8 x 6 cm in the top view.
    np.testing.assert_allclose(o.extents, [0.08, 0.06, 0.03], atol=1e-6)
    for part in o.convex_parts:
        assert part.volume == pytest.approx(ConvexHull(part.vertices).volume, rel=1e-6)
    union = trimesh.boolean.union(list(o.convex_parts), engine="manifold")
    assert union.volume == pytest.approx(o.mesh.volume, rel=0.1)
    cached = list((tmp_path / "cache" / "convex").glob("*.npz"))
    assert len(cached) == 1 and not list(cached[0].parent.glob("*.tmp"))

    def no_coacd(mesh, params):
        raise AssertionError("CoACD ran although the decomposition is cached")

    monkeypatch.setattr(decompose_mod, "_run_coacd", no_coacd)
    again = load_object(path)
    assert len(again.convex_parts) == len(o.convex_parts)
    for p, q in zip(again.convex_parts, o.convex_parts, strict=True):
        np.testing.assert_array_equal(p.vertices, q.vertices)
    # Another scale is another mesh: a new key, so CoACD would have to run.
    with pytest.raises(AssertionError, match="CoACD ran"):
        load_object(path, scale=1.1)


def test_cache_key_follows_the_mesh_and_the_parameters():
    u = _u_shape()
    params = DecompositionParams()
    assert cache_key(u, params) == cache_key(u.copy(), params)
    moved = u.copy()
    moved.vertices[0, 0] += 1e-9
    assert cache_key(moved, params) != cache_key(u, params)
    assert cache_key(u, DecompositionParams(threshold=0.1)) != cache_key(u, params)


def test_convex_mesh_needs_no_decomposition(tmp_path, monkeypatch):
    def no_coacd(mesh, params):
        raise AssertionError("CoACD ran on a convex mesh")

    monkeypatch.setattr(decompose_mod, "_run_coacd", no_coacd)
    path = tmp_path / "ball.obj"
    trimesh.creation.icosphere(subdivisions=2, radius=0.03).export(path)
    o = load_object(path)
    assert len(o.convex_parts) == 1
    assert o.convex_parts[0].volume == pytest.approx(o.mesh.volume, rel=1e-9)


# --- bad input --------------------------------------------------------------------------


def _write(path, text: str):
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: d / "missing.stl", "not found"),
        (lambda d: _write(d / "empty.stl", ""), "empty"),
        (lambda d: _write(d / "notes.obj", "hello, this is not a mesh\n"), "no triangles"),
        (lambda d: _write(d / "junk.ply", "hello"), "cannot read"),
        (lambda d: _write(d / "mesh.txt", "v 0 0 0\n"), "unsupported"),
        (lambda d: d, "folder"),
        (
            lambda d: _write(
                d / "nan.obj",
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 1\nf 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 3 4\n",
            ),
            "NaN",
        ),
        (
            lambda d: _write(
                d / "flat.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n"
            ),
            "flat",
        ),
    ],
)
def test_bad_mesh_files_raise_a_readable_error(tmp_path, make, message):
    path = make(tmp_path)
    with pytest.raises(ObjectLoadError, match=message) as err:
        load_object(path)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"scale": 0.0}, "scale must be a positive"),
        ({"scale": -2.0}, "scale must be a positive"),
        ({"scale": float("nan")}, "scale must be a positive"),
        ({"mass": 0.0}, "mass must be a positive"),
        ({"mass": -1.0}, "mass must be a positive"),
        ({"density": 0.0}, "density must be a positive"),
        ({"density": -5.0}, "density must be a positive"),
        ({"mass": 1.0, "density": 500.0}, "either mass or density"),
        ({"friction": 0.0}, "friction must be a positive"),
    ],
)
def test_bad_arguments_raise(tmp_path, kwargs, message):
    path = tmp_path / "block.stl"
    trimesh.creation.box(BOX_SIZE).export(path)
    for target in ("mug", path):
        with pytest.raises(ObjectLoadError, match=message):
            load_object(target, **kwargs)


def test_unknown_name_lists_the_built_ins():
    with pytest.raises(ObjectLoadError, match="unknown object 'teapot'") as err:
        load_object("teapot")
    assert all(name in str(err.value) for name in NAMES)
