"""The object flags of `train`, `bench` and `batch` (--scale --mass --density
--keep-orientation --any-size), as `grasp` and `objects show` have them, and `[object]
keep_orientation` / `any_size` in a config file."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
import trimesh

from grasp_rl.cli import main
from grasp_rl.core.errors import GraspRLError
from grasp_rl.graspset import load_h5


@pytest.fixture
def upright_mm_box(tmp_path):
    """An 80 x 60 x 40 mm box in millimetres, standing on its smallest face."""
    path = tmp_path / "part.stl"
    trimesh.creation.box(extents=(40.0, 60.0, 80.0)).export(path)
    return path


def _run(argv: list[str], capsys) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    return exit_.value.code, capsys.readouterr().err


def test_train_takes_the_object_flags_into_its_config(
    tmp_path, upright_mm_box, capsys, monkeypatch
):
    monkeypatch.setenv("GRASP_RL_CACHE", str(tmp_path / "cache"))
    settings = tmp_path / "settings.toml"
    settings.write_text("[object]\ndensity = 800.0\n")  # a mass flag drops the file's density
    out = tmp_path / "run"
    code, err = _run(
        ["train", "--object", str(upright_mm_box), "--scale", "0.001", "--mass", "0.2",
         "--keep-orientation", "--config", str(settings), "--method", "brute-force",
         "--budget", "1", "--out", str(out), "-q", "--no-rerun"],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    saved = tomllib.loads((out / "config.toml").read_text())["object"]
    assert saved["scale"] == 0.001 and saved["mass"] == 0.2 and "density" not in saved
    assert saved["keep_orientation"] is True and saved["any_size"] is False
    grasps = load_h5(out / "grasps.h5")
    assert grasps.mass == 0.2
    mesh = trimesh.load(out / "grasps.obj")
    np.testing.assert_allclose(mesh.extents, [0.04, 0.06, 0.08], atol=1e-9)  # still upright
    code, err = _run(["train", "--object", str(upright_mm_box), "-q", "--no-rerun"], capsys)
    assert code == 2 and "scale = 0.001" in err


def test_a_config_file_may_keep_the_orientation_and_allow_any_size(tmp_path, capsys):
    from grasp_rl.cli.train_cmd import resolve_config

    settings = tmp_path / "settings.toml"
    settings.write_text("[object]\nname = 'part.stl'\nkeep_orientation = true\nany_size = true\n")
    config = resolve_config(settings, {})
    assert config.object.keep_orientation and config.object.any_size
    settings.write_text("[object]\nmass = 0.1\ndensity = 500.0\n")
    with pytest.raises(GraspRLError, match="either a mass or a density"):
        resolve_config(settings, {})


def test_batch_takes_the_object_flags_for_every_object(
    tmp_path, upright_mm_box, capsys, monkeypatch
):
    pytest.importorskip("ray")
    import grasp_rl.batch

    def no_ray(*args, **kwargs):
        raise grasp_rl.batch.BatchError("stopped before Ray")

    monkeypatch.setattr(grasp_rl.batch, "ray_session", no_ray)
    out = tmp_path / "dataset"
    code, err = _run(
        ["batch", str(upright_mm_box), "--out", str(out), "--scale", "0.001", "--density",
         "900", "--keep-orientation", "-q"],
        capsys,
    )  # fmt: skip
    assert code == 2 and "stopped before Ray" in err
    saved = tomllib.loads((out / "config.toml").read_text())["object"]
    assert saved["scale"] == 0.001 and saved["density"] == 900.0
    assert saved["keep_orientation"] is True
