"""Bad input, generated: every case gives its documented exit code, one line on stderr, no
traceback, and leaves its folder exactly as it was; the memory of the process stays bounded.

Most cases run in-process (`grasp_rl.cli.main` with its arguments, stderr captured), a few as
real subprocesses (the entry point as a user runs it). The cases, by kind: mesh files
(truncated, random bytes, NaN vertices, degenerate, huge, tiny, inside-out), broken TOML
configs, truncated or foreign HDF5/JSON grasp files, corrupt checkpoints, and bad flag values
of every command.
"""

from __future__ import annotations

import io
import json
import os
import struct
import subprocess
import sys
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh

from grasp_rl.cli import main
from grasp_rl.core.checkpoint import save_state
from grasp_rl.core.pose import pose_matrix
from grasp_rl.graspset import Contacts, Grasp, GraspSet, export_grasp_set

USER_ERROR = 2
CASE_GROWTH_MB = 100
"""Bound on how far the resident memory of the test process may rise above where it was
while one in-process case runs (its peak, reset before each case)."""
CHILD_PEAK_RSS_MB = 350
"""Bound on the peak resident memory of each command run as a subprocess."""
STATUS = Path("/proc/self/status")
MEASURE = STATUS.is_file()
"""Memory is measured where /proc gives it (Linux)."""

Make = Callable[[Path], list[str]]


@dataclass(frozen=True)
class Case:
    name: str
    make: Make
    """Writes the case's files into a folder and returns the command's arguments."""
    says: str = ""
    """A phrase the one line must hold."""
    code: int = USER_ERROR
    level: str = "error"
    """``error`` (a refused input) or ``warning`` (a repaired one, exit 0)."""


# -- files -------------------------------------------------------------------------------


def _box(extents=(0.05, 0.04, 0.03)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents)


def _write(folder: Path, name: str, data: bytes | str) -> Path:
    path = folder / name
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def _mesh_file(folder: Path, name: str, mesh: trimesh.Trimesh) -> Path:
    path = folder / name
    mesh.export(path)
    return path


def _obj_text(vertices, faces) -> str:
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


def _binary_stl(triangles: np.ndarray, count: int | None = None) -> bytes:
    """A binary STL of `triangles` (t, 3, 3); `count` overrides the header's count."""
    t = np.asarray(triangles, dtype="<f4").reshape(-1, 3, 3)
    n = len(t) if count is None else count
    body = b"".join(
        struct.pack("<3f", 0, 0, 0) + tri.tobytes() + b"\0\0" for tri in t.astype("<f4")
    )
    return b"\0" * 80 + struct.pack("<I", n) + body


def _grasp(rng: np.random.Generator) -> Grasp:
    k = 3
    return Grasp(
        transform=pose_matrix(rng.uniform(-0.1, 0.1, 3), rng.uniform(-np.pi, np.pi, 3)),
        spread=0.5,
        joint_positions=rng.uniform(0, 1, 8),
        contacts=Contacts(
            rng.normal(size=(k, 3)), rng.normal(size=(k, 3)), rng.uniform(0, 1, k), ("palm",) * k
        ),
        epsilon=0.1,
        volume=1e-4,
        reward=0.1,
    )


def _grasp_file(folder: Path, suffix: str) -> Path:
    mesh = _box()
    mesh.apply_translation([0, 0, 0.015])
    grasps = GraspSet(name="box", mass=0.1, com=np.array([0, 0, 0.015]), friction=0.8)
    rng = np.random.default_rng(0)
    for _ in range(2):
        grasps.add(_grasp(rng))
    path = folder / f"grasps{suffix}"
    export_grasp_set(grasps, path, mesh)
    return path


# -- the cases ---------------------------------------------------------------------------


def _show(name: str, data: Callable[[Path], Path], says: str = "", *flags: str) -> Case:
    return Case(name, lambda d: ["objects", "show", str(data(d)), *flags], says)


