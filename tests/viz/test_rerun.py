"""Rerun recordings of training runs and of grasp sets, read back with Rerun's own reader
(`rerun.chunk.RrdReader` and `rerun rrd verify`) and checked against the run they record."""

from __future__ import annotations

import dataclasses
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from grasp_rl.cli import app
from grasp_rl.collision.checker import HandCollisionChecker
from grasp_rl.core.errors import GraspRLError
from grasp_rl.graspset import GraspSet, GraspSetError, export_grasp_set, load_h5
from grasp_rl.gws import tangent_basis
from grasp_rl.objects import load_object
from grasp_rl.search.grid import GridConfig
from grasp_rl.training.agent_run import AgentRun
from grasp_rl.training.config import ObjectConfig, TrainConfig
from grasp_rl.viz import paths, style
from grasp_rl.viz.geometry import HandGeometry, cone_strips, geom_mesh, normal_arrows
from grasp_rl.viz.replay import ReplayError, default_output, load_grasp_set, write_replay
from grasp_rl.viz.rerun_log import read_recording, read_rows
from grasp_rl.viz.training_log import (
    RETURN_WINDOW,
    TrainingLogConfig,
    TrainingLogger,
    outcome_class,
)
from grasp_rl.viz.viewer import rerun_executable

EPISODES = 60
DETAIL_EVERY = 7


