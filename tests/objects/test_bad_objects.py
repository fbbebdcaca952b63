"""Objects a grasp cannot be planned on: sizes refused with the likely unit (and the
override), masses and inertias too small to simulate, unreadable STL files, file limits,
repairs reported, and the convex decomposition's progress notes, failure and Ctrl-C."""

from __future__ import annotations

import logging
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from grasp_rl.core.errors import ObjectLoadError
from grasp_rl.objects import decompose as decompose_mod
from grasp_rl.objects import load_object, mesh_io
from grasp_rl.objects.load import MAX_EXTENT, MIN_EXTENT, check_size
from grasp_rl.objects.mass import MIN_INERTIA, MIN_MASS, check_simulable, mass_properties


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GRASP_RL_CACHE", str(tmp_path / "cache"))


def _box_file(folder: Path, extents, name: str = "box.stl") -> Path:
    path = folder / name
    trimesh.creation.box(extents=extents).export(path)
    return path


# -- sizes -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("raw", "scale", "hint"),
    [
        (80.0, 1.0, "looks like millimetres: use scale = 0.001"),  # an 8 cm part in mm
        (300.0, 1.0, "looks like millimetres: use scale = 0.001"),
        (25.0, 1.0, "looks like centimetres: use scale = 0.01"),  # 2.5 mm or 25 cm: cm
        (1.5, 1.0, "looks like centimetres: use scale = 0.01"),
        (0.05, 0.001, "looks like metres: use scale = 1"),  # metres scaled as millimetres
        (1e6, 1.0, "check its units"),  # no usual unit fits
        (0.0005, 1.0, "check its units"),
    ],
)
def test_a_size_out_of_range_names_the_likely_unit(raw, scale, hint):
    with pytest.raises(ObjectLoadError, match="any-size") as refused:
        check_size(raw * scale, scale, "part.stl")
    assert hint in str(refused.value) and "\n" not in str(refused.value)


def test_the_limits_themselves_are_allowed():
    for extent in (MIN_EXTENT, 0.1, MAX_EXTENT):
        check_size(extent, 1.0, "part.stl")


def test_a_mesh_in_millimetres_is_refused_then_loads_scaled_or_with_the_override(tmp_path):
    path = _box_file(tmp_path, (80.0, 60.0, 40.0))
    with pytest.raises(ObjectLoadError, match="80 m across at scale 1.*scale = 0.001"):
        load_object(path)
    scaled = load_object(path, scale=0.001)
    np.testing.assert_allclose(sorted(scaled.extents), [0.04, 0.06, 0.08], atol=1e-9)
    assert scaled.mass == pytest.approx(500.0 * 0.08 * 0.06 * 0.04, rel=1e-9)
    as_is = load_object(path, any_size=True)
    np.testing.assert_allclose(sorted(as_is.extents), [40.0, 60.0, 80.0], atol=1e-6)


def test_a_scaled_builtin_is_refused_unless_any_size():
    with pytest.raises(ObjectLoadError, match="built-in 'cylinder' is 2.4 m across"):
        load_object("cylinder", scale=20.0)
    assert load_object("cylinder", scale=20.0, any_size=True).extents[2] == pytest.approx(2.4)


# -- mass and inertia ----------------------------------------------------------------------


def test_masses_and_inertias_too_small_to_simulate_are_refused():
    # A cube of side a and mass m has the principal moments m a^2 / 6.
    a = 0.005
    m = 500.0 * a**3  # the smallest allowed cube at the default density: allowed
    check_simulable(m, np.eye(3) * m * a**2 / 6)
    with pytest.raises(ObjectLoadError, match="mass .* too small to simulate"):
        check_simulable(0.5 * MIN_MASS, np.eye(3))
    with pytest.raises(ObjectLoadError, match="smallest moment of inertia 5e-13"):
        check_simulable(1.0, np.diag([1.0, 1.0, 0.5 * MIN_INERTIA]))
    with pytest.raises(ObjectLoadError, match="inertia"):  # not positive definite
        check_simulable(1.0, np.diag([1.0, 1.0, -1.0]))