def mesh_cases() -> list[Case]:
    out: list[Case] = []
    box = _box()
    stl = box.export(file_type="stl")
    for frac in (0.0005, 0.01, 0.2, 0.5, 0.9, 0.99):
        cut = stl[: max(1, int(len(stl) * frac))]
        out.append(_show(f"stl-truncated-{frac}", lambda d, c=cut: _write(d, "t.stl", c), "STL"))
    for suffix in (".obj", ".ply", ".off", ".glb"):
        text = box.export(file_type=suffix[1:])
        data = text.encode() if isinstance(text, str) else text
        for frac in (0.05, 0.5):
            cut = data[: int(len(data) * frac)]
            out.append(
                _show(
                    f"{suffix[1:]}-truncated-{frac}",
                    lambda d, c=cut, s=suffix: _write(d, f"t{s}", c),
                )
            )
    for suffix in (".stl", ".obj", ".ply", ".off", ".glb", ".gltf"):
        for seed in range(4):
            noise = np.random.default_rng(seed).bytes(64 + 997 * seed)
            out.append(
                _show(f"random{suffix}-{seed}", lambda d, n=noise, s=suffix: _write(d, f"r{s}", n))
            )
    tri = box.triangles.copy()
    for bad in (np.nan, np.inf, -np.inf):
        t = tri.copy()
        t[3, 1, 2] = bad
        out.append(
            _show(f"stl-{bad}-vertex", lambda d, t=t: _write(d, "n.stl", _binary_stl(t)), "NaN")
        )
        v = box.vertices.copy()
        v[2, 0] = bad
        text = _obj_text(v, box.faces)
        out.append(_show(f"obj-{bad}-vertex", lambda d, x=text: _write(d, "n.obj", x), "NaN"))
    out += [
        _show("stl-count-lies", lambda d: _write(d, "c.stl", _binary_stl(tri, 10**9)), "STL"),
        _show("stl-count-huge", lambda d: _write(d, "h.stl", _binary_stl(tri, 10**6)[:200]), "STL"),
        _show("obj-missing-vertex", lambda d: _write(d, "m.obj", "v 0 0 0\nv 1 0 0\nf 1 2 9\n")),
        _show("obj-text", lambda d: _write(d, "x.obj", "hello\nworld\n")),
        _show("obj-points-only", lambda d: _write(d, "p.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n")),
        _show("empty-stl", lambda d: _write(d, "e.stl", b""), "empty"),
        _show("missing", lambda d: d / "nothing.stl", "not found"),
        _show("folder", lambda d: (d / "dir.stl").mkdir() or d / "dir.stl", "folder"),
        _show("suffix", lambda d: _write(d, "box.txt", "solid\n"), "unsupported"),
        _show("no-suffix-unknown-name", lambda d: Path("teapot"), "unknown object"),
    ]
    flat = trimesh.Trimesh(box.vertices * [1, 1, 0], box.faces, process=False)
    line = trimesh.Trimesh(box.vertices * [1, 0, 0], box.faces, process=False)
    point = trimesh.Trimesh(box.vertices * 0, box.faces, process=False)
    one = trimesh.Trimesh([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]], [[0, 1, 2]])
    sliver = trimesh.Trimesh(box.vertices * [1, 1, 1e-9], box.faces, process=False)
    for name, mesh in (
        ("flat", flat), ("line", line), ("point", point), ("one-triangle", one),
        ("sliver", sliver),
    ):  # fmt: skip
        for suffix in (".stl", ".obj"):
            out.append(
                _show(
                    f"degenerate-{name}{suffix}",
                    lambda d, m=mesh, s=suffix: _mesh_file(d, f"g{s}", m),
                )
            )
    for extents, says in (
        ((80, 60, 40), "millimetres: use scale = 0.001"),
        ((60, 60, 60), "millimetres: use scale = 0.001"),
        ((300, 120, 90), "millimetres: use scale = 0.001"),
        ((1.5, 1.2, 1.0), "centimetres: use scale = 0.01"),
        ((25, 8, 6), "centimetres: use scale = 0.01"),
        ((1e6, 1e6, 1e6), "larger than 1 m"),
    ):
        out.append(
            _show(
                f"huge-{extents[0]}", lambda d, e=extents: _mesh_file(d, "big.stl", _box(e)), says
            )
        )
    out.append(
        _show("huge-by-scale", lambda d: _mesh_file(d, "b.stl", _box()), "larger", "--scale", "30")
    )
    for extents, scale in (
        ((0.0005,) * 3, "1"),
        ((0.002, 0.001, 0.001), "1"),
        ((0.05,) * 3, "0.01"),
    ):
        out.append(
            _show(
                f"tiny-{extents[0]}-{scale}",
                lambda d, e=extents: _mesh_file(d, "small.stl", _box(e)),
                "smaller than 5 mm",
                "--scale",
                scale,
            )
        )
    out.append(
        _show(
            "tiny-mass-any-size",
            lambda d: _mesh_file(d, "s.stl", _box((0.0005,) * 3)),
            "too small to simulate",
            "--any-size",
        )
    )
    out.append(
        _show(
            "tiny-inertia-needle",
            lambda d: _mesh_file(d, "s.stl", _box((0.01, 0.0002, 0.0002))),
            "smallest moment of inertia",
            "--density",
            "20000",
        )
    )
    inverted = _box()
    inverted.invert()
    holed = _box()
    holed.update_faces(np.arange(12) != 5)
    out += [
        Case(
            "inside-out",
            lambda d: ["objects", "show", str(_mesh_file(d, "inv.stl", inverted))],
            "turned right side out",
            code=0,
            level="warning",
        ),
        Case(
            "holed",
            lambda d: ["objects", "show", str(_mesh_file(d, "holed.ply", holed))],
            "1 hole(s) closed",
            code=0,
            level="warning",
        ),
        _show(
            "inside-out-in-mm",
            lambda d: _mesh_file(d, "inv_mm.stl", inverted.copy().apply_scale(1000)),
            "millimetres",
        ),
    ]
    # The same inputs through the other commands that load an object.
    out += [
        Case(
            "grasp-garbage",
            lambda d: ["grasp", "--object", str(_write(d, "g.stl", b"\x01" * 999))],
            "STL",
        ),
        Case(
            "grasp-huge",
            lambda d: ["grasp", "--object", str(_mesh_file(d, "big.stl", _box((80, 60, 40))))],
            "0.001",
        ),
        Case(
            "train-huge",
            lambda d: [
                "train",
                "--object",
                str(_mesh_file(d, "big.stl", _box((80, 60, 40)))),
                "-q",
            ],
            "millimetres",
        ),
        Case(
            "train-tiny",
            lambda d: ["train", "--object", str(_mesh_file(d, "t.stl", _box((0.0005,) * 3))), "-q"],
            "smaller",
        ),
        Case(
            "train-nan",
            lambda d: [
                "train",
                "--object",
                str(_write(d, "n.stl", _binary_stl(tri * np.nan))),
                "-q",
            ],
            "NaN",
        ),
        Case(
            "bench-random-bytes",
            lambda d: ["bench", "--object", str(_write(d, "r.ply", os.urandom(300))), "-q"],
        ),
        Case(
            "train-big-needs-coarse-lattice",
            lambda d: [
                "train",
                "--object",
                str(_mesh_file(d, "b.stl", _box((2.0, 2.0, 0.5)))),
                "--any-size",
                "-q",
                "--no-rerun",
            ],
            "position_step to at least",
        ),  # fmt: skip
    ]
    return out