def verify(path: Path) -> None:
    result = subprocess.run(
        [str(rerun_executable()), "rrd", "verify", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr


def rgb(packed: int) -> tuple[int, int, int]:
    """Rerun's packed 0xRRGGBBAA colour as (r, g, b)."""
    return (packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255


def pose_of(row: dict) -> np.ndarray:
    """The (4, 4) transform of a Transform3D row read back."""
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(row["Transform3D:quaternion"][0]).as_matrix()
    out[:3, 3] = row["Transform3D:translation"][0]
    return out


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """A short training run on the cylinder with the logger, and every EpisodeRecord."""
    folder = tmp_path_factory.mktemp("run")
    config = dataclasses.replace(
        TrainConfig(),
        method="td-lambda",
        grid=GridConfig(),
        object=ObjectConfig(name="cylinder"),
        episodes=EPISODES,
        seed=1,
    )
    run = AgentRun(config, folder)
    logger = TrainingLogger.for_run(run, config=TrainingLogConfig(detail_every=DETAIL_EVERY))
    records = []

    def hook(r, record):
        records.append(record)
        logger.on_episode(r, record)

    run.on_episode = hook
    run.run(progress=False)
    logger.close()
    assert len(run.grasp_set) >= 2, "the fixture needs grasps to check"
    return run, records, logger


def test_the_training_recording_verifies_and_has_the_layout(logged):
    run, records, logger = logged
    path = run.run_dir / "train.rrd"
    verify(path)
    contents = read_recording(path)
    # the default blueprint travels with the file: the first as the run starts, the last (which
    # the viewer uses) with the counts' axes from 0 to their final values
    assert contents.blueprints == 2
    entities = contents.entities
    for entity in (paths.SEARCH_PATH, paths.SEARCH_END, paths.SEARCH_TRIED, paths.VALUE_CUTOFFS):
        assert "/" + entity in entities
    for static in (paths.TABLE, paths.OBJECT, *map(paths.hand_geom, logger.hand.names)):
        assert entities["/" + static].static
        assert "Mesh3D:vertex_positions" in entities["/" + static].components
    used = {t for e in entities.values() for t in e.indexes}
    assert used == set(paths.TIMELINES)  # no log_time / log_tick, nothing unnamed


def test_every_episode_is_in_the_series_with_its_values(logged):
    run, records, _ = logged
    path = run.run_dir / "train.rrd"
    returns = read_rows(path, paths.EPISODE_RETURN_RAW)
    assert [r["episode"] for r in returns] == list(range(1, EPISODES + 1))
    raw = [rec.episode_return for rec in records]
    np.testing.assert_allclose([r["Scalars:scalars"][0] for r in returns], raw)
    # the curves share the hand's timeline: each row also at the episode's last step
    last_steps = np.cumsum([len(r.path) + (r.evaluation is not None) for r in records]) - 1
    assert [r["step"] for r in returns] == last_steps.tolist()
    mean = [r["Scalars:scalars"][0] for r in read_rows(path, paths.EPISODE_RETURN_MEAN)]
    expected = [np.mean(raw[max(0, i + 1 - RETURN_WINDOW) : i + 1]) for i in range(EPISODES)]
    np.testing.assert_allclose(mean, expected)
    cutoffs = [r["Scalars:scalars"][0] for r in read_rows(path, paths.VALUE_CUTOFFS)]
    assert cutoffs == np.cumsum([r.cutoff is not None for r in records]).tolist()
    eps = read_rows(path, paths.EXPLORATION)
    np.testing.assert_allclose(
        [r["Scalars:scalars"][0] for r in eps], [r.exploration for r in records]
    )
    grasps = [r["Scalars:scalars"][0] for r in read_rows(path, paths.DISTINCT_GRASPS)]
    assert grasps == sorted(grasps) and grasps[-1] == len(run.grasp_set)
    # the running count rises exactly at the episodes that found a new grasp
    rises = [i + 1 for i in range(EPISODES) if grasps[i] > (grasps[i - 1] if i else 0)]
    assert rises == [r.episode for r in records if r.new_grasp]
    table = read_rows(path, paths.Q_TABLE_ENTRIES)
    assert table[-1]["Scalars:scalars"][0] == run.table_entries


def test_detail_follows_the_paths_and_the_step_counter(logged):
    run, records, logger = logged
    path = run.run_dir / "train.rrd"
    detailed = [r for r in records if r.episode % DETAIL_EVERY == 0 or r.new_grasp]
    assert logger.detailed_episodes == len(detailed)
    hand = sorted(read_rows(path, paths.HAND), key=lambda row: row["step"])
    # one row per cell of every detailed path, one per grasp trial at its end
    trials = [r for r in detailed if r.evaluation is not None]
    assert len(hand) == sum(len(r.path) for r in detailed) + len(trials)
    # the step counter runs over all episodes, detailed or not
    assert logger.step == sum(len(r.path) + (r.evaluation is not None) for r in records)
    assert len({row["step"] for row in hand}) == len(hand)
    # the palm transforms read back are the lattice poses of the visited cells
    grid = run.env.grid
    path_rows = [row for row in hand if "trial" not in row]
    cells = [cell for r in detailed for cell in r.path]
    assert len(path_rows) == len(cells)
    for row, cell in zip(path_rows, cells, strict=True):
        np.testing.assert_allclose(pose_of(row), grid.pose(cell), atol=1e-6)
    trial_rows = [row for row in hand if "trial" in row]
    assert [row["trial"] for row in trial_rows] == [r.trial for r in trials]
    found = [row["grasp"] for row in trial_rows if "grasp" in row]
    assert found == list(range(1, len(run.grasp_set) + 1))  # one grasp index per grasp


def test_contacts_and_events_match_the_trials(logged):
    run, records, _ = logged
    path = run.run_dir / "train.rrd"
    by_trial = {r.trial: r for r in records if r.evaluation is not None}
    points = read_rows(path, paths.CONTACT_POINTS)
    assert points, "some detailed trial touched the object"
    for row in points:
        outcome = by_trial[row["trial"]].evaluation.outcome
        np.testing.assert_allclose(
            row["Points3D:positions"], [c.position for c in outcome.contacts], atol=1e-6
        )
    cones = read_rows(path, paths.FRICTION_CONES)
    assert [len(r["LineStrips3D:strips"]) for r in cones] == [
        len(r["Points3D:positions"]) for r in points
    ]
    rows = read_rows(path, paths.EVENTS)
    events = [r["TextLog:text"][0] for r in rows]
    news = [r for r in rows if "new grasp" in r["TextLog:text"][0]]
    assert len(news) == len(run.grasp_set)
    assert all(r["TextLog:level"][0] == "INFO" for r in news)
    # the value cutoffs: summarised, one DEBUG line per flush of the buffered rows at most
    summaries = [r for r in rows if "value cutoffs" in r["TextLog:text"][0]]
    assert all(r["TextLog:level"][0] == "DEBUG" for r in summaries)
    assert len(summaries) <= -(-EPISODES // TrainingLogConfig().flush_every)
    counted = sum(int(r["TextLog:text"][0].split(": ")[1].split()[0]) for r in summaries)
    assert counted == sum(r.cutoff is not None for r in records) > 0
    assert len(events) == len(news) + len(summaries)


def test_the_training_path_of_an_episode_equals_its_cells(logged):
    run, records, _ = logged
    path = run.run_dir / "train.rrd"
    strips = read_rows(path, paths.SEARCH_PATH)
    assert [r["episode"] for r in strips] == [r.episode for r in records]
    for row, rec in zip(strips, records, strict=True):
        (strip,) = row["LineStrips3D:strips"]
        np.testing.assert_allclose(
            strip, [rec.grid.pose(cell)[:3, 3] for cell in rec.path], atol=1e-6
        )
        assert rgb(row["LineStrips3D:colors"][0]) == style.OUTCOME_COLORS[outcome_class(rec)]
    kinds = {outcome_class(r) for r in records}
    assert {"new", "missed"} <= kinds  # a short run already shows more than one outcome
    tried = read_rows(path, paths.SEARCH_TRIED)
    trials = [r for r in records if r.evaluation is not None]
    assert [r["episode"] for r in tried] == [r.episode for r in trials]
    for row, rec in zip(tried, trials, strict=True):
        np.testing.assert_allclose(
            row["Points3D:positions"][0], rec.grid.pose(rec.evaluation.cell)[:3, 3], atol=1e-6
        )
    ends = read_rows(path, paths.SEARCH_END)  # the grasp marker where a trial ended it
    assert [len(r["LineStrips3D:strips"] or []) for r in ends] == [
        2 * (r.evaluation is not None) for r in records
    ]


def test_the_replay_shows_every_grasp_best_first(logged, tmp_path):
    run, _, logger = logged
    grasps = load_grasp_set(run.run_dir)
    out = tmp_path / "review.rrd"
    summary = write_replay(grasps, out)
    verify(out)
    ranked = grasps.sorted_by_epsilon().grasps
    assert summary.grasps == len(ranked) and summary.best_epsilon == ranked[0].epsilon
    hand = read_rows(out, paths.HAND)
    assert [r["grasp"] for r in hand] == list(range(1, len(ranked) + 1))
    assert read_recording(out).entities["/" + paths.HAND].indexes.keys() == {paths.GRASP}
    for row, grasp in zip(hand, ranked, strict=True):
        np.testing.assert_allclose(pose_of(row), grasp.transform, atol=1e-6)
    eps = [r["Scalars:scalars"][0] for r in read_rows(out, paths.grasp_epsilon("unverified"))]
    assert eps == sorted(eps, reverse=True) and eps == [g.epsilon for g in ranked]
    # the fingers are closed as stored: the distal geom of F1 sits where kinematics puts it
    f1 = logger.hand.names.index("f1_distal")
    rows = read_rows(out, paths.hand_geom("f1_distal"))
    for row, grasp in zip(rows, ranked, strict=True):
        expected = logger.hand.closed(grasp.spread, grasp.joint_positions)[f1]
        np.testing.assert_allclose(pose_of(row), expected, atol=1e-6)
    cards = [r["TextDocument:text"][0] for r in read_rows(out, paths.GRASP_CARD)]
    assert f"{ranked[0].epsilon:.4f}" in cards[0] and cards[0].startswith("## #1 of")


def test_replay_rejects_bad_input(tmp_path):
    with pytest.raises(ReplayError, match="no such"):
        load_grasp_set(tmp_path / "missing")
    with pytest.raises(ReplayError, match="without grasps.h5"):
        load_grasp_set(tmp_path)
    text = tmp_path / "notes.h5"
    text.write_text("not a grasp file")
    with pytest.raises(GraspSetError):
        load_grasp_set(text)
    empty = tmp_path / "empty.h5"
    obj = load_object("cylinder")
    export_grasp_set(GraspSet.from_object(obj), empty, obj.mesh)
    with pytest.raises(ReplayError, match="empty"):
        load_grasp_set(empty)
    assert issubclass(ReplayError, GraspRLError) and issubclass(GraspSetError, GraspRLError)
    assert default_output(tmp_path) == tmp_path / "replay.rrd"
    assert default_output(empty) == tmp_path / "empty-replay.rrd"


def test_train_command_writes_the_log_and_a_resume_continues_it(tmp_path, logged):
    runner = CliRunner()
    out = tmp_path / "run"
    args = ["train", "--object", "cylinder", "--episodes", "12", "--seed", "3", "-q"]
    result = runner.invoke(app, [*args, "--out", str(out)])
    assert result.exit_code == 0, result.output
    first = read_recording(out / "train.rrd")
    # the cascade (the default, in stages) logs in the td-lambda fixture's layout
    td = read_recording(logged[0].run_dir / "train.rrd").entities
    layout = {e for e in td if e.startswith(("/series", "/world/search", "/world/hand"))}
    assert layout <= set(first.entities), layout - set(first.entities)
    more = runner.invoke(app, ["train", "--resume", str(out), "--episodes", "20", "-q"])
    assert more.exit_code == 0, more.output
    second = read_recording(out / "train-resumed-1.rrd")
    assert second.recording_id == first.recording_id  # one recording in the viewer
    episodes = second.entities["/" + paths.EPISODE_RETURN_RAW].indexes[paths.EPISODE]
    assert list(episodes) == list(range(13, 21))
    cutoffs = [
        read_rows(out / f, paths.VALUE_CUTOFFS) for f in ("train.rrd", "train-resumed-1.rrd")
    ]
    counts = [r["Scalars:scalars"][0] for part in cutoffs for r in part]
    assert counts == sorted(counts)  # the count goes on from the first part
    steps_before = first.last_index(paths.STEP) or 0
    assert (
        min(
            e.indexes[paths.STEP].min() for e in second.entities.values() if paths.STEP in e.indexes
        )
        > steps_before
    )
    skipped = runner.invoke(app, [*args, "--out", str(tmp_path / "quiet"), "--no-rerun"])
    assert skipped.exit_code == 0, skipped.output
    assert not list((tmp_path / "quiet").glob("*.rrd"))
    replay = runner.invoke(app, ["replay", str(out), "--save", str(tmp_path / "r.rrd")])
    assert replay.exit_code == 0, replay.output
    assert len(read_rows(tmp_path / "r.rrd", paths.HAND)) == len(load_h5(out / "grasps.h5"))


# -- geometry (no Rerun) -------------------------------------------------------------------
@pytest.fixture(scope="module")
def hand() -> HandGeometry:
    return HandGeometry.barrett()


def test_open_hand_matches_the_collision_checker(hand):
    checker = HandCollisionChecker.for_object(load_object("cylinder"))
    for spread in (0.0, 0.7, math.pi / 2):
        np.testing.assert_allclose(hand.open(spread), checker.geom_transforms(spread), atol=1e-8)


def test_spread_turns_the_knuckles_about_their_axes(hand):
    # F1's knuckle geom sits 25 mm along -y of its spread axis at (+25 mm, 0), 15 mm up; the
    # spread turns it about +z, F2's (mirrored) about -z.
    f1, f2 = hand.names.index("f1_knuckle"), hand.names.index("f2_knuckle")
    for s in (0.0, 0.4, 1.2, math.pi):
        t = hand.open(s)
        np.testing.assert_allclose(
            t[f1, :3, 3], [0.025 + 0.025 * math.sin(s), -0.025 * math.cos(s), 0.015], atol=1e-9
        )
        np.testing.assert_allclose(
            t[f2, :3, 3], [-0.025 - 0.025 * math.sin(s), -0.025 * math.cos(s), 0.015], atol=1e-9
        )


def test_closing_f3_rotates_its_link_about_the_proximal_axis(hand):
    i = hand.names.index("f3_proximal")
    axis_point = np.array([0.0, 0.050, 0.034])
    theta = 0.9
    open_ = hand.open(0.0)[i]
    closed = hand.closed(0.0, {"f3_proximal": theta})[i]
    turn = Rotation.from_rotvec([theta, 0.0, 0.0]).as_matrix()  # hinge axis +x, palm frame
    np.testing.assert_allclose(closed[:3, :3], turn @ open_[:3, :3], atol=1e-9)
    np.testing.assert_allclose(
        closed[:3, 3], axis_point + turn @ (open_[:3, 3] - axis_point), atol=1e-9
    )
    # unknown (NaN) joints stay open
    np.testing.assert_allclose(hand.closed(0.3, np.full(8, np.nan)), hand.open(0.3), atol=1e-12)


def test_geom_meshes_have_the_geoms_size():
    import mujoco

    box = geom_mesh(mujoco.mjtGeom.mjGEOM_BOX, [0.01, 0.02, 0.03])
    np.testing.assert_allclose(box.extents, [0.02, 0.04, 0.06])
    cyl = geom_mesh(mujoco.mjtGeom.mjGEOM_CYLINDER, [0.045, 0.045, 0])
    exact = math.pi * 0.045**2 * 0.09
    assert 0.97 * exact < cyl.volume < exact  # an inscribed 24-gon prism
    cap = geom_mesh(mujoco.mjtGeom.mjGEOM_CAPSULE, [0.01, 0.03, 0])
    np.testing.assert_allclose(cap.extents, [0.02, 0.02, 0.08], rtol=1e-3)


def test_cones_open_at_the_friction_angle_outside_the_object():
    rng = np.random.default_rng(0)
    normals = rng.normal(size=(5, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    points = rng.normal(size=(5, 3))
    mu, edges = 0.6, 8
    strips = cone_strips(points, normals, mu, edges=edges, length=0.02)
    assert len(strips) == 5
    for p, n, strip in zip(points, normals, strips, strict=True):
        assert strip.shape == (3 * edges + 1, 3)
        spokes = strip[1 : 2 * edges : 2] - p  # (edges, 3) apex -> rim
        np.testing.assert_allclose(np.linalg.norm(spokes, axis=1), 0.02)
        cos = spokes @ -n / 0.02  # outward: along -normal, off by the friction angle
        np.testing.assert_allclose(np.arccos(cos), math.atan(mu), atol=1e-9)
        # the rim's edge directions go once round the normal, like the GWS's edges
        t1, t2 = (t[0] for t in tangent_basis(n[None]))
        angles = np.unwrap(np.arctan2(spokes @ t2, spokes @ t1))
        np.testing.assert_allclose(np.diff(angles), 2 * math.pi / edges, atol=1e-9)
    origins, vectors = normal_arrows(points, normals, length=0.03)
    np.testing.assert_allclose(origins + vectors, points)
    np.testing.assert_allclose(vectors, 0.03 * normals)
