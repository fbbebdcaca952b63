"""torch is optional: without it, ``--method dqn`` says in one line how to install the extra,
and everything else works (this file runs with and without torch)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import tomli_w
from conftest import assert_one_line_error

from grasp_rl.training import rundir


def coarse_toml(path: Path) -> Path:
    grid = {"position_step": 0.02, "angle_step_deg": 90.0, "spread_levels_deg": [0.0, 90.0, 180.0]}
    path.write_text(tomli_w.dumps({"grid": grid}))
    return path


def test_without_torch_the_method_says_how_to_install_it(tmp_path):
    cfg = coarse_toml(tmp_path / "c.toml")
    out = tmp_path / "run"
    code = (
        "import sys, importlib.abc\n"
        "class NoTorch(importlib.abc.MetaPathFinder):  # as if torch were not installed\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name.split('.')[0] == 'torch':\n"
        "            raise ModuleNotFoundError(f'No module named {{name!r}}')\n"
        "sys.meta_path.insert(0, NoTorch())\n"
        "import grasp_rl, grasp_rl.training.config as c\n"
        "assert c.TrainConfig(method='dqn').dqn.hidden\n"  # the config still loads
        "from grasp_rl.cli import main\n"
        "sys.argv = ['grasp-rl', 'train', '--method', {method!r}, '--object', 'cylinder',"
        f" '--budget', '2', '--config', {str(cfg)!r}, '--out', {str(out)!r}, '-q',"
        " '--no-rerun', '--no-verify']\n"
        "main()\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code.format(method="dqn")], capture_output=True, text=True
    )
    assert_one_line_error(result, 'pip install -e ".[deep]"')
    assert not out.exists()
    result = subprocess.run(  # every other method still runs
        [sys.executable, "-c", code.format(method="td-lambda")], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert json.loads((out / rundir.SUMMARY).read_text())["method"] == "td-lambda"
