import math

import numpy as np
import pytest

from grasp_rl.core.errors import ConfigError
from grasp_rl.core.pose import is_rigid
from grasp_rl.search.grid import ALL_ACTIONS, GRASP, Grid, GridConfig

BOUNDS = np.array([[-0.04, -0.04, 0.0], [0.04, 0.04, 0.1]])


def grid(**kwargs) -> Grid:
    return Grid.around(GridConfig(**kwargs), BOUNDS)


@pytest.mark.parametrize("step", [90.0, 45.0, 30.0])
def test_canonical_cells_are_distinct_poses(step):
    g = grid(angle_step_deg=step)
    rotations = [g.rotation((0, 0, 0, *o, 0)) for o in g.orientations()]
    keys = {tuple(np.round(r, 6).ravel() + 0.0) for r in rotations}
    assert len(keys) == len(rotations)
    if step == 90.0:
        assert len(rotations) == 24  # the rotation group of the cube


def test_canonical_form_keeps_the_pose():
    g = grid(angle_step_deg=45.0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        cell = (
            0,
            0,
            0,
            int(rng.integers(-8, 9)),
            int(rng.choice([-2, 2])),
            int(rng.integers(-8, 9)),
            0,
        )
        assert np.allclose(g.rotation(cell), g.rotation(g.canonical(cell)), atol=1e-12)


def test_cell_count_is_positions_times_orientations_times_spreads():
    g = grid(position_step=0.02, workspace_margin=0.04)
    # x, y in [-0.08, 0.08] -> 9 values; z in [0, 0.14] -> 8 values
    assert g.n_positions() == 9 * 9 * 8
    assert g.n_cells() == 9 * 9 * 8 * 24 * 3
    assert sum(1 for _ in g.cells()) == g.n_cells()


def test_translations_follow_the_hand_axes():
    g = grid()
    # palm rotated by pitch +90: its z axis points along +x of the object
    cell = (0, 0, 2, 0, 1, 0, 0)
    assert np.allclose(g.rotation(cell)[:, 2], [1, 0, 0], atol=1e-12)
    assert g.move(cell, "+z") == (1, 0, 2, 0, 1, 0, 0)
    assert g.move(cell, "-z") == (-1, 0, 2, 0, 1, 0, 0)
    # its x axis points down, -z of the object
    assert g.move(cell, "+x") == (0, 0, 1, 0, 1, 0, 0)


def test_moves_are_invertible_and_leave_no_workspace():
    g = grid(angle_step_deg=90.0)
    rng = np.random.default_rng(1)
    cells = list(g.cells())
    inverse = {a: ("-" if a[0] == "+" else "+") + a[1:] for a in ALL_ACTIONS if a != GRASP}
    for idx in rng.choice(len(cells), 300, replace=False):
        cell = cells[idx]
        for action, back in inverse.items():
            new = g.move(cell, action)
            if new is None:
                continue
            assert g.contains(new) and g.canonical(new) == new
            if action[1:] in ("x", "y", "z", "spread"):
                assert g.move(new, back) == cell
    # at the edge of the box, moving out is refused
    edge = (int(g.upper[0]), 0, 2, 0, 1, 0, 0)
    assert g.move(edge, "+z") is None
    assert g.move((0, 0, 0, 0, 0, 0, 0), "-spread") is None


def test_pose_and_nearest_round_trip():
    g = grid(angle_step_deg=45.0, workspace_margin=0.02)
    for cell in list(g.cells())[::97]:
        transform = g.pose(cell)
        assert is_rigid(transform)
        assert g.nearest(transform, g.spread(cell)) == cell


def test_refined_halves_steps():
    cfg = GridConfig(position_step=0.02, angle_step_deg=90.0)
    fine = cfg.refined(0.5)
    assert fine.position_step == pytest.approx(0.01) and fine.angle_step_deg == 45.0
    assert math.isclose(fine.refined(0.5).angle_step_deg, 22.5)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"position_step": 0.0},
        {"angle_step_deg": 40.0},
        {"spread_levels_deg": (90.0, 0.0)},
        {"spread_levels_deg": (0.0, 200.0)},
        {"workspace_margin": -1.0},
    ],
)
def test_bad_grid_configs_are_refused(kwargs):
    with pytest.raises(ConfigError):
        GridConfig(**kwargs)
