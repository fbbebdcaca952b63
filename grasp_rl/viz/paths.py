"""Entity paths and timeline names of every Rerun recording the project writes, in one place.

The 3D scene lives under `WORLD`, whose frame is the object frame (the object rests on the
table at z = 0). The hand is a transform at `HAND` (the palm frame in the object frame) with
one child entity per hand geom (its frame in the palm frame), so the open or closed fingers
follow the palm. A replay's grasp in motion has a scene of its own under `MOTION`, where the
object moves too.

Timelines count what they are named for:

    episode   training episodes, 1-based over the whole run (resumes included)
    step      hand poses visited over the run: each cell of an episode's path, then one
              more for the grasp at its end (the series carry it too, at an episode's last)
    trial     grasp trials over the run (EpisodeRecord.trial)
    grasp     distinct grasps: the n-th grasp found (training), the rank by ε (replay)
    motion    ticks of 20 ms of simulated time of the grasps recorded in motion (replay)
"""

from __future__ import annotations

EPISODE = "episode"
STEP = "step"
TRIAL = "trial"
GRASP = "grasp"
MOTION_TIME = "motion"
TIMELINES = (EPISODE, STEP, TRIAL, GRASP)
"""The timelines of a training recording."""
REPLAY_TIMELINES = (GRASP, MOTION_TIME)

WORLD = "world"
TABLE = "world/table"
OBJECT = "world/object"
HAND = "world/hand"
"""Transform3D: the palm frame in the object frame."""
LABEL = "world/label"
"""Points3D above the object labelled with the trial or grasp on screen."""
CONTACTS = "world/contacts"
CONTACT_POINTS = "world/contacts/points"
CONTACT_NORMALS = "world/contacts/normals"
"""Arrows3D that end at each contact point, along the inward normal."""
FRICTION_CONES = "world/contacts/cones"
"""LineStrips3D: the linearised friction cone of each contact, outside the object."""
CAMERA = "world/camera"
"""Transform3D + Pinhole: the framing camera of the grasp on screen (the grasp view's eye)."""
PULLS = "world/pulls"
"""Arrows3D: the six pull directions of the hold test, coloured held or lost."""

OVERVIEW = "world/overview"
OVERVIEW_VERIFICATION = "world/overview/verification"
"""LineStrips3D, static: every grasp's marker coloured by its verification."""
OVERVIEW_EPSILON = "world/overview/epsilon"
"""LineStrips3D, static: every grasp's marker coloured by ε."""
OVERVIEW_DISTINCT = "world/overview/distinct"
"""LineStrips3D, static: one marker per GraspIt! cluster (its best ε), by verification."""
OVERVIEW_CURRENT = "world/overview/current"
"""LineStrips3D: the marker of the grasp on screen."""

SEARCH = "world/search"
SEARCH_PATH = "world/search/path"
"""LineStrips3D: the palm path of the episode, coloured by how it ended."""
SEARCH_END = "world/search/end"
"""LineStrips3D: a gripper marker at the grasp that ended the episode."""
SEARCH_TRIED = "world/search/tried"
"""Points3D: the palm position of each grasp trial (shown accumulated up to the cursor)."""

MOTION = "motion"
MOTION_TABLE = "motion/table"
MOTION_OBJECT = "motion/object"
"""Transform3D: the object frame in the world; its mesh is the child `MOTION_OBJECT_MESH`."""
MOTION_OBJECT_MESH = "motion/object/mesh"
MOTION_HAND = "motion/hand"
MOTION_BREAKAWAY = "motion/hand/breakaway"
"""Points3D (palm frame): the proximal links locked by the TorqueSwitch's breakaway."""
MOTION_GRAVITY = "motion/gravity"
"""Arrows3D: the pull of a hold test, coloured by its result."""
MOTION_PARTS = "series/parts_touching"
"""Parts of the hand (f1 f2 f3 palm) touching the object, per frame of the motion."""
MOTION_CARD = "motion_card"
"""TextDocument: the grasp and the phase on screen in motion."""

SERIES = "series"
EPISODE_RETURN = "series/episode_return"
EPISODE_RETURN_RAW = "series/episode_return/episode"
EPISODE_RETURN_MEAN = "series/episode_return/mean"
"""Rolling mean of the episode return over `training_log.RETURN_WINDOW` episodes."""
DISTINCT_GRASPS = "series/distinct_grasps"
Q_TABLE_ENTRIES = "series/q_table_entries"
EXPLORATION = "series/exploration_rate"
"""ε of the ε-greedy policy (not the grasp quality ε)."""
STAGE = "series/stage"
"""1-based stage of the run (a cascade's coarse-to-fine stages; 1 otherwise)."""
VALUE_CUTOFFS = "series/value_cutoffs"
"""Value cutoffs so far in the run."""
GRASP_EPSILON = "series/grasp_epsilon"
"""GWS ε of the grasp at a trial (training); in the replay one child per verification class."""
GRASP_REWARD = "series/grasp_reward"
AGENT_SERIES = "series/agent"
"""The agent's own per-episode figures (`EpisodeRecord.series`, e.g. a deep learner's
loss): one series ``series/agent/NAME`` each."""

EVENTS = "events"
"""TextLog of notable events: new grasps (INFO), value cutoffs summarised (DEBUG)."""
GRASP_CARD = "grasp_card"
"""TextDocument (markdown) describing the grasp on screen."""


def hand_geom(name: str, root: str = HAND) -> str:
    """Entity of one hand geom under `root` (`name` is already entity-safe)."""
    return f"{root}/{name}"


def grasp_epsilon(kind: str) -> str:
    """The replay's ε-by-rank series of one verification class (`style.verification_class`)."""
    return f"{GRASP_EPSILON}/{kind}"
