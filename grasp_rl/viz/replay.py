"""The review recording of a grasp set: one step of the `grasp` timeline per grasp, best first.

At rank r (1 = the largest ε) the recording shows:

- **the framed grasp**: the closed hand on the object (the palm at the grasp's transform, the
  fingers at its stored joint angles via MuJoCo's kinematics), see-through and a shade per
  link, its contacts with normals and friction cones at a readable size, the hold test's six
  pull directions coloured held or lost, and a label; the view's eye is the grasp's own
  framing camera (`grasp_rl.viz.framing.grasp_camera`), logged at `paths.CAMERA`;
- **the set at a glance**: every grasp as a gripper marker on the object, coloured by its
  verification, by ε, or one per GraspIt! cluster (three tabs), the grasp on screen outlined;
- a **card**: the verification per direction first, then ε, volume, lift, the GraspIt!
  duplicates, contacts and where the grasp was found; ε by rank coloured by verification;
- on request, **the grasp in motion** (`grasp_rl.viz.motion`): the best grasps simulated again
  with their states recorded, on the `motion` timeline.

Colours (`grasp_rl.viz.style`): held in all six directions green, in some yellow, dropped red,
unverified grey, everywhere (markers, label, ε plot, event lines, pull arrows). The object is
slightly see-through in the grasp view, so contacts behind a wall (inside a cup) show.

The viewer opens a recording at the start of its timeline and has no setting for the cursor,
so `write_replay(at=r)` puts a copy of grasp r at index 0 of `grasp` (→ then steps on from #1).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from grasp_rl.core.errors import GraspRLError
from grasp_rl.graspset import (
    HOLD_DIRECTIONS,
    Grasp,
    GraspSet,
    graspit_distinct,
    load_h5,
    max_radius,
)
from grasp_rl.graspset.cluster import GRASPIT_THRESHOLD
from grasp_rl.viz import framing, paths, style
from grasp_rl.viz.geometry import HandGeometry, cone_strips, normal_arrows

GRASPS_FILE = "grasps.h5"
"""A run folder's grasp set (grasp_rl.training.rundir.GRASPS)."""
REPLAY_RRD = "replay.rrd"
APPLICATION_ID = "grasp_rl_replay"
_AXES = np.array(
    [(1.0 if d[0] == "+" else -1.0) * np.eye(3)["xyz".index(d[1])] for d in HOLD_DIRECTIONS]
)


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


def verification_of(grasp: Grasp) -> str:
    """The grasp's verification class (`style.verification_class`)."""
    return style.verification_class(grasp.hold, grasp.object_in_gripper)


def hold_summary(grasp: Grasp) -> str:
    """``held 6/6``, ``held 2/6``, ``dropped`` or ``unverified``, short for labels."""
    kind = verification_of(grasp)
    if kind == "unverified":
        return "unverified"
    if grasp.hold is None:
        return "held" if kind == "held" else "dropped"
    return f"held {int(np.sum(grasp.hold))}/6"


