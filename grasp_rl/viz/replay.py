"""The review recording of a grasp set: one step of the `grasp` timeline per grasp, best first.

At rank r (1 = the largest ε) the recording shows the closed hand on the object (the palm at
the grasp's transform, the fingers at its stored joint angles via MuJoCo's kinematics), its
contacts with normals and friction cones, a label at the palm, a markdown card (ε, volume,
reward, lift and verification results, when it was found) and ε by rank as a series.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp_rl.core.errors import GraspRLError
from grasp_rl.graspset import Grasp, GraspSet, load_h5
from grasp_rl.viz import paths
from grasp_rl.viz.geometry import HandGeometry

GRASPS_FILE = "grasps.h5"
"""A run folder's grasp set (grasp_rl.training.rundir.GRASPS)."""
REPLAY_RRD = "replay.rrd"
APPLICATION_ID = "grasp_rl_replay"


class ReplayError(GraspRLError):
    """A replay input is missing, is not a grasp set, or holds no grasps."""


def grasp_file(path: Path) -> Path:
    """The grasp file of `path`: the file itself, or ``DIR/grasps.h5`` of a run folder."""
    if path.is_dir():
        inner = path / GRASPS_FILE
        if not inner.is_file():
            raise ReplayError(
                f"{path} is a folder without {GRASPS_FILE}; give a run folder or a grasp file"
            )
        return inner
    if not path.exists():
        raise ReplayError(f"{path}: no such run folder or grasp file")
    return path


def default_output(path: Path) -> Path:
    """Where the recording goes without --save: ``DIR/replay.rrd`` for a run folder,
    ``NAME-replay.rrd`` beside a grasp file."""
    if path.is_dir():
        return path / REPLAY_RRD
    return path.with_name(f"{path.stem}-replay.rrd")


def load_grasp_set(path: Path) -> GraspSet:
    """The grasp set at `path` (a run folder or a grasp file), refusing an empty one."""
    grasps = load_h5(grasp_file(path))
    if len(grasps) == 0:
        raise ReplayError(
            f"{grasps.path}: the grasp set of {grasps.name!r} is empty; nothing to replay"
        )
    return grasps


def _fmt(value: float, spec: str = ".4f") -> str:
    return "unknown" if math.isnan(value) else format(value, spec)


def lift_text(grasp: Grasp) -> str:
    """The lift result in words."""
    if grasp.lift_ok is None:
        return "not lifted"
    return "held when lifted" if grasp.lift_ok else "dropped when lifted"


def grasp_card(rank: int, total: int, grasp: Grasp) -> str:
    """Markdown describing the grasp at `rank` of `total`."""
    c = grasp.contacts
    x, y, z = grasp.position
    rows = [
        ("ε (GWS quality)", _fmt(grasp.epsilon)),
        ("GWS volume", _fmt(grasp.volume, ".4g")),
        ("reward", _fmt(grasp.reward, ".4g")),
        ("lift", lift_text(grasp)),
        (
            "verified held",
            "not verified" if not grasp.verified else f"{grasp.object_in_gripper:.2f}",
        ),
        ("contacts", f"{len(c)} ({', '.join(sorted(set(c.links))) or 'none'})"),
        (
            "spread",
            f"{math.degrees(grasp.spread):.1f}°" if math.isfinite(grasp.spread) else "unknown",
        ),
        ("palm position", f"({x:.3f}, {y:.3f}, {z:.3f}) m"),
        (
            "found",
            f"episode {grasp.episode}, trial {grasp.trial}"
            if grasp.trial is not None
            else "unknown",
        ),
    ]
    table = "\n".join(f"| {k} | {v} |" for k, v in rows)
    return f"## Grasp {rank} of {total}\n\n| | |\n|---|---|\n{table}\n"


@dataclass(frozen=True)
class ReplaySummary:
    path: Path
    grasps: int
    best_epsilon: float


def write_replay(grasps: GraspSet, out: Path) -> ReplaySummary:
    """Write the review recording of `grasps` (best ε first) to `out` (.rrd)."""
    from grasp_rl.viz.rerun_log import SceneRecording, replay_blueprint

    if len(grasps) == 0:
        raise ReplayError(f"the grasp set of {grasps.name!r} is empty; nothing to replay")
    mesh = grasps.load_mesh()
    hand = HandGeometry.barrett()
    ranked = grasps.sorted_by_epsilon().grasps
    rec = SceneRecording(APPLICATION_ID, hand)
    extent = float(np.max(mesh.extents))
    rec.save(out, replay_blueprint(extent))
    rec.log_scene(mesh)
    mu = grasps.friction if math.isfinite(grasps.friction) else None
    ranks = np.arange(1, len(ranked) + 1)
    spreads = [g.spread if math.isfinite(g.spread) else 0.0 for g in ranked]
    closed = [hand.closed(s, g.joint_positions) for s, g in zip(spreads, ranked, strict=True)]
    index = {paths.GRASP: ranks}
    rec.send_hand_path(index, np.stack([g.transform for g in ranked]), np.stack(closed))
    for rank, g in zip(ranks, ranked, strict=True):
        rec.set_time(**{paths.GRASP: rank})
        rec.log_contacts(g.contacts.positions, g.contacts.normals, mu)
        rec.log_label(f"#{rank}  ε {_fmt(g.epsilon)}")
        rec.log_markdown(paths.GRASP_CARD, grasp_card(rank, len(ranked), g))
    known = np.array([math.isfinite(g.epsilon) for g in ranked])
    rec.send_series(
        paths.GRASP_EPSILON,
        {paths.GRASP: ranks[known]},
        [g.epsilon for g in ranked if math.isfinite(g.epsilon)],
    )
    rec.send_events(
        index,
        [
            f"#{r}: ε {_fmt(g.epsilon)}, volume {_fmt(g.volume, '.3g')}, {lift_text(g)}, "
            f"{len(g.contacts)} contacts"
            for r, g in zip(ranks, ranked, strict=True)
        ],
        kind="new_grasp",
    )
    rec.close()
    return ReplaySummary(out, len(ranked), float(ranked[0].epsilon))
