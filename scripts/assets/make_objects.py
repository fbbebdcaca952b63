"""Generate the built-in objects under assets/objects/ from grasp_rl.objects.catalog.

For each built-in: build the watertight mesh, split it into convex parts with CoACD (no
cache), and write `<name>/mesh.stl`, `<name>/part_NN.stl` and an entry in `builtins.json`
(sizes, mass, friction, description, the decomposition parameters). Prints, per object, its
size, volume, part count and how long CoACD took.

    python scripts/assets/make_objects.py [--only mug --only phone] [--out assets/objects]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import trimesh

from grasp_rl.core.paths import OBJECTS_DIR
from grasp_rl.objects.catalog import BUILTINS
from grasp_rl.objects.decompose import convex_parts


def _write_stl(mesh: trimesh.Trimesh, path: Path) -> trimesh.Trimesh:
    """Write a binary STL and return the mesh as read back (float32 vertices, merged)."""
    path.write_bytes(mesh.export(file_type="stl"))
    return trimesh.load(str(path), force="mesh")


def make(spec, out: Path) -> dict:
    mesh = spec.make()
    if not mesh.is_volume:
        raise RuntimeError(f"{spec.name}: the generated mesh is not a closed volume")
    t0 = time.perf_counter()
    parts = convex_parts(mesh, spec.decomposition, use_cache=False)
    coacd_s = time.perf_counter() - t0

    folder = out / spec.name
    folder.mkdir(parents=True, exist_ok=True)
    for stale in folder.glob("*.stl"):
        stale.unlink()
    shipped = _write_stl(mesh, folder / "mesh.stl")
    if not shipped.is_volume:
        raise RuntimeError(f"{spec.name}: the mesh is not closed after writing it as STL")
    part_files = []
    for i, part in enumerate(parts):
        _write_stl(part, folder / f"part_{i:02d}.stl")
        part_files.append(f"{spec.name}/part_{i:02d}.stl")

    volume = float(shipped.volume)
    print(
        f"{spec.name:9s} size {np.round(100 * shipped.extents, 2)} cm  "
        f"volume {1e6 * volume:7.1f} cm^3  density {spec.mass / volume:7.1f} kg/m^3  "
        f"faces {len(shipped.faces):5d}  parts {len(parts):2d}  coacd {coacd_s:5.2f} s"
    )
    return {
        "name": spec.name,
        "description": spec.description,
        "mass": spec.mass,
        "friction": spec.friction,
        "extents": [round(float(x), 6) for x in shipped.extents],
        "volume": volume,
        "density": spec.mass / volume,
        "mesh": f"{spec.name}/mesh.stl",
        "parts": part_files,
        "decomposition": asdict(spec.decomposition),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OBJECTS_DIR, help="output folder")
    parser.add_argument("--only", action="append", help="regenerate only these (repeatable)")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    meta_path = args.out / "builtins.json"
    old = {}
    if args.only and meta_path.is_file():
        old = {e["name"]: e for e in json.loads(meta_path.read_text())["objects"]}
    entries = []
    for spec in BUILTINS:
        if args.only and spec.name not in args.only:
            entries.append(old[spec.name])
            continue
        entries.append(make(spec, args.out))
    meta = {
        "format": 1,
        "generator": "scripts/assets/make_objects.py",
        "units": "metres, kilograms; meshes in the object frame (origin at the centre of the "
        "bottom face, z up, resting on z = 0)",
        "objects": entries,
    }
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    print(f"wrote {meta_path}")


if __name__ == "__main__":
    main()