_TOML_CASES = {
    "syntax": "[agent\nalpha = 0.5\n",
    "unterminated-string": 'method = "cascade\n',
    "duplicate-key": "episodes = 5\nepisodes = 6\n",
    "binary": "\x00\x01\x02garbage",
    "unknown-key": "[agent]\nalpah = 0.5\n",
    "unknown-section": "[agnet]\nalpha = 0.5\n",
    "episodes-text": "episodes = 'many'\n",
    "episodes-zero": "episodes = 0\n",
    "episodes-negative": "episodes = -3\n",
    "episodes-float": "episodes = 2.5\n",
    "budget-zero": "budget = 0\n",
    "seed-negative": "seed = -1\n",
    "method-unknown": 'method = "dqn-plus"\n',
    "method-number": "method = 3\n",
    "object-scale-negative": "[object]\nscale = -1.0\n",
    "object-scale-zero": "[object]\nscale = 0.0\n",
    "object-mass-nan": "[object]\nmass = nan\n",
    "object-density-inf": "[object]\ndensity = inf\n",
    "object-both": "[object]\nname = 'cylinder'\nmass = 0.2\ndensity = 500.0\n",
    "object-name-list": "[object]\nname = ['mug']\n",
    "object-unknown-name": "[object]\nname = 'teapot'\n",
    "object-keep-orientation-text": "[object]\nkeep_orientation = 'yes'\n",
    "grid-step-negative": "[grid]\nposition_step = -0.01\n",
    "grid-step-zero": "[grid]\nposition_step = 0.0\n",
    "grid-step-huge-lines": "[grid]\nposition_step = 0.0005\n",
    "grid-angle-7": "[grid]\nangle_step_deg = 7.0\n",
    "grid-spreads-unsorted": "[grid]\nspread_levels_deg = [90.0, 0.0]\n",
    "grid-spreads-out-of-range": "[grid]\nspread_levels_deg = [0.0, 270.0]\n",
    "grid-spreads-empty": "[grid]\nspread_levels_deg = []\n",
    "grid-margin-negative": "[grid]\nworkspace_margin = -1.0\n",
    "env-unknown-action": "[env]\nactions = ['fly', 'grasp']\n",
    "env-no-grasp": "[env]\nactions = ['+x']\n",
    "env-approach-unknown": "[env]\napproach_directions = ['below']\n",
    "env-max-steps-zero": "[env]\nmax_steps = 0\n",
    "agent-alpha-text": "[agent]\nalpha = 'fast'\n",
    "cascade-stages-zero": "[cascade]\nstages = 0\n",
    "cascade-factor-two": "[cascade]\nposition_factor = 2.0\n",
    "cascade-shares-bad": "[cascade]\nshares = [0.5, 0.1]\n",
    "reward-miss-nan": "[reward]\nmiss = nan\n",
    "reward-min-contacts-zero": "[reward]\nmin_contacts = 0\n",
    "checkpoint-every-zero": "checkpoint_every = 0\n",
}


