"""The grasps in motion of a replay, on the `motion` timeline (`grasp_rl.viz.motion`).

Each recorded grasp gets its own stretch of the timeline, one after the other: the palm, the
fingers and the object at every frame, the table (taken away for the hold tests), the
TorqueSwitch's breakaways as yellow points on the locked proximal links, each hold test's pull
as an arrow coloured by its result, and a card naming the phase. The grasp's own card follows
the motion too.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

from grasp_rl.graspset import Grasp
from grasp_rl.viz import paths, style
from grasp_rl.viz.geometry import HandGeometry
from grasp_rl.viz.motion import GraspMotion, hold_label
from grasp_rl.viz.rerun_log import SceneRecording

GAP_TICKS = 30
"""Ticks between the motions of two grasps."""
PULL_LENGTH = 0.08


def _phase_text(rank: int, grasp: Grasp, motion: GraspMotion, phase: str, frame: int) -> str:
    v = motion.verification
    if phase == "approach":
        what = "approach (drawn: the simulation places the open hand at the pose)"
    elif phase in ("place", "close"):
        broken = [f"F{i + 1}" for i in np.flatnonzero(motion.locks[frame])]
        what = "closing (TorqueSwitch)" + (f"; broken away: {', '.join(broken)}" if broken else "")
    elif phase == "settle":
        what = "settling on the table"
    elif phase == "lift":
        what = f"lift test (10 cm): {'held' if v.lift_ok else 'DROPPED'}"
    else:
        k = int(phase.split()[1])
        result = "held" if v.hold[k] else "LOST"
        end = next(b for p, _, b in motion.segments() if p == phase) - 1
        what = (
            f"hold test {hold_label(k)} ({k + 1} of 6): no table, gravity along "
            f"{hold_label(k)}: {result} (moved {100 * v.hold_displacement[k]:.1f} cm, "
            f"{motion.parts[end]} parts of the hand touching at the end)"
        )
    return f"**#{rank}** (ε {grasp.epsilon:.4f}): {what}\n"


def log_motions(
    rec: SceneRecording,
    mesh: trimesh.Trimesh,
    hand: HandGeometry,
    ranked: Sequence[Grasp],
    motions: Sequence[GraspMotion],
) -> list[int]:
    """Log `motions` (of the grasps ranked 1, 2, ...) one after the other; returns the tick
    each grasp's motion starts at."""
    rec.log_motion_scene(mesh)
    starts: list[int] = []
    ticks, palms, objects, geoms = [], [], [], []
    texts: list[tuple[int, str]] = []
    proximal = [hand.names.index(f"f{i}_proximal") for i in (1, 2, 3)]
    offset = 0
    for rank, (grasp, motion) in enumerate(zip(ranked, motions, strict=False), start=1):
        t = offset + motion.ticks
        starts.append(int(t[0]))
        frames = np.stack([hand.closed(grasp.spread, j) for j in motion.joints])  # (F, G, 4, 4)
        ticks.append(t)
        palms.append(motion.palm)
        objects.append(motion.object)
        geoms.append(frames)
        rec.set_time(**{paths.MOTION_TIME: int(t[0])})
        rec.log_table(mesh)
        rec.clear(paths.MOTION_GRAVITY)
        rec.log_points(paths.MOTION_BREAKAWAY, np.zeros((0, 3)), style.BREAKAWAY_COLOR, 0.005)
        for phase, first, _ in motion.segments():
            texts.append((int(t[first]), _phase_text(rank, grasp, motion, phase, first)))
            if not phase.startswith("hold"):
                continue
            k = int(phase.split()[1])
            rec.set_time(**{paths.MOTION_TIME: int(t[first])})
            if k == 0:
                rec.clear(paths.MOTION_TABLE)
            g = motion.gravity[first]
            held = bool(motion.verification.hold[k])
            rec.log_arrows(
                paths.MOTION_GRAVITY,
                motion.object[first, :3, 3] - PULL_LENGTH * g / np.linalg.norm(g),
                PULL_LENGTH * g / np.linalg.norm(g),
                [style.HELD_ALL if held else style.DROPPED],
                0.002,
                labels=[f"pull {hold_label(k)}: {'held' if held else 'lost'}"],
            )
        changed = np.flatnonzero(np.any(motion.locks[1:] != motion.locks[:-1], axis=1)) + 1
        for f in changed:
            rec.set_time(**{paths.MOTION_TIME: int(t[f])})
            locked = np.flatnonzero(motion.locks[f])
            rec.log_points(
                paths.MOTION_BREAKAWAY,
                frames[f, [proximal[i] for i in locked], :3, 3],
                style.BREAKAWAY_COLOR,
                0.006,
                labels=[f"F{i + 1} breakaway" for i in locked],
            )
            if motion.phases[f] in ("place", "close"):
                texts.append((int(t[f]), _phase_text(rank, grasp, motion, "close", f)))
        offset = int(t[-1]) + GAP_TICKS
    if not ticks:
        return starts
    index = {paths.MOTION_TIME: np.concatenate(ticks)}
    rec.send_hand_path(index, np.concatenate(palms), np.concatenate(geoms), root=paths.MOTION_HAND)
    rec.send_poses(paths.MOTION_OBJECT, index, np.concatenate(objects))
    rec.send_series(paths.MOTION_PARTS, index, np.concatenate([m.parts for m in motions]))
    texts.sort(key=lambda item: item[0])
    rec.send_markdown(
        paths.MOTION_CARD, {paths.MOTION_TIME: [at for at, _ in texts]}, [x for _, x in texts]
    )
    return starts