def test_a_half_millimetre_cube_fails_on_its_size_then_on_its_mass(tmp_path):
    path = _box_file(tmp_path, (0.0005,) * 3)
    with pytest.raises(ObjectLoadError, match="0.5 mm across"):
        load_object(path)
    with pytest.raises(ObjectLoadError, match="mass 6.25e-08 kg"):
        load_object(path, any_size=True)
    heavy = load_object(path, any_size=True, mass=0.1)  # a given mass is simulable
    assert heavy.mass == 0.1
    props = mass_properties(heavy.mesh, mass=0.1)
    np.testing.assert_allclose(np.diag(props.inertia), 0.1 * 0.0005**2 / 6, rtol=1e-6)


# -- files ---------------------------------------------------------------------------------


def _binary_stl(mesh: trimesh.Trimesh, header: bytes = b"") -> bytes:
    body = b"".join(
        struct.pack("<3f", 0, 0, 0) + tri.astype("<f4").tobytes() + b"\0\0"
        for tri in mesh.triangles
    )
    return header.ljust(80, b" ") + struct.pack("<I", len(mesh.faces)) + body


def test_binary_stl_with_a_solid_header_loads_and_random_bytes_do_not(tmp_path):
    box = trimesh.creation.box(extents=(0.05, 0.04, 0.03))
    good = tmp_path / "good.stl"
    good.write_bytes(_binary_stl(box, b"solid exported by some CAD tool"))
    assert len(mesh_io.read_mesh(good).faces) == 12
    ascii_file = tmp_path / "ascii.stl"
    ascii_file.write_text(trimesh.exchange.stl.export_stl_ascii(box))
    assert len(mesh_io.read_mesh(ascii_file).faces) == 12
    for name, data in (
        ("noise.stl", np.random.default_rng(0).bytes(5000)),
        ("short.stl", _binary_stl(box)[:-7]),
        ("liar.stl", _binary_stl(box)[:80] + struct.pack("<I", 10**9) + _binary_stl(box)[84:]),
    ):
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(ObjectLoadError, match="not a valid STL file"):
            mesh_io.read_mesh(path)


def test_meshes_over_the_limits_are_refused_before_parsing(tmp_path, monkeypatch):
    path = tmp_path / "box.stl"
    path.write_bytes(_binary_stl(trimesh.creation.box()))
    monkeypatch.setattr(mesh_io, "MAX_FACES", 11)
    with pytest.raises(ObjectLoadError, match="12 triangles, more than 11"):
        mesh_io.read_mesh(path)
    monkeypatch.setattr(mesh_io, "MAX_FILE_BYTES", 100)
    with pytest.raises(ObjectLoadError, match="MiB"):
        mesh_io.read_mesh(path)


def test_a_repaired_mesh_says_what_was_changed(tmp_path, caplog):
    inverted = trimesh.creation.box(extents=(0.05, 0.04, 0.03))
    inverted.invert()
    holed = trimesh.creation.box(extents=(0.05, 0.04, 0.03))
    holed.update_faces(np.arange(12) != 3)
    inverted.export(tmp_path / "inv.stl")
    holed.export(tmp_path / "holed.ply")
    trimesh.creation.box(extents=(0.05, 0.04, 0.03)).export(tmp_path / "fine.stl")
    with caplog.at_level(logging.WARNING, logger="grasp_rl"):
        load_object(tmp_path / "fine.stl")
        assert not caplog.records  # nothing changed, nothing said
        right = load_object(tmp_path / "inv.stl")
        closed = load_object(tmp_path / "holed.ply")
    messages = [r.getMessage() for r in caplog.records]
    assert len(messages) == 2
    assert "inv.stl was repaired (12 triangles read, 12 used): turned right side out" in messages[0]
    assert "holed.ply was repaired (11 triangles read, 12 used): 1 hole(s) closed" in messages[1]
    assert right.mesh.volume > 0 and closed.mesh.is_volume


# -- the convex decomposition --------------------------------------------------------------

_FAKE_CHILD = """
import sys, time
import numpy as np
time.sleep(float(sys.argv[5]))
v = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]], float)
f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
if sys.argv[6] == "ok":
    with open(sys.argv[2], "wb") as out:
        np.savez(out, v0=v, f0=f)
else:
    sys.exit("CoACD: bad input mesh")
"""