def toml_cases() -> list[Case]:
    out = []
    for name, text in _TOML_CASES.items():

        def make(d: Path, t: str = text) -> list[str]:
            config = _write(d, "settings.toml", t)
            return ["train", "--config", str(config), "--out", str(d / "run"), "-q"]

        out.append(Case(f"toml-{name}", make))
    out.append(Case("toml-missing", lambda d: ["train", "--config", str(d / "none.toml")]))
    out.append(Case("toml-folder", lambda d: ["train", "--config", str(d)]))
    return out


def _h5_variants() -> dict[str, Callable[[Path], None]]:
    """Edits that damage a valid HDF5 grasp file in place."""

    def drop(key: str) -> Callable[[Path], None]:
        def edit(p: Path) -> None:
            with h5py.File(p, "r+") as f:
                del f[key]

        return edit

    def replace(key: str, value) -> Callable[[Path], None]:
        def edit(p: Path) -> None:
            with h5py.File(p, "r+") as f:
                del f[key]
                f[key] = value

        return edit

    def attr(name: str, value) -> Callable[[Path], None]:
        def edit(p: Path) -> None:
            with h5py.File(p, "r+") as f:
                f.attrs[name] = value

        return edit

    def foreign(p: Path) -> None:
        p.unlink()
        with h5py.File(p, "w") as f:
            f["data"] = np.arange(10)

    def transforms_group(p: Path) -> None:
        with h5py.File(p, "r+") as f:
            del f["grasps/transforms"]
            f.create_group("grasps/transforms")

    return {
        "no-transforms": drop("grasps/transforms"),
        "transforms-shape": replace("grasps/transforms", np.zeros((2, 3, 3))),
        "transforms-text": replace("grasps/transforms", np.array([b"a", b"b"])),
        "transforms-group": transforms_group,
        "transforms-not-rigid": replace("grasps/transforms", np.ones((2, 4, 4))),
        "epsilon-shape": replace("grasps/qualities/epsilon", np.zeros(5)),
        "offsets-decreasing": replace("grasps/contacts/offsets", np.array([0, 4, 2])),
        "offsets-short": replace("grasps/contacts/offsets", np.array([0, 3])),
        "links-missing": drop("grasps/contacts/links"),
        "hold-values": replace("grasps/verify/hold", np.full((2, 6), 7, dtype=np.int8)),
        "metadata-not-json": replace("metadata", "{not json"),
        "metadata-list": replace("metadata", "[1, 2]"),
        "format-foreign": attr("format", "someone.else"),
        "version-future": attr("format_version", 99),
        "foreign-hdf5": foreign,
        "n-contacts-disagree": replace("grasps/barrett/n_contacts", np.array([1, 1])),
    }


