"""Reading a recording back: `read_recording` and `read_rows` read an .rrd file with Rerun's
own reader (`rerun.chunk.RrdReader`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class EntityContents:
    """What a recording holds for one entity."""

    static: bool = False
    """Something was logged static at this entity."""
    components: set[str] = field(default_factory=set)
    indexes: dict[str, np.ndarray] = field(default_factory=dict)
    """Timeline name -> (rows,) index values, sorted."""


@dataclass
class RecordingContents:
    application_id: str
    recording_id: str
    blueprints: int
    entities: dict[str, EntityContents]

    def last_index(self, timeline: str) -> int | None:
        """The largest index on `timeline` over all entities (None when it is unused)."""
        values = [
            int(e.indexes[timeline].max()) for e in self.entities.values() if timeline in e.indexes
        ]
        return max(values) if values else None


_ROW_ID = "rerun.controls.RowId"


def read_recording(path: Path) -> RecordingContents:
    """The entities, components and timeline indexes of the first recording in an .rrd file."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    recordings = reader.recordings()
    if not recordings:
        raise ValueError(f"{path} holds no recording")
    entities: dict[str, EntityContents] = {}
    for chunk in reader.store().stream():
        entry = entities.setdefault(str(chunk.entity_path), EntityContents())
        batch = chunk.to_record_batch()
        timelines = set(chunk.timeline_names)
        entry.components |= {n for n in batch.schema.names if n not in timelines and n != _ROW_ID}
        if chunk.is_static:
            entry.static = True
            continue
        for name in timelines:
            values = np.asarray(batch.column(name).cast("int64").to_numpy(zero_copy_only=False))
            old = entry.indexes.get(name, np.zeros(0, dtype=np.int64))
            entry.indexes[name] = np.sort(np.concatenate([old, values]))
    first = recordings[0]
    return RecordingContents(
        str(first.application_id), str(first.recording_id), len(reader.blueprints()), entities
    )


def read_rows(path: Path, entity: str, *, static: bool = False) -> list[dict[str, Any]]:
    """Every row logged at `entity` in an .rrd file (temporal, or with `static` the static
    ones), in the order it was logged: its timeline indexes and its components (each a list,
    one item per instance)."""
    from rerun.chunk import RrdReader

    entity = "/" + entity.lstrip("/")
    rows = []
    for chunk in RrdReader(str(path)).store().stream():
        if str(chunk.entity_path) == entity and chunk.is_static == static:
            rows.extend(chunk.to_record_batch().to_pylist())
    rows.sort(key=lambda row: row[_ROW_ID])  # row ids grow in logging order
    for row in rows:
        del row[_ROW_ID]
    return rows
