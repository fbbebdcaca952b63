"""The three grasp counts (per grasp, physically distinct, GraspIt!'s rule in the order found)
and their place in `grasp-rl export`'s report, verified grasps included."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from grasp_rl.cli import app
from grasp_rl.graspset import Grasp, load_h5, max_radius, n_distinct, n_graspit_distinct, save_h5
from grasp_rl.graspset.counts import found_order, grasp_counts, held_all_six, held_counts
from grasp_rl.objects import load_object
from grasp_rl.training import rundir
from grasp_rl.training.config import ObjectConfig, TrainConfig
from grasp_rl.training.run import start_run

RADIUS = 0.1


def grasp(x: float, trial: int, held: float = float("nan")) -> Grasp:
    transform = np.eye(4)
    transform[0, 3] = x
    hold = None if np.isnan(held) else np.full(6, bool(held))
    return Grasp(
        transform=transform,
        spread=0.0,
        joint_positions=np.zeros(8),
        epsilon=0.1,
        trial=trial,
        object_in_gripper=held,
        hold=hold,
    )


def test_graspits_count_follows_the_order_found_not_the_order_kept():
    """a ~ b ~ c, a and c apart (|dt| / r = 0.15, 0.15, 0.3): found a, b, c keeps a and c; found
    b first (b, a, c), b alone stands for all three."""
    a, b, c = grasp(0.0, trial=2), grasp(0.015, trial=1), grasp(0.03, trial=3)
    assert [g.trial for g in found_order([a, b, c])] == [1, 2, 3]
    assert n_graspit_distinct([a, b, c], RADIUS) == 2  # the order given
    assert grasp_counts([a, b, c], RADIUS).graspit_distinct == 1  # the order found
    counts = grasp_counts([grasp(0.0, 1), grasp(0.019, 2), grasp(0.041, 3)], RADIUS)
    assert (counts.grasps, counts.graspit_distinct) == (3, 2)  # 0.19 and 0.22 from the first
    assert counts.physically_distinct == n_distinct(
        [grasp(0.0, 1), grasp(0.019, 2), grasp(0.041, 3)]
    )
    assert grasp_counts([], RADIUS).as_dict() == {
        "grasps": 0, "physically_distinct": 0, "graspit_distinct": 0,
    }  # fmt: skip


def test_the_held_counts_need_a_verified_grasp_and_count_those_holding_in_all_six():
    assert held_counts([grasp(0.0, 1), grasp(0.1, 2)], RADIUS) is None
    grasps = [grasp(0.0, 1, 1.0), grasp(0.01, 2, 1.0), grasp(0.3, 3, 0.0), grasp(0.6, 4)]
    assert [g.trial for g in held_all_six(grasps)] == [1, 2]
    held = held_counts(grasps, RADIUS)
    assert held is not None and (held.grasps, held.graspit_distinct) == (2, 1)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("surface")
    config = TrainConfig(method="surface", object=ObjectConfig("cylinder"), budget=10, seed=0)
    start_run(config, folder).run(progress=False)
    return folder


def _shown(line: str) -> tuple[int, int, int]:
    found = re.search(r"(\d+) grasps, (\d+) physically distinct, (\d+) by GraspIt!'s rule", line)
    assert found, line
    return tuple(int(v) for v in found.groups())  # type: ignore[return-value]


def test_the_summary_and_the_export_report_the_counts(run_dir, tmp_path):
    grasps = load_h5(run_dir / rundir.GRASPS)
    assert len(grasps) >= 2, "the surface sampler finds grasps on the cylinder"
    obj = load_object("cylinder")
    radius = max_radius(obj.mesh, obj.com)
    expected = grasp_counts(grasps, radius)
    summary = rundir.read_summary(run_dir)
    assert (summary["distinct_grasps"], summary["graspit_distinct_grasps"]) == (
        expected.grasps, expected.graspit_distinct,
    )  # fmt: skip

    result = CliRunner().invoke(app, ["export", str(run_dir), "--out", str(tmp_path / "a.h5")])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert _shown(next(x for x in lines if x.startswith("distinct:"))) == tuple(
        expected.as_dict().values()
    )
    assert not any(x.startswith("holding in all six") for x in lines)

    # verified: the first half holds in all six directions, the rest does not
    half = len(grasps) // 2
    marked = [
        dataclasses.replace(g, object_in_gripper=float(i < half), hold=np.full(6, i < half))
        for i, g in enumerate(grasps)
    ]
    save_h5(grasps.with_grasps(marked), run_dir / rundir.GRASPS)
    result = CliRunner().invoke(app, ["export", str(run_dir), "--out", str(tmp_path / "b.h5")])
    assert result.exit_code == 0, result.output
    held = held_counts(marked, radius)
    assert held is not None and held.grasps == half
    line = next(x for x in result.output.splitlines() if x.startswith("holding in all six"))
    assert _shown(line) == tuple(held.as_dict().values())