def _json_variants() -> dict[str, Callable[[dict], object]]:
    """Edits of a valid JSON grasp document (the returned object is written)."""

    def set_(path: tuple, value) -> Callable[[dict], object]:
        def edit(doc: dict) -> object:
            node = doc
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = value
            return doc

        return edit

    def drop(path: tuple) -> Callable[[dict], object]:
        def edit(doc: dict) -> object:
            node = doc
            for key in path[:-1]:
                node = node[key]
            del node[path[-1]]
            return doc

        return edit

    return {
        "not-an-object": lambda doc: [doc],
        "no-format": drop(("format",)),
        "foreign-format": set_(("format",), "acme"),
        "future-version": set_(("format_version",), 99),
        "grasps-not-list": set_(("grasps",), {"a": 1}),
        "grasp-not-object": set_(("grasps", 0), 5),
        "transform-missing": drop(("grasps", 0, "transform")),
        "transform-text": set_(("grasps", 0, "transform"), "identity"),
        "transform-shape": set_(("grasps", 0, "transform"), [[1, 0], [0, 1]]),
        "epsilon-text": set_(("grasps", 0, "epsilon"), "high"),
        "spread-missing": drop(("grasps", 0, "spread")),
        "hold-short": set_(("grasps", 0, "hold"), [True]),
        "joint-names": set_(("gripper", "joint_names"), ["a"]),
        "object-info-list": set_(("object_info",), [1]),
        "acronym-disagrees": set_(("transforms",), []),
        "mass-text": set_(("object_info", "mass"), "heavy"),
    }


def grasp_file_cases() -> list[Case]:
    out: list[Case] = []
    for name, edit in _h5_variants().items():

        def make(d: Path, e=edit) -> list[str]:
            path = _grasp_file(d, ".h5")
            e(path)
            return ["export", str(path), "--out", str(d / "out.h5")]

        out.append(Case(f"h5-{name}", make))
    for name, edit in _json_variants().items():

        def make_json(d: Path, e=edit) -> list[str]:
            path = _grasp_file(d, ".json")
            path.write_text(json.dumps(e(json.loads(path.read_text()))))
            return ["export", str(path), "--out", str(d / "out.json")]

        out.append(Case(f"json-{name}", make_json))
    for suffix in (".h5", ".json"):
        for frac in (0.0, 0.1, 0.5, 0.95):

            def truncated(d: Path, s=suffix, f=frac) -> list[str]:
                path = _grasp_file(d, s)
                data = path.read_bytes()
                path.write_bytes(data[: int(len(data) * f)])
                return ["export", str(path)]

            out.append(Case(f"{suffix[1:]}-truncated-{frac}", truncated))
        for command in ("export", "verify", "replay"):
            out.append(
                Case(
                    f"{suffix[1:]}-random-{command}",
                    lambda d, s=suffix, c=command: [c, str(_write(d, f"g{s}", os.urandom(2048)))],
                )
            )
    out += [
        Case("json-not-utf8", lambda d: ["export", str(_write(d, "g.json", b"\xff\xfe{\x00"))]),
        Case("grasps-missing", lambda d: ["verify", str(d / "none.h5")], "no such"),
        Case("run-folder-without-grasps", lambda d: ["export", str(d)], "not a run folder"),
        Case(
            "mesh-missing-beside",
            lambda d: [
                "verify",
                str(_grasp_file(d, ".h5").with_suffix(".obj").unlink() or d / "grasps.h5"),
            ],
            "missing",
        ),
    ]
    return out


def _run_folder(d: Path) -> Path:
    """A folder that looks like a run (config and checkpoint), to damage its checkpoint."""
    run = d / "run"
    run.mkdir()
    (run / "config.toml").write_text('method = "cascade"\n[object]\nname = "cylinder"\n')
    return run


def _npy_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def _broken_run_config(d: Path) -> list[str]:
    run = _run_folder(d)
    (run / "config.toml").write_text("[[[")
    save_state(run / "checkpoint.npz", {"format": "grasp_rl.checkpoint"})
    return ["train", "--resume", str(run)]


