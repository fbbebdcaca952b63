"""The project's one door to Rerun: recordings of the grasp scene, their blueprints, and
reading a recording back.

- `recording`: `SceneRecording`, which writes a recording (a `rerun.RecordingStream`);
- `blueprints`: the views and layouts (`replay_blueprint`, `training_blueprint`, ...);
- `reading`: `read_recording` and `read_rows`, with Rerun's own reader.

This package is the only place in the project that imports `rerun` (a test checks it);
every public name is re-exported here.
"""

from grasp_rl.viz.rerun_log.blueprints import (
    accumulated,
    blueprint,
    count_axis,
    events_view,
    replay_blueprint,
    scene_view,
    series_view,
    text_view,
    training_blueprint,
)
from grasp_rl.viz.rerun_log.reading import (
    EntityContents,
    RecordingContents,
    read_recording,
    read_rows,
)
from grasp_rl.viz.rerun_log.recording import ASPECT, SceneRecording

__all__ = [
    "ASPECT",
    "EntityContents",
    "RecordingContents",
    "SceneRecording",
    "accumulated",
    "blueprint",
    "count_axis",
    "events_view",
    "read_recording",
    "read_rows",
    "replay_blueprint",
    "scene_view",
    "series_view",
    "text_view",
    "training_blueprint",
]