def grasp_card(rank: int, total: int, grasp: Grasp, duplicates: Sequence[int] = ()) -> str:
    """Markdown describing the grasp at `rank` of `total`, its verification first.
    `duplicates`: the ranks of the grasps GraspIt! counts as the same grasp."""
    c = grasp.contacts
    x, y, z = grasp.position
    kind = verification_of(grasp)
    lines = [f"## #{rank} of {total}: {style.VERIFICATION_WORDS[kind]}", ""]
    if grasp.hold is not None:
        cells = ["held" if h else "**LOST**" for h in grasp.hold]
        lines += [
            "| pull | " + " | ".join(HOLD_DIRECTIONS) + " |",
            "|---" * (len(HOLD_DIRECTIONS) + 1) + "|",
            "| object | " + " | ".join(cells) + " |",
            "",
        ]
    lines.append(
        f"**ε** {_fmt(grasp.epsilon)} · **volume** {_fmt(grasp.volume, '.3g')} · "
        f"**lift** {lift_text(grasp)} · **reward** {_fmt(grasp.reward, '.4g')}"
    )
    lines.append("")
    if duplicates:
        same = ", ".join(f"#{r}" for r in duplicates[:8]) + (" …" if len(duplicates) > 8 else "")
        lines.append(f"**Same grasp (GraspIt!)** as {same}")
    else:
        lines.append("**Distinct** by GraspIt!'s rule")
    spread = f"{math.degrees(grasp.spread):.0f}°" if math.isfinite(grasp.spread) else "unknown"
    found = (
        f"episode {grasp.episode}, trial {grasp.trial}" if grasp.trial is not None else "unknown"
    )
    lines += [
        "",
        f"contacts {len(c)} ({', '.join(sorted(set(c.links))) or 'none'}) · spread {spread} · "
        f"palm ({x:.3f}, {y:.3f}, {z:.3f}) m · found {found}",
    ]
    return "\n".join(lines) + "\n"


def graspit_clusters(transforms: np.ndarray, radius: float) -> np.ndarray:
    """(N,) for each grasp (in the order given) the index of the grasp GraspIt! keeps for it:
    itself when kept (`graspit_distinct`), else the first kept grasp it duplicates."""
    kept = graspit_distinct(transforms, radius)
    pos, rot = transforms[:, :3, 3], transforms[:, :3, :3].reshape(len(transforms), 9)
    owner = np.arange(len(transforms))
    max_angle = 2.0 * math.pi * GRASPIT_THRESHOLD
    for start in range(0, len(transforms), 512):
        stop = min(start + 512, len(transforms))
        dist = np.linalg.norm(pos[start:stop, None] - pos[None, kept], axis=2) / radius
        trace = rot[start:stop] @ rot[kept].T
        angle = np.arccos(np.clip(0.5 * (trace - 1.0), -1.0, 1.0))
        near = (dist < GRASPIT_THRESHOLD) & (angle < max_angle)
        near &= kept[None, :] <= np.arange(start, stop)[:, None]  # kept before it, greedily
        first = np.where(near.any(axis=1), np.argmax(near, axis=1), -1)
        owner[start:stop] = np.where(first >= 0, kept[first], owner[start:stop])
    owner[kept] = kept
    return owner


@dataclass(frozen=True)
class ReplaySummary:
    path: Path
    grasps: int
    best_epsilon: float
    motions: int = 0
    """Grasps recorded in motion."""
    motion_s: float = 0.0
    """Seconds spent simulating and recording them."""


def _sizes(mesh: trimesh.Trimesh) -> dict[str, float]:
    """Marker sizes for an object of this size: readable, not swamping it."""
    extent = float(np.max(mesh.extents))
    point = float(np.clip(0.045 * extent, 0.003, 0.006))
    return {
        "point": point,
        "line": 0.25 * point,
        "cone": float(np.clip(0.25 * extent, 0.015, 0.04)),
        "marker": float(np.clip(0.012 * extent, 0.0008, 0.0015)),
        "pull": 0.3 * extent,
    }


def _pull_arrows(grasp: Grasp, bounds: np.ndarray, length: float) -> tuple[np.ndarray, ...]:
    """The six pull directions from the faces of the object's box: origins, vectors, colours
    (none when the grasp is unverified per direction)."""
    if grasp.hold is None:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), np.uint8)
    centre, half = bounds.mean(axis=0), 0.5 * (bounds[1] - bounds[0])
    origins = centre + _AXES * (np.abs(_AXES) @ half + 0.01)[:, None]
    colors = np.array([style.HELD_ALL if h else style.DROPPED for h in grasp.hold], np.uint8)
    return origins, length * _AXES, colors