def checkpoint_cases() -> list[Case]:
    def npz_of(**arrays) -> Callable[[Path], None]:
        def write(path: Path) -> None:
            with open(path, "wb") as f:
                np.savez(f, **arrays)

        return write

    def state(tree: dict) -> Callable[[Path], None]:
        return lambda path: save_state(path, tree)

    def zip_with(member: str, data: bytes) -> Callable[[Path], None]:
        def write(path: Path) -> None:
            with zipfile.ZipFile(path, "w") as z:
                z.writestr(member, data)

        return write

    def pickled(path: Path) -> None:
        with open(path, "wb") as f:
            np.savez(f, __meta__=np.array("{}"), x=np.array([object()], dtype=object))

    writers: dict[str, Callable[[Path], None]] = {
        "random-bytes": lambda p: p.write_bytes(os.urandom(5000)),
        "empty": lambda p: p.write_bytes(b""),
        "text": lambda p: p.write_text("checkpoint\n"),
        "zip-empty": zip_with("nothing.txt", b""),
        "zip-meta-not-npy": zip_with("__meta__.npy", b"garbage"),
        "npz-no-meta": npz_of(x=np.arange(3)),
        "npz-meta-not-json": npz_of(__meta__=np.array("{not json")),
        "npz-object-array": pickled,
        "npy-not-npz": lambda p: p.write_bytes(_npy_bytes(np.arange(5))),
        "meta-nested-deep": npz_of(__meta__=np.array("[" * 100_000 + "]" * 100_000)),
        "meta-names-missing-array": npz_of(__meta__=np.array('{"a": {"__array__": "b"}}')),
        "meta-a-list": npz_of(__meta__=np.array("[1, 2]")),
        "foreign-format": state({"format": "acme", "version": 1}),
        "other-method": state({"format": "grasp_rl.checkpoint", "method": "td-lambda"}),
        "future-version": state(
            {"format": "grasp_rl.checkpoint", "method": "cascade", "version": 99}
        ),
        "missing-fields": state(
            {"format": "grasp_rl.checkpoint", "method": "cascade", "version": 2}
        ),
    }
    out = []
    for name, write in writers.items():

        def make(d: Path, w=write) -> list[str]:
            run = _run_folder(d)
            w(run / "checkpoint.npz")
            return ["train", "--resume", str(run), "-q"]

        out.append(Case(f"checkpoint-{name}", make))
    for frac in (0.1, 0.5, 0.9):

        def truncated(d: Path, f=frac) -> list[str]:
            run = _run_folder(d)
            save_state(run / "checkpoint.npz", {"format": "grasp_rl.checkpoint", "x": np.ones(999)})
            data = (run / "checkpoint.npz").read_bytes()
            (run / "checkpoint.npz").write_bytes(data[: int(len(data) * f)])
            return ["train", "--resume", str(run), "-q"]

        out.append(Case(f"checkpoint-truncated-{frac}", truncated))
    out += [
        Case("resume-not-a-run", lambda d: ["train", "--resume", str(d)], "not a resumable run"),
        Case("resume-missing", lambda d: ["train", "--resume", str(d / "gone")], "not a folder"),
        Case("resume-config-broken", _broken_run_config),
    ]
    return out


