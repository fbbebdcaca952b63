"""Robust quality under pose noise (`RobustSettings`, `GraspVerifier.robust_quality`) and its
fields in grasp files: noise-free robust ε equals ε, the noise is seeded by the grasp, the
fields round-trip through HDF5 and JSON and survive `grasp-rl export` and its filters."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import grasp_rl

from grasp_rl.graspset import (
    Contacts,
    Grasp,
    GraspSet,
    export_grasp_set,
    load_h5,
    load_json,
    save_h5,
    save_json,
)
from grasp_rl.sim.executor import pose_from_rpy
from grasp_rl.verify.verifier import GraspVerifier, RobustSettings, VerifySettings

# The side power grasp of tests/sim/test_executor.py: palm 9 cm from the axis, facing it.
POWER_GRASP = pose_from_rpy([-0.09, 0.0, 0.06], [0.0, math.pi / 2, 0.0])


def test_noise_free_robust_epsilon_equals_epsilon(cylinder):
    still = RobustSettings(samples=3, sigma_position=0.0, sigma_angle=0.0)
    verifier = GraspVerifier(cylinder, VerifySettings(robust=still))
    result = verifier.verify_robust(POWER_GRASP, 0.0)
    assert math.isnan(verifier.verify(POWER_GRASP, 0.0).robust_epsilon)
    assert result.epsilon > 0.2  # the power grasp (docs/design.md): ε ≈ 0.30
    # equal up to rounding (1 ulp apart on some machines)
    assert math.isclose(result.robust_epsilon, result.epsilon, rel_tol=1e-9)
    assert result.p_force_closure == 1.0
    # A pose off the object: every sample misses, so nothing has force closure.
    far = pose_from_rpy([-0.5, 0.0, 0.06], [0.0, math.pi / 2, 0.0])
    assert verifier.robust_quality(far, 0.0)[:2] == (0.0, 0.0)


def test_noisy_samples_are_rigid_seeded_by_the_grasp_and_of_the_given_spread():
    settings = RobustSettings(samples=4000, sigma_position=0.002, sigma_angle=math.radians(2))
    poses = settings.poses(POWER_GRASP)
    assert poses.shape == (4000, 4, 4)
    rot = poses[:, :3, :3]
    assert np.allclose(np.einsum("nji,njk->nik", rot, rot), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(rot), 1.0)
    shifts = poses[:, :3, 3] - POWER_GRASP[:3, 3]
    assert np.allclose(shifts.std(axis=0), 0.002, rtol=0.05)
    assert np.allclose(shifts.mean(axis=0), 0.0, atol=3e-4)
    # The rotation noise: angle of R' R^T has the χ(3) spread of a (σ, σ, σ) rotation vector.
    rel = np.einsum("nij,kj->nik", rot, POWER_GRASP[:3, :3])
    angles = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert np.sqrt(np.mean(angles**2)) == pytest.approx(math.radians(2) * math.sqrt(3), rel=0.05)
    # The same grasp and seed give the same noise; another grasp or seed other noise.
    assert np.array_equal(settings.poses(POWER_GRASP.copy()), poses)
    moved = POWER_GRASP.copy()
    moved[0, 3] += 1e-3
    assert not np.allclose(settings.poses(moved)[:, :3, :3], rot)
    assert not np.allclose(dataclasses.replace(settings, seed=1).poses(POWER_GRASP), poses)
    with pytest.raises(ValueError):
        RobustSettings(samples=-1)


def _grasp(robust: float, p_closure: float, epsilon: float = 0.2) -> Grasp:
    contacts = Contacts(np.eye(3), -np.eye(3), np.ones(3), ("f1_dist", "f2_dist", "f3_dist"))
    return Grasp(
        transform=POWER_GRASP,
        spread=0.0,
        joint_positions=np.zeros(8),
        contacts=contacts,
        epsilon=epsilon,
        robust_epsilon=robust,
        p_force_closure=p_closure,
    )


def test_p_force_closure_must_be_a_probability():
    with pytest.raises(ValueError, match="p_force_closure"):
        _grasp(0.1, 1.5)
    with pytest.raises(ValueError, match="robust_epsilon"):
        _grasp(math.inf, 0.5)


@pytest.fixture
def grasp_set(cylinder) -> GraspSet:
    grasps = [_grasp(0.15, 0.9, 0.3), _grasp(0.05, 0.4, 0.25), _grasp(math.nan, math.nan, 0.2)]
    return GraspSet.from_object(cylinder, grasps=grasps)


def _robust(gs: GraspSet) -> list[tuple[float, float]]:
    return [(g.robust_epsilon, g.p_force_closure) for g in gs]


def test_robust_fields_round_trip_through_hdf5_and_json(grasp_set, tmp_path):
    expected = _robust(grasp_set)
    for loaded in (
        load_h5(save_h5(grasp_set, tmp_path / "g.h5")),
        load_json(save_json(grasp_set, tmp_path / "g.json")),
    ):
        got = _robust(loaded)
        assert got[:2] == expected[:2]
        assert all(math.isnan(v) for v in got[2])


def test_robust_fields_survive_export_and_filter_it(grasp_set, cylinder, tmp_path):
    source = export_grasp_set(grasp_set, tmp_path / "src.h5", cylinder.mesh)
    out = tmp_path / "out.json"
    code, stdout, err = grasp_rl("export", source.path, "--out", out)
    assert code == 0, err
    assert _robust(load_json(out))[:2] == _robust(grasp_set)[:2]
    assert "unverified: 3 of the 3 exported grasps" in stdout
    for flag, value, kept in (
        ("--min-robust-epsilon", 0.1, 1),
        ("--min-robust-epsilon", 0.0, 2),  # NaN (not computed) never passes
        ("--min-p-force-closure", 0.4, 2),
        ("--min-p-force-closure", 0.95, 0),
    ):
        dest = tmp_path / f"{flag}-{value}.h5"
        code, stdout, err = grasp_rl("export", source.path, "--out", dest, flag, value)
        if kept == 0:
            assert code == 3 and "passes the filters" in err, err
            continue
        assert code == 0, err
        assert len(load_h5(dest)) == kept
        assert f"exported {kept} of 3 grasps" in stdout