def write_replay(
    grasps: GraspSet,
    out: Path,
    *,
    at: int | None = None,
    motion: int = 0,
    show_motion: bool = False,
) -> ReplaySummary:
    """Write the review recording of `grasps` (best ε first) to `out` (.rrd).

    at: open the recording at this rank (1-based): the viewer opens a recording at the start
        of its timeline, so index 0 of `grasp` shows this grasp too. motion: record the
        `motion` best grasps in motion (simulated again; none by default). show_motion: open
        on the grasps in motion (their tab and the `motion` timeline).
    """
    from grasp_rl.viz import rerun_log as rl

    if len(grasps) == 0:
        raise ReplayError(f"the grasp set of {grasps.name!r} is empty; nothing to replay")
    ranked = grasps.sorted_by_epsilon().grasps
    n = len(ranked)
    if at is not None and not 1 <= at <= n:
        raise ReplayError(f"--grasp must lie within 1..{n} (the grasps by rank), got {at}")
    if motion < 0:
        raise ReplayError(f"--motion must be >= 0, got {motion}")
    mesh = grasps.load_mesh()
    hand = HandGeometry.barrett()
    bounds = np.asarray(mesh.bounds, dtype=float)
    outline = np.asarray(mesh.convex_hull.vertices, dtype=float)
    sizes = _sizes(mesh)
    transforms = np.stack([g.transform for g in ranked])
    palms = transforms[:, :3, 3]
    scene = np.vstack([bounds, palms.min(axis=0), palms.max(axis=0)])
    overview = framing.overview_camera(np.stack([scene.min(axis=0), scene.max(axis=0)]))

    motions, motion_s = [], 0.0
    if motion:
        from grasp_rl.verify.verifier import GraspVerifier, verification_object
        from grasp_rl.viz.motion import record_motion

        t0 = time.perf_counter()
        verifier = GraspVerifier(verification_object(grasps))
        motions = [record_motion(verifier, g) for g in ranked[:motion]]
        motion_s = time.perf_counter() - t0
    lifted = bounds + [[0.0, 0.0, 0.0], [0.0, 0.0, 0.12]]
    motion_camera = framing.overview_camera(lifted) if motions else None

    # One row of the `grasp` timeline per grasp (index = rank), and with `at` one more first.
    rows = ([at - 1] if at is not None else []) + list(range(n))
    index = {paths.GRASP: ([0] if at is not None else []) + list(range(1, n + 1))}
    g_rows = [ranked[i] for i in rows]
    points = [g.contacts.positions for g in g_rows]
    t_rows = transforms[rows]

    rec = rl.SceneRecording(APPLICATION_ID, hand)
    rec.save(out, rl.replay_blueprint(overview, motion_camera, show_motion=show_motion))
    rec.log_scene(mesh, hand_alpha=style.HAND_ALPHA, object_alpha=style.OBJECT_ALPHA)
    closed = [hand.closed(_spread(g), g.joint_positions) for g in g_rows]
    rec.send_hand_path(index, t_rows, np.stack(closed))
    rec.send_cameras(
        index, [framing.grasp_camera(t, p, outline) for t, p in zip(t_rows, points, strict=True)]
    )
    mu = grasps.friction if math.isfinite(grasps.friction) else None
    normals = [g.contacts.normals for g in g_rows]
    pairs = list(zip(points, normals, strict=True))
    every = np.concatenate(points), np.concatenate(normals)
    rec.send_contacts(
        index,
        points,
        [normal_arrows(p, m, length=sizes["cone"]) for p, m in pairs],
        cone_strips(*every, mu, length=sizes["cone"]) if mu else None,
        radius=sizes["point"],
        line_radius=sizes["line"],
    )

    kinds = [verification_of(g) for g in ranked]
    kind_colors = np.array([style.VERIFICATION_COLORS[k] for k in kinds], np.uint8)
    top = np.array([bounds[:, 0].mean(), bounds[:, 1].mean(), bounds[1, 2] + 0.02])
    rec.send_labels(
        index,
        np.repeat(top[None], len(rows), axis=0),
        [f"#{i + 1}  ε {_fmt(ranked[i].epsilon, '.3f')}  {hold_summary(ranked[i])}" for i in rows],
        kind_colors[rows],
    )
    pulls = [_pull_arrows(g, bounds, sizes["pull"]) for g in g_rows]
    rec.send_arrows(
        paths.PULLS, index, *(list(part) for part in zip(*pulls, strict=True)), 2 * sizes["line"]
    )

    markers = np.stack(
        [
            framing.marker_strips(t, framing.marker_depth(t, g.contacts.positions))
            for t, g in zip(transforms, ranked, strict=True)
        ]
    )  # (n, 2, 4, 3)
    owner = graspit_clusters(transforms, max_radius(mesh, _com(grasps, mesh)))
    kept = np.flatnonzero(owner == np.arange(n))
    eps_colors = style.epsilon_colors([g.epsilon for g in ranked])
    for path, chosen, colors in (
        (paths.OVERVIEW_VERIFICATION, np.arange(n), kind_colors),
        (paths.OVERVIEW_EPSILON, np.arange(n), eps_colors),
        (paths.OVERVIEW_DISTINCT, kept, kind_colors[kept]),
    ):
        strips = markers[chosen].reshape(-1, 4, 3)
        rec.log_strips(path, strips, np.repeat(colors, 2, axis=0), sizes["marker"], static=True)
    rec.send_strips(
        paths.OVERVIEW_CURRENT,
        index,
        [markers[i] for i in rows],
        [[(255, 255, 255)] * 2] * len(rows),
        2.5 * sizes["marker"],
    )

    ranks = np.arange(1, n + 1)
    for kind, color in style.VERIFICATION_COLORS.items():
        mine = np.array([k == kind for k in kinds]) & np.isfinite([g.epsilon for g in ranked])
        if mine.any():
            series = paths.grasp_epsilon(kind)
            rec.style_series(series, color, style.VERIFICATION_WORDS[kind], points=True)
            rec.send_series(
                series,
                {paths.GRASP: ranks[mine]},
                [ranked[i].epsilon for i in np.flatnonzero(mine)],
            )

    members: dict[int, list[int]] = {}
    for i, o in enumerate(owner):
        members.setdefault(int(o), []).append(i + 1)
    cards = [
        grasp_card(i + 1, n, ranked[i], [m for m in members[int(owner[i])] if m != i + 1])
        for i in range(n)
    ]
    opened = (
        [f"*Opened at #{at} (`--grasp {at}`); → steps on from #1.*\n\n" + cards[at - 1]]
        if at is not None
        else []
    )
    rec.send_markdown(paths.GRASP_CARD, index, opened + cards)
    rec.send_events(
        {paths.GRASP: ranks},
        [
            f"#{r}: {hold_summary(g)}, ε {_fmt(g.epsilon)}, {lift_text(g)}, "
            f"{len(g.contacts)} contacts"
            + ("" if owner[r - 1] == r - 1 else f", same grasp as #{owner[r - 1] + 1}")
            for r, g in zip(ranks, ranked, strict=True)
        ],
        colors=kind_colors,
    )
    if motions:
        from grasp_rl.viz.motion_log import log_motions

        starts = log_motions(rec, mesh, hand, ranked, motions)
        rec.send_markdown(paths.GRASP_CARD, {paths.MOTION_TIME: starts}, cards[: len(starts)])
    rec.close()
    return ReplaySummary(out, n, float(ranked[0].epsilon), len(motions), motion_s)


def _spread(grasp: Grasp) -> float:
    return grasp.spread if math.isfinite(grasp.spread) else 0.0


def _com(grasps: GraspSet, mesh: trimesh.Trimesh) -> np.ndarray:
    com = np.asarray(grasps.com, dtype=float)
    return com if np.all(np.isfinite(com)) else np.asarray(mesh.center_mass, dtype=float)