_FLAG_CASES: list[tuple[list[str], str]] = [
    (["grasp", "--pose", "0", "0", "0.06"], "requires 6 arguments"),
    (["grasp", "--pose", "a", "b", "c", "d", "e", "f"], "--pose"),
    (["grasp", "--pose", "nan", "0", "0", "0", "0", "0"], "finite"),
    (["grasp", "--pose", "inf", "0", "0", "0", "0", "0"], "finite"),
    (["grasp", "--spread", "200"], "--spread"),
    (["grasp", "--spread", "-1"], "--spread"),
    (["grasp", "--spread", "abc"], "--spread"),
    (["grasp", "--spread", "nan"], "--spread"),
    (["grasp", "--object", "cylinder", "--scale", "0"], "scale"),
    (["grasp", "--object", "cylinder", "--scale", "-1"], "scale"),
    (["grasp", "--object", "cylinder", "--scale", "nan"], "scale"),
    (["grasp", "--object", "cylinder", "--scale", "inf"], "scale"),
    (["grasp", "--object", "cylinder", "--scale", "x"], "--scale"),
    (["grasp", "--object", "cylinder", "--scale", "20"], "larger than 1 m"),
    (["grasp", "--object", "cylinder", "--scale", "0.01"], "smaller than 5 mm"),
    (["grasp", "--object", "cylinder", "--mass", "0"], "mass"),
    (["grasp", "--object", "cylinder", "--mass", "-2"], "mass"),
    (["grasp", "--object", "cylinder", "--mass", "1e-12"], "too small"),
    (["grasp", "--object", "cylinder", "--density", "-1"], "density"),
    (["grasp", "--object", "cylinder", "--mass", "1", "--density", "5"], "either mass or density"),
    (["grasp", "--object", "teapot"], "unknown object"),
    (["grasp", "--bogus"], "No such option"),
    (["grasp", "--lift", "yes"], "unexpected extra argument"),
    (["train", "--episodes", "abc"], "--episodes"),
    (["train", "--episodes", "0"], "episodes must be >= 1"),
    (["train", "--episodes", "-5"], "episodes must be >= 1"),
    (["train", "--episodes", "1.5"], "--episodes"),
    (["train", "--episodes"], "requires an argument"),
    (["train", "--budget", "0"], "budget"),
    (["train", "--budget", "x"], "--budget"),
    (["train", "--seed", "-1"], "seed"),
    (["train", "--seed", "1e3"], "--seed"),
    (["train", "--stages", "0"], "stages"),
    (["train", "--stages", "2", "--method", "td-lambda"], "--stages goes with"),
    (["train", "--no-cutoff", "--method", "brute-force"], "--no-cutoff goes with"),
    (["train", "--method", "dqn-9000"], "unknown method"),
    (["train", "--method"], "requires an argument"),
    (["train", "--scale", "0"], "scale"),
    (["train", "--scale", "-3"], "scale"),
    (["train", "--mass", "nan"], "mass"),
    (["train", "--density", "0"], "density"),
    (["train", "--object", "mug", "--scale", "50"], "larger than 1 m"),
    (["train", "--object", "cylinder", "--mass", "0.1", "--density", "500"], "either a mass"),
    (["train", "--resume", "somewhere", "--object", "mug"], "drop --object"),
    (["train", "--resume", "somewhere", "--scale", "2"], "drop --scale"),
    (["train", "--resume", "somewhere", "--any-size"], "drop --any-size"),
    (["train", "--bogus"], "No such option"),
    (["train", "extra"], "unexpected extra argument"),
    (["bench", "--budget", "0"], "--budget"),
    (["bench", "--budget", "-1"], "--budget"),
    (["bench", "--method", "annealing-x"], "unknown method"),
    (["bench", "--object", "nothing.stl"], "not found"),
    (["bench", "--seed", "abc"], "--seed"),
    (["objects", "show"], "Missing argument"),
    (["objects", "show", "mug", "--scale", "0"], "scale"),
    (["objects", "show", "mug", "--scale", "1000"], "larger than 1 m"),
    (["objects", "--bogus"], "No such option"),
    (["objects", "nosuch"], "No such command"),
    (["nosuch"], "No such command"),
    (["--bogus"], "No such option"),
    (["export"], "Missing argument"),
    (["export", "x.h5", "--format", "xml"], "--format must be one of"),
    (["export", "x.h5", "--top", "abc"], "--top"),
    (["export", "x.h5", "--min-epsilon", "nan"], ""),
    (["export", "x.h5", "--position-tol", "-1"], "--position-tol"),
    (["export", "x.h5", "--angle-tol", "400"], "--angle-tol"),
    (["verify"], "Missing argument"),
    (["verify", "x.h5", "--workers", "0"], "--workers"),
    (["verify", "x.h5", "--workers", "many"], "--workers"),
    (["verify", "x.h5", "--spread-tol", "inf"], "--spread-tol"),
    (["replay"], "Missing argument"),
    (["replay", "x.h5", "--web-port", "port"], "--web-port"),
    (["batch"], "Missing argument"),
    (["batch", "cylinder"], "Missing option '--out'"),
    (["batch", "teapot", "--out", "ds"], ""),
    (["batch", "cylinder", "--out", "ds", "--seeds", "0"], "--seeds"),
    (["batch", "cylinder", "--out", "ds", "--workers", "0"], "--workers"),
    (["batch", "cylinder", "--out", "ds", "--task-memory", "-5"], "--task-memory"),
    (["batch", "cylinder", "--out", "ds", "--budget", "0"], "--budget"),
    (["batch", "cylinder", "--out", "ds", "--scale", "-1"], "scale"),
    (["batch", "cylinder", "--out", "ds", "--mass", "1", "--density", "2"], "either a mass"),
    (["batch", "cylinder", "--out", "ds", "--seeds", "x"], "--seeds"),
]


def flag_cases() -> list[Case]:
    return [
        Case(f"flags-{i}-{'-'.join(args[:2])}", lambda d, a=args: list(a), says)
        for i, (args, says) in enumerate(_FLAG_CASES)
    ]


CASES = [*mesh_cases(), *toml_cases(), *grasp_file_cases(), *checkpoint_cases(), *flag_cases()]


def test_there_are_enough_cases_and_every_name_is_unique():
    assert len(CASES) >= 200
    assert len({c.name for c in CASES}) == len(CASES)


