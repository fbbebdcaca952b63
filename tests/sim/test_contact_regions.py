"""Contact regions from the geometry (`ExecutorSettings(contact_model="regions")`): the same
cylinder built in and loaded from an OBJ gives the same ε, region points lie on the object's
surface within the depth of their link's face, a link's force is shared among its points, and
the default stays MuJoCo's reported points."""

from __future__ import annotations

import dataclasses
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from grasp_rl.objects import load_object
from grasp_rl.search.evaluation import score_outcome
from grasp_rl.sim.contacts import contact_regions, hand_object_contacts
from grasp_rl.sim.executor import ExecutorSettings, GraspExecutor, pose_from_rpy

POWER_GRASP = pose_from_rpy([-0.09, 0.0, 0.06], [0.0, math.pi / 2, 0.0])
REGIONS = ExecutorSettings(contact_model="regions")


@pytest.fixture(scope="module")
def cylinders():
    builtin = load_object("cylinder")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "cylinder.obj"
        builtin.mesh.export(path)
        exported = load_object(
            path, mass=builtin.mass, friction=builtin.friction, keep_orientation=True
        )
    return builtin, exported


def epsilon(obj, settings: ExecutorSettings) -> float:
    outcome = GraspExecutor(obj, settings=settings).execute(POWER_GRASP, 0.0)
    return score_outcome(outcome, obj)[1]["epsilon"]


def test_builtin_and_obj_cylinder_power_grasps_agree_within_5_percent(cylinders):
    """Measured 0.3 % apart on one machine and 4.7 % on another: the closing amplifies the
    geometries' rounding differences (docs/gws.md), so the bound leaves room for that."""
    builtin, exported = cylinders
    a, b = epsilon(builtin, REGIONS), epsilon(exported, REGIONS)
    assert a > 0.1
    assert abs(b / a - 1) < 0.05, (a, b)


@pytest.fixture(scope="module")
def closed(cylinders):
    """An executor left in the closed state of the built-in cylinder's power grasp."""
    executor = GraspExecutor(cylinders[0])
    executor.execute(POWER_GRASP, 0.0)
    return executor


def regions_of(executor, **kwargs):
    m, d, idx = executor.model, executor.data, executor.index
    return contact_regions(
        m, d, idx.hand_geoms, idx.object_geoms, idx.object_body, **kwargs
    ), hand_object_contacts(m, d, idx.hand_geoms, idx.object_geoms, idx.object_body)


def test_region_points_lie_on_the_surface_within_the_depth_of_their_face(closed):
    regions, reported = regions_of(closed)
    assert len(regions) > 2 * len(reported)
    m, d = closed.model, closed.data
    depth = 5e-4
    mean_reported = {}
    for c in reported:
        mean_reported[c.link] = mean_reported.get(c.link, 0.0) + c.normal
    for c in regions:
        assert np.isclose(np.linalg.norm(c.normal), 1.0)
        # Into the object, along what MuJoCo reported for the link.
        towards = mean_reported[c.link] / np.linalg.norm(mean_reported[c.link])
        assert np.dot(c.normal, towards) > math.cos(math.radians(30)), c
        radial = math.hypot(c.position[0], c.position[1])
        if radial > 0.03 and 1e-3 < c.position[2] < 0.12 - 1e-3:  # on the side
            assert np.dot(c.normal, -np.array([c.position[0], c.position[1], 0.0])) > 0, c
        # On the 64-sided mesh: between a facet's middle and its corners, or on a cap.
        on_side = 0.035 * math.cos(math.pi / 64) - 1e-9 <= radial <= 0.035 + 1e-9
        on_cap = min(abs(c.position[2]), abs(c.position[2] - 0.12)) < 1e-9
        assert on_side or on_cap, c
        # Within `depth` beyond a collision box of its link (or inside it: pressed in).
        body = m.body(c.link).id
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body and m.geom_group[g] == 3]
        point = (
            d.xmat[closed.index.object_body].reshape(3, 3) @ c.position
            + d.xpos[closed.index.object_body]
        )
        gaps = []
        for g in geoms:
            axes, size = d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
            local = axes.T @ (point - d.geom_xpos[g])
            if np.all(np.abs(local) <= size + depth + 1e-9):
                gaps.append(np.max(np.abs(local) - size))
        assert gaps and max(gaps) <= depth + 1e-9, (c.link, gaps)


def test_each_link_keeps_its_reported_force_and_one_normal_per_face(closed):
    regions, reported = regions_of(closed)
    for link in {c.link for c in reported}:
        before = sum(c.force for c in reported if c.link == link)
        after = sum(c.force for c in regions if c.link == link)
        assert after == pytest.approx(before, rel=1e-12, abs=1e-12)
    # A link that got a region (more points than reported) has one normal per touching box.
    m = closed.model
    for link in {c.link for c in regions}:
        points = [c for c in regions if c.link == link]
        if len(points) <= sum(c.link == link for c in reported):
            continue
        normals = {tuple(np.round(c.normal, 12)) for c in points}
        boxes = sum(
            1
            for g in range(m.ngeom)
            if m.geom_bodyid[g] == m.body(link).id and m.geom_group[g] == 3
        )
        assert len(normals) <= boxes, (link, len(normals), boxes)


def test_a_larger_depth_finds_more_of_each_face_and_zero_depth_fewer(closed):
    shallow, _ = regions_of(closed, depth=0.0)
    default, _ = regions_of(closed)
    deep, _ = regions_of(closed, depth=2e-3)
    assert len(shallow) <= len(default) <= len(deep)
    assert len(shallow) < len(deep)


def test_the_default_is_mujocos_reported_points(cylinders, closed):
    assert ExecutorSettings().contact_model == "reported"
    outcome = GraspExecutor(cylinders[0]).execute(POWER_GRASP, 0.0)
    _, reported = regions_of(closed)
    assert outcome.contacts == reported


def test_bad_region_settings_are_refused():
    with pytest.raises(ValueError, match="contact_model"):
        dataclasses.replace(REGIONS, contact_model="corners")
    with pytest.raises(ValueError, match="region_depth"):
        dataclasses.replace(REGIONS, region_depth=-1.0)


def test_no_contact_no_region(cylinders):
    executor = GraspExecutor(cylinders[0], settings=REGIONS)
    away = POWER_GRASP.copy()
    away[:3, 3] += [-0.5, 0.0, 0.0]
    outcome = executor.execute(away, 0.0)
    assert outcome.contacts == ()
