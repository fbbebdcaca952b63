"""The replay of a grasp set, read back with Rerun's own reader: framed cameras, the set at a
glance coloured by the stored verification, the grasp in motion ending as verified, opening
at a given grasp. The grasps are real ones on the cylinder, executed and verified here."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import assert_one_line_error
from grasp_sets import CYLINDER_GRASPS, grasp_file
from scipy.spatial.transform import Rotation

from grasp_rl.graspset import load_h5, max_radius, n_graspit_distinct
from grasp_rl.objects import load_object
from grasp_rl.sim.executor import pose_from_rpy
from grasp_rl.sim.hold import HoldSettings
from grasp_rl.verify.verifier import GraspVerifier
from grasp_rl.viz import framing, paths, style
from grasp_rl.viz.motion import record_motion
from grasp_rl.viz.replay import ReplayError, grasp_card, graspit_clusters, write_replay
from grasp_rl.viz.rerun_log import read_recording, read_rows


def pose_of(row: dict, path: str = "Transform3D") -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(row[f"{path}:quaternion"][0]).as_matrix()
    out[:3, 3] = row[f"{path}:translation"][0]
    return out


def rgb(packed: int) -> tuple[int, int, int]:
    """Rerun's packed 0xRRGGBBAA colour as (r, g, b)."""
    return (packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255


@pytest.fixture(scope="module")
def grasps(tmp_path_factory):
    """Side (held in all six), some (lost along -x), dropped, and an unverified copy of the
    side grasp 1 cm higher; best ε first."""
    path = grasp_file(tmp_path_factory.mktemp("set"), "cylinder", CYLINDER_GRASPS, unverified=True)
    return load_h5(path)


@pytest.fixture(scope="module")
def replay(grasps, tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "replay.rrd"
    summary = write_replay(grasps, out, motion=4)
    return out, summary, grasps.sorted_by_epsilon().grasps


def test_the_fixture_has_every_verification_class(replay):
    _, _, ranked = replay
    kinds = [style.verification_class(g.hold, g.object_in_gripper) for g in ranked]
    assert sorted(kinds) == ["dropped", "held", "some", "unverified"]
    assert read_recording(replay[0]).entities["/" + paths.CAMERA].static  # the pinhole


def test_one_camera_per_grasp_looks_at_its_contacts_from_the_fingers_side(replay, grasps):
    out, _, ranked = replay
    rows = read_rows(out, paths.CAMERA)
    assert [r["grasp"] for r in rows] == list(range(1, len(ranked) + 1))
    bounds = grasps.load_mesh().bounds
    hull = grasps.load_mesh().convex_hull.vertices  # the object stays in view
    for row, g in zip(rows, ranked, strict=True):
        cam = pose_of(row)
        eye, forward = cam[:3, 3], cam[:3, 2]
        centroid = g.contacts.positions.mean(axis=0)
        to_target = centroid - eye
        # the optical axis passes through the contact centroid
        assert np.linalg.norm(np.cross(forward, to_target)) < 1e-5 * np.linalg.norm(to_target)
        assert forward @ to_target > 0
        # perpendicular to the approach (within the tilt): neither palm nor object between
        d = -forward
        assert abs(d @ g.transform[:3, 2]) <= math.sin(framing.MAX_TILT) + 1e-6
        assert eye[2] > bounds[1, 2] * 0.5 and d[2] > 0  # above the table, looking down
        # the object lies within the vertical field of view, and fills a good part of it
        angles = np.arccos((hull - eye) @ forward / np.linalg.norm(hull - eye, axis=1))
        assert angles.max() == pytest.approx(framing.FILL * framing.FOV_Y / 2)  # as near as it can
        # the view's up is the world's
        assert cam[:3, 1] @ [0, 0, 1] < 0  # the camera's "down" points down


def test_the_side_grasp_camera_is_the_analytic_one():
    # Ry(90°): palm z (approach) = +x, palm x = -z, palm y = y. In the plane y-z the rule
    # prefers ±palm x under 70° elevation: φ = 160°, so the eye lies along (0, sin 20°, cos 20°).
    pose = pose_from_rpy([-0.09, 0.0, 0.07], np.radians([0, 90, 0]))
    points = np.array([[-0.035, 0.0, 0.07], [0.0, 0.035, 0.06], [0.0, -0.035, 0.06]])
    box = [[-0.035, -0.035, 0], [0.035, 0.035, 0.12]]
    cam = framing.grasp_camera(pose, points, box)
    d = (cam.eye - cam.target) / np.linalg.norm(cam.eye - cam.target)
    np.testing.assert_allclose(
        d, [0.0, math.sin(math.radians(20)), math.cos(math.radians(20))], atol=1e-9
    )
    np.testing.assert_allclose(cam.target, points.mean(axis=0))
    # from above (palm z = -z) no direction of the plane rises: it tilts 25° back over the palm
    top = pose_from_rpy([0.0, 0.0, 0.2], np.radians([180, 0, 0]))
    cam = framing.grasp_camera(top, points, box)
    d = (cam.eye - cam.target) / np.linalg.norm(cam.eye - cam.target)
    np.testing.assert_allclose(
        d, [math.cos(math.radians(25)), 0.0, math.sin(math.radians(25))], atol=1e-9
    )


def test_marker_colours_equal_the_stored_verification(replay, grasps):
    out, _, ranked = replay
    kinds = [style.verification_class(g.hold, g.object_in_gripper) for g in ranked]
    expected = [style.VERIFICATION_COLORS[k] for k in kinds]
    (markers,) = read_rows(out, paths.OVERVIEW_VERIFICATION, static=True)
    colours = [rgb(c) for c in markers["LineStrips3D:colors"]]
    assert colours == [c for c in expected for _ in range(2)]  # stem and bar of each grasp
    # each marker sits at its grasp: the stem ends at the palm origin
    ends = np.array([s[-1] for s in markers["LineStrips3D:strips"][::2]])
    np.testing.assert_allclose(ends, [g.position for g in ranked], atol=1e-6)
    # by ε: the best grasp is the top of the colour scale
    (by_eps,) = read_rows(out, paths.OVERVIEW_EPSILON, static=True)
    assert rgb(by_eps["LineStrips3D:colors"][0]) == (253, 231, 37)
    # one marker per GraspIt! cluster; the unverified copy 1 cm above the side grasp is one
    mesh = grasps.load_mesh()
    radius = max_radius(mesh, grasps.com)
    (distinct,) = read_rows(out, paths.OVERVIEW_DISTINCT, static=True)
    n = n_graspit_distinct(np.stack([g.transform for g in ranked]), radius)
    assert len(distinct["LineStrips3D:strips"]) == 2 * n == 2 * (len(ranked) - 1)
    # ε by rank: one series per class holding exactly that class's ranks
    for kind in style.VERIFICATION_COLORS:
        ranks = [r for r, k in enumerate(kinds, start=1) if k == kind]
        rows = read_rows(out, paths.grasp_epsilon(kind))
        assert [row["grasp"] for row in rows] == ranks
        look = read_rows(out, paths.grasp_epsilon(kind), static=True)
        assert rgb(look[0]["SeriesPoints:colors"][0]) == style.VERIFICATION_COLORS[kind]
    labels = read_rows(out, paths.LABEL)
    assert [rgb(r["Points3D:colors"][0]) for r in labels] == expected
    # the pull arrows: green where held, red where lost, none unverified
    for row, g in zip(read_rows(out, paths.PULLS), ranked, strict=True):
        got = [rgb(c) for c in row["Arrows3D:colors"] or []]
        want = [] if g.hold is None else [style.HELD_ALL if h else style.DROPPED for h in g.hold]
        assert got == want


def test_the_card_puts_the_verification_first(replay):
    out, _, ranked = replay
    cards = [r["TextDocument:text"][0] for r in read_rows(out, paths.GRASP_CARD) if "grasp" in r]
    some = next(i for i, g in enumerate(ranked) if g.hold is not None and 0 < g.hold.sum() < 6)
    head = cards[some].splitlines()
    assert "held in some directions" in head[0]
    lost = [
        d
        for d, h in zip(("+x", "-x", "+y", "-y", "+z", "-z"), ranked[some].hold, strict=True)
        if not h
    ]
    cells = head[4].split("|")[2:-1]
    assert [
        d for d, c in zip(("+x", "-x", "+y", "-y", "+z", "-z"), cells, strict=True) if "LOST" in c
    ] == lost
    assert head[2].startswith("| pull |")  # the verification right under the heading
    copy = next(i for i, g in enumerate(ranked) if g.hold is None)
    assert "**Same grasp (GraspIt!)** as #1" in cards[copy]
    assert grasp_card(1, 1, ranked[0]).startswith("## #1 of 1: held in all 6 directions")


def test_graspit_clusters_follow_the_greedy_rule():
    base = np.repeat(np.eye(4)[None], 4, axis=0)
    base[1, 0, 3] = 0.01  # near 0
    base[2, 0, 3] = 0.5  # far
    base[3, :3, :3] = Rotation.from_euler("z", 80, degrees=True).as_matrix()  # turned: apart
    np.testing.assert_array_equal(graspit_clusters(base, 0.1), [0, 0, 2, 3])


def test_recording_motion_leaves_the_verification_as_it_was(grasps):
    obj = load_object("cylinder")
    verifier = GraspVerifier(obj)
    g = grasps.sorted_by_epsilon().grasps[1]
    plain = verifier.verify(g.transform, g.spread)
    motion = record_motion(verifier, g)
    recorded = motion.verification
    assert recorded.steps == plain.steps and recorded.epsilon == plain.epsilon
    np.testing.assert_array_equal(recorded.hold, plain.hold)
    np.testing.assert_array_equal(recorded.hold_displacement, plain.hold_displacement)
    assert verifier.executor.recorder is None
    assert np.all(np.diff(motion.ticks) > 0)
    phases = [p for p, _, _ in motion.segments()]
    assert phases[:2] == ["approach", "place"] and phases[-6:] == [f"hold {k}" for k in range(6)]
    assert phases.count("close") == 1  # the hold test's second closing is left out
    # the hold test's displacement is the largest one the recorded frames show
    rel = motion.object_in_palm()
    for phase, a, b in motion.segments():
        if phase.startswith("hold"):
            k = int(phase.split()[1])
            worst = np.max(np.linalg.norm(rel[a:b] - rel[a], axis=1))
            assert worst == pytest.approx(plain.hold_displacement[k], abs=1e-9)


def test_the_motion_timeline_ends_as_verified(replay):
    out, summary, ranked = replay
    assert summary.motions == 4
    cards = read_rows(out, paths.MOTION_CARD)
    palms = {r["motion"]: pose_of(r) for r in read_rows(out, paths.MOTION_HAND)}
    parts = {r["motion"]: r["Scalars:scalars"][0] for r in read_rows(out, paths.MOTION_PARTS)}
    objects = {r["motion"]: pose_of(r) for r in read_rows(out, paths.MOTION_OBJECT)}
    ticks = np.array(sorted(objects))
    starts = {}  # (rank, phase) -> first tick
    for row in cards:
        text = row["TextDocument:text"][0]
        rank = int(text.split("**")[1].removeprefix("#"))
        phase = "lift" if "lift test" in text else text.split("hold test ")[-1].split(" ")[0]
        if "lift test" in text or "hold test" in text:
            starts.setdefault((rank, phase), row["motion"])
    tolerance = HoldSettings().tolerance
    verified = [(rank, g) for rank, g in enumerate(ranked, start=1) if g.hold is not None]
    assert len(verified) == 3
    for rank, g in verified:
        for k, direction in enumerate(("+x", "-x", "+y", "-y", "+z", "-z")):
            first = starts[(rank, direction)]
            later = [r["motion"] for r in cards if r["motion"] > first]  # the next phase
            end = min(later) if later else ticks.max() + 1
            seg = ticks[(ticks >= first) & (ticks < end)]
            rel = np.array([np.linalg.inv(palms[t]) @ objects[t][:, 3] for t in seg])[:, :3]
            moved = np.linalg.norm(rel - rel[0], axis=1)
            # held: it stayed within the tolerance and two parts of the hand still touch it
            # at the end; lost: it left by the tolerance, or the hand lost its hold on it
            kept = moved.max() < tolerance and parts[seg[-1]] >= HoldSettings().min_parts
            assert kept == bool(g.hold[k]), (rank, direction, moved.max(), parts[seg[-1]])
        lift = ticks[(ticks >= starts[(rank, "lift")]) & (ticks < starts[(rank, "+x")])]
        risen = objects[lift[-1]][2, 3] - objects[lift[0]][2, 3]
        assert (risen > 0.05) == bool(g.lift_ok), (rank, risen)


def test_the_replay_opens_at_a_given_grasp(grasps, tmp_path):
    out = tmp_path / "at.rrd"
    write_replay(grasps, out, at=3)
    ranked = grasps.sorted_by_epsilon().grasps
    hand = read_rows(out, paths.HAND)
    assert [r["grasp"] for r in hand] == list(range(0, len(ranked) + 1))
    np.testing.assert_allclose(pose_of(hand[0]), ranked[2].transform, atol=1e-6)
    card = read_rows(out, paths.GRASP_CARD)[0]
    assert card["grasp"] == 0 and "Opened at #3" in card["TextDocument:text"][0]
    with pytest.raises(ReplayError, match="within 1..4"):
        write_replay(grasps, tmp_path / "bad.rrd", at=5)


def test_replay_flags_are_checked(grasps, cli, tmp_path):
    assert_one_line_error(
        cli("replay", grasps.path, "--grasp", "9", "--save", tmp_path / "a.rrd"),
        "--grasp must lie within 1..4",
    )
    assert_one_line_error(cli("replay", grasps.path, "--show-motion"), "--show-motion needs")