def _fake_coacd(monkeypatch, delay: float, result: str) -> None:
    """`_run_coacd`'s child replaced by a script that waits `delay` s, then succeeds or fails."""
    real = subprocess.Popen

    def popen(args, **kwargs):
        return real([*args[:2], _FAKE_CHILD, *args[3:], str(delay), result], **kwargs)

    monkeypatch.setattr(decompose_mod.subprocess, "Popen", popen)


def test_the_decomposition_notes_its_progress_and_where_it_caches(monkeypatch, caplog, tmp_path):
    _fake_coacd(monkeypatch, 0.6, "ok")
    monkeypatch.setattr(decompose_mod, "NOTE_EVERY_S", 0.2)
    mesh = trimesh.creation.torus(0.05, 0.015, major_sections=16, minor_sections=8)
    with caplog.at_level(logging.INFO, logger="grasp_rl"):
        parts = decompose_mod.convex_parts(mesh)
    notes = [r.getMessage() for r in caplog.records]
    assert len(parts) == 1 and parts[0].is_volume
    assert notes[0].startswith(f"decomposing the mesh ({len(mesh.faces)} triangles)")
    assert str(tmp_path / "cache" / "convex") in notes[0]
    assert any(n.startswith("still decomposing: ") for n in notes[1:-1])
    assert notes[-1].startswith("decomposed into 1 convex parts in ") and ".npz" in notes[-1]
    assert len(list((tmp_path / "cache" / "convex").glob("*.npz"))) == 1


def test_a_failing_decomposition_is_one_error_and_caches_nothing(monkeypatch, tmp_path):
    _fake_coacd(monkeypatch, 0.0, "fail")
    mesh = trimesh.creation.torus(0.05, 0.015, major_sections=16, minor_sections=8)
    with pytest.raises(ObjectLoadError, match="CoACD\\) failed: CoACD: bad input mesh"):
        decompose_mod.convex_parts(mesh)
    assert not list((tmp_path / "cache").rglob("*.npz"))


def test_the_decomposition_stays_within_the_memory_limit(monkeypatch, tmp_path):
    monkeypatch.setenv("GRASP_RL_MAX_MEMORY_MB", "100")  # too little even to load CoACD
    mesh = trimesh.creation.torus(0.05, 0.015, major_sections=16, minor_sections=8)
    with pytest.raises(ObjectLoadError, match="out of memory within its limit .* 100 MB"):
        decompose_mod.convex_parts(mesh)
    assert not list((tmp_path / "cache").rglob("*.npz"))


def _coacd_children(marker: str) -> list[int]:
    """Processes whose command line mentions `marker` (the child's temporary folder)."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and marker in (proc / "cmdline").read_text(errors="ignore"):
                found.append(int(proc.name))
        except OSError:
            continue
    return found


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_one_ctrl_c_stops_a_long_decomposition_at_once(tmp_path):
    torus = trimesh.creation.torus(0.05, 0.015, major_sections=160, minor_sections=82)
    assert len(torus.faces) > 26_000  # CoACD takes tens of seconds on it
    path = tmp_path / "torus.stl"
    torus.export(path)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    env = {**os.environ, "GRASP_RL_CACHE": str(tmp_path / "cache"), "TMPDIR": str(scratch)}
    child = subprocess.Popen(
        [sys.executable, "-m", "grasp_rl.cli", "objects", "show", str(path)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert child.stderr is not None
    first = child.stderr.readline()
    assert first.startswith("grasp-rl: decomposing the mesh (26240 triangles)"), first
    assert "GRASP_RL_CACHE" in first and "Ctrl-C stops" in first
    time.sleep(0.5)
    assert _coacd_children(str(scratch))  # CoACD runs in its own process
    sent = time.monotonic()
    child.send_signal(signal.SIGINT)
    try:
        stdout, rest = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    took = time.monotonic() - sent
    assert child.returncode == 130 and took < 3.0, (child.returncode, took, rest)
    lines = [line for line in rest.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(
        "grasp-rl: interrupted: the convex decomposition stopped after "
    ), rest
    assert lines[0].endswith("nothing was cached") and not stdout
    assert not list((tmp_path / "cache").rglob("*.npz"))
    assert not _coacd_children(str(scratch))  # the child went with it
    assert not list(scratch.iterdir())  # and its temporary folder
