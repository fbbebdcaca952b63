"""Entity paths and timeline names of every Rerun recording the project writes, in one place.

The 3D scene lives under `WORLD`, whose frame is the object frame (the object rests on the
table at z = 0). The hand is a transform at `HAND` (the palm frame in the object frame) with
one child entity per hand geom (its frame in the palm frame), so the open or closed fingers
follow the palm.

Timelines count what they are named for:

    episode   training episodes, 1-based over the whole run (resumes included)
    step      hand poses visited over the run: each cell of an episode's path, then one
              more for the grasp at its end
    trial     grasp trials over the run (EpisodeRecord.trial)
    grasp     distinct grasps: the n-th grasp found (training), the rank by ε (replay)
"""

from __future__ import annotations

EPISODE = "episode"
STEP = "step"
TRIAL = "trial"
GRASP = "grasp"
TIMELINES = (EPISODE, STEP, TRIAL, GRASP)

WORLD = "world"
TABLE = "world/table"
OBJECT = "world/object"
HAND = "world/hand"
"""Transform3D: the palm frame in the object frame."""
HAND_LABEL = "world/hand/label"
"""Points3D at the palm origin labelled with the trial or grasp on screen."""
CONTACTS = "world/contacts"
CONTACT_POINTS = "world/contacts/points"
CONTACT_NORMALS = "world/contacts/normals"
"""Arrows3D that end at each contact point, along the inward normal."""
FRICTION_CONES = "world/contacts/cones"
"""LineStrips3D: the linearised friction cone of each contact, outside the object."""

SERIES = "series"
EPISODE_RETURN = "series/episode_return"
DISTINCT_GRASPS = "series/distinct_grasps"
Q_TABLE_ENTRIES = "series/q_table_entries"
EXPLORATION = "series/exploration_rate"
STAGE = "series/stage"
"""1-based stage of the run (a cascade's coarse-to-fine stages; 1 otherwise)."""
"""ε of the ε-greedy policy (not the grasp quality ε)."""
GRASP_EPSILON = "series/grasp_epsilon"
"""GWS ε of the grasp at a trial (training) or of the grasp at a rank (replay)."""
GRASP_REWARD = "series/grasp_reward"

EVENTS = "events"
"""TextLog of notable events: new grasps, value cutoffs."""
GRASP_CARD = "grasp_card"
"""TextDocument (markdown) describing the grasp on screen."""


def hand_geom(name: str) -> str:
    """Entity of one hand geom under `HAND` (`name` is already entity-safe)."""
    return f"{HAND}/{name}"
