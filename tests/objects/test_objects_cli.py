"""`grasp-rl objects`: the table, its JSON form, `objects show`, and one-line user errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest
import trimesh
from typer.testing import CliRunner

from grasp_rl.cli import app
from grasp_rl.objects import DEFAULT_DENSITY, builtin_info, builtin_names

runner = CliRunner()


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GRASP_RL_CACHE", str(tmp_path / "cache"))


def test_objects_table_lists_every_builtin_with_its_mass_and_parts():
    result = runner.invoke(app, ["objects"])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0].split()[:2] == ["name", "size"]
    assert len(lines) == 1 + len(builtin_names())
    for name, line in zip(builtin_names(), lines[1:], strict=True):
        info = builtin_info(name)
        cells = line.split()
        assert cells[0] == name
        sizes = [float(x) for x in " ".join(cells[1:6]).split(" x ")]
        assert sizes == pytest.approx([100 * e for e in info.extents], abs=0.051)
        assert float(cells[6]) == pytest.approx(info.mass, abs=5e-4)
        assert int(cells[8]) == len(info.parts)
        assert info.description in line


def test_objects_json_round_trips_the_metadata():
    result = runner.invoke(app, ["objects", "--json"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert [r["name"] for r in rows] == list(builtin_names())
    for r in rows:
        info = builtin_info(r["name"])
        assert r["mass_kg"] == info.mass and r["parts"] == len(info.parts)
        assert r["extents_cm"] == pytest.approx([100 * e for e in info.extents], abs=0.006)


def test_objects_show_loads_a_user_mesh(tmp_path):
    path = tmp_path / "block.stl"
    trimesh.creation.box([0.02, 0.03, 0.05]).export(path)
    result = runner.invoke(app, ["objects", "show", str(path), "--json"])
    assert result.exit_code == 0, result.output
    info = json.loads(result.output)
    assert info["mass_kg"] == pytest.approx(DEFAULT_DENSITY * 0.02 * 0.03 * 0.05, rel=1e-5)
    assert sorted(info["extents_cm"]) == pytest.approx([2.0, 3.0, 5.0], abs=1e-4)
    assert info["extents_cm"][2] == pytest.approx(2.0, abs=1e-4)  # lying on its largest face
    assert info["parts"] == 1 and info["watertight"] is True


def _grasp_rl() -> list[str]:
    exe = shutil.which("grasp-rl")
    return [exe] if exe else [sys.executable, "-c", "from grasp_rl.cli import main; main()"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["objects", "show", "teapot"], "unknown object 'teapot'; built-ins are mug"),
        (["objects", "show", "missing.stl"], "mesh file not found"),
        (["objects", "show", "mug", "--mass", "-1"], "mass must be a positive number"),
    ],
)
def test_user_errors_print_one_line_and_exit_2(tmp_path, args, message):
    proc = subprocess.run(
        [*_grasp_rl(), *args], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1
    assert proc.stderr.startswith("grasp-rl: error: ") and message in proc.stderr
    assert proc.stdout == ""