# -- running them ------------------------------------------------------------------------


def _snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every path under `folder` with its contents (None for a folder)."""
    return {
        str(p.relative_to(folder)): None if p.is_dir() else p.read_bytes()
        for p in sorted(folder.rglob("*"))
    }


def _check(case: Case, code: int, stderr: str, before: dict, after: dict) -> None:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert code == case.code, (case.name, code, stderr)
    assert "Traceback" not in stderr, (case.name, stderr)
    assert len(lines) == 1, (case.name, stderr)
    assert lines[0].startswith(f"grasp-rl: {case.level}: "), (case.name, lines[0])
    assert case.says in lines[0], (case.name, lines[0])
    assert after == before, (case.name, set(after) ^ set(before))


def _status_mb(key: str) -> float:
    """A memory figure of this process from /proc (``VmRSS``, ``VmHWM``: its peak), MB."""
    line = next(x for x in STATUS.read_text().splitlines() if x.startswith(f"{key}:"))
    return int(line.split()[1]) / 1024


def _reset_peak() -> None:
    """Start the peak (``VmHWM``) afresh from the memory in use now (Linux 4.0 and later)."""
    Path("/proc/self/clear_refs").write_text("5")


@pytest.fixture
def case_dir(tmp_path, monkeypatch):
    folder = tmp_path / "case"
    folder.mkdir()
    monkeypatch.chdir(folder)  # a run without --out would go to ./runs
    monkeypatch.setenv("GRASP_RL_CACHE", str(folder / "cache"))
    return folder


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_bad_input_gives_one_line_and_changes_nothing(case, case_dir, capsys):
    argv = case.make(case_dir)
    before = _snapshot(case_dir)
    capsys.readouterr()
    if MEASURE:
        _reset_peak()
    in_use = _status_mb("VmRSS") if MEASURE else 0.0
    with warnings.catch_warnings(record=True) as caught, pytest.raises(SystemExit) as exit_:
        warnings.simplefilter("always")  # each would be another stderr line for a user
        main(argv)
    growth = _status_mb("VmHWM") - in_use if MEASURE else 0.0
    captured = capsys.readouterr()
    _check(case, exit_.value.code, captured.err, before, _snapshot(case_dir))
    # ResourceWarnings are hidden from users by Python's default filters, and may come from
    # another test's object collected here.
    shown = [w for w in caught if not issubclass(w.category, ResourceWarning)]
    assert not shown, (case.name, [str(w.message) for w in shown])
    assert growth < CASE_GROWTH_MB, (case.name, growth)


SUBPROCESS_CASES = ["stl-count-lies", "train-huge", "toml-syntax", "checkpoint-random-bytes"]


_MEASURED = """
import atexit, os, sys

def peak():
    with open("/proc/self/status") as status:
        line = next(x for x in status if x.startswith("VmHWM:"))
    with open(os.environ["GRASP_RL_TEST_PEAK"], "w") as out:
        out.write(line.split()[1])

atexit.register(peak)
from grasp_rl.cli import main
main(sys.argv[1:])
"""
"""`grasp-rl ARGS` that writes its peak resident memory (KiB) at exit (read from /proc: a
child's own getrusage figure starts from its parent's memory at the fork)."""


def _run_measured(argv: list[str], cwd: Path) -> tuple[int, str, float]:
    """Exit code, stderr and peak resident memory (MB) of `grasp-rl ARGV` as a subprocess."""
    peak_file = cwd.parent / "peak"
    env = {
        **os.environ,
        "GRASP_RL_CACHE": str(cwd / "cache"),
        "GRASP_RL_TEST_PEAK": str(peak_file),
    }
    child = subprocess.run(
        [sys.executable, "-c", _MEASURED, *argv],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        timeout=120,
    )
    return child.returncode, child.stderr, int(peak_file.read_text()) / 1024


@pytest.mark.skipif(not MEASURE, reason="reads the peak memory from /proc (Linux)")
@pytest.mark.parametrize("name", SUBPROCESS_CASES)
def test_bad_input_as_the_user_runs_it(name, case_dir):
    case = next(c for c in CASES if c.name == name)
    argv = case.make(case_dir)
    before = _snapshot(case_dir)
    code, stderr, peak_mb = _run_measured(argv, case_dir)
    _check(case, code, stderr, before, _snapshot(case_dir))
    assert peak_mb < CHILD_PEAK_RSS_MB, (name, peak_mb)
