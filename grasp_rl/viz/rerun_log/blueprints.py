"""Blueprints of the recordings: the views (`scene_view`, `series_view`, `text_view`,
`events_view`), their time ranges and axes, and the layouts of the review of a grasp set
(`replay_blueprint`) and of a training run (`training_blueprint`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import rerun.blueprint as rrb

from grasp_rl.viz import paths, style
from grasp_rl.viz.framing import CameraPose


def _eye(camera: CameraPose) -> rrb.EyeControls3D:
    return rrb.EyeControls3D(
        position=tuple(camera.eye), look_target=tuple(camera.target), eye_up=tuple(camera.up)
    )


def scene_view(
    name: str,
    camera: CameraPose | None = None,
    *,
    origin: str = paths.WORLD,
    contents: Sequence[str] = ("$origin/**",),
    tracking: str | None = None,
    time_ranges: Any = None,
) -> rrb.Spatial3DView:
    """A 3D view on the dark background, from `camera`, or the eye of entity `tracking`."""
    eye = rrb.EyeControls3D(tracking_entity=tracking) if tracking else None
    return rrb.Spatial3DView(
        origin=origin,
        contents=list(contents),
        name=name,
        background=style.BACKGROUND,
        eye_controls=eye if eye is not None else (_eye(camera) if camera else None),
        time_ranges=time_ranges,
    )


def accumulated(timeline: str) -> rrb.VisibleTimeRange:
    """Everything from the start of `timeline` up to the cursor."""
    return rrb.VisibleTimeRange(
        timeline,
        start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(seq=0),
    )


def count_axis(top: float | None) -> rrb.ScalarAxis | None:
    """A y axis from 0 to a little above `top` (counts; None: automatic)."""
    if top is None or not np.isfinite(top):
        return None
    return rrb.ScalarAxis(range=(0.0, max(1.0, 1.05 * float(top))), zoom_lock=False)


def series_view(origin: str, name: str, *, top: float | None = None) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        origin=origin, name=name, axis_y=count_axis(top), plot_legend=rrb.Corner2D.RightTop
    )


def text_view(origin: str, name: str) -> rrb.TextDocumentView:
    return rrb.TextDocumentView(origin=origin, name=name)


def events_view(name: str, levels: Sequence[str] = ("INFO", "WARN", "ERROR")) -> rrb.TextLogView:
    """The event log, showing only the lines of `levels` (the others are a click away)."""
    return rrb.TextLogView(
        origin=paths.EVENTS, name=name, rows=rrb.TextLogRows(filter_by_log_level=list(levels))
    )


def blueprint(layout: rrb.Container, timeline: str, *, follow: bool = False) -> rrb.Blueprint:
    """`layout` with the (compact) time panel on `timeline`, paused at its start, or with
    `follow` at the newest data (the end of a finished recording)."""
    panel = rrb.TimePanel(
        timeline=timeline, play_state="following" if follow else "paused", state="collapsed"
    )
    return rrb.Blueprint(layout, panel, collapse_panels=True)


def replay_blueprint(
    overview: CameraPose, motion: CameraPose | None = None, *, show_motion: bool = False
) -> rrb.Blueprint:
    """The review of a grasp set: the framed grasp (and the grasp in motion, when recorded)
    beside its card, the whole set at a glance (by verification, by ε, GraspIt!'s distinct
    grasps) and ε by rank. `show_motion`: open on the motion's tab and timeline."""
    grasp = scene_view(
        "Grasp",
        contents=("+ $origin/**", "- $origin/overview/**"),
        tracking=paths.CAMERA,
    )
    left: rrb.Container | rrb.View = grasp
    if motion is not None:
        moving = rrb.Vertical(
            scene_view("Grasp in motion", motion, origin=paths.MOTION),
            text_view(paths.MOTION_CARD, "Phase"),
            row_shares=[6, 1],
            name="Grasp in motion (timeline: motion)",
        )
        left = rrb.Tabs(grasp, moving, active_tab=1 if show_motion else 0)
    overviews = [
        scene_view(
            name,
            overview,
            contents=(
                "+ $origin/table",
                "+ $origin/object",
                f"+ {path}",
                f"+ {paths.OVERVIEW_CURRENT}",
            ),
        )
        for path, name in (
            (paths.OVERVIEW_VERIFICATION, "All grasps: held / some / dropped"),
            (paths.OVERVIEW_EPSILON, "All grasps: ε"),
            (paths.OVERVIEW_DISTINCT, "Distinct (GraspIt!)"),
        )
    ]
    right = rrb.Vertical(
        text_view(paths.GRASP_CARD, "Grasp card"),
        rrb.Tabs(*overviews, active_tab=0),
        rrb.Tabs(series_view(paths.GRASP_EPSILON, "ε by rank"), events_view("Grasps")),
        row_shares=[3, 4, 2],
    )
    layout = rrb.Horizontal(left, right, column_shares=[3, 2])
    return blueprint(layout, paths.MOTION_TIME if motion and show_motion else paths.GRASP)


def training_blueprint(
    camera: CameraPose, tops: Mapping[str, float] | None = None
) -> rrb.Blueprint:
    """The search as a path: the hand and the episode's palm path, the trials so far, the
    curves (counts on axes from 0 to `tops[path]`, when known) and the event log."""
    tops = tops or {}
    search = scene_view(
        "Search: hand and palm path", camera, contents=("+ $origin/**", f"- {paths.SEARCH_TRIED}")
    )
    tried = scene_view(
        "Grasp trials so far (by outcome)",
        camera,
        contents=("+ $origin/table", "+ $origin/object", f"+ {paths.SEARCH_TRIED}"),
        time_ranges=[accumulated(t) for t in paths.TIMELINES],
    )
    curves = rrb.Grid(
        series_view(paths.EPISODE_RETURN, "Episode return"),
        series_view(paths.DISTINCT_GRASPS, "Distinct grasps", top=tops.get(paths.DISTINCT_GRASPS)),
        series_view(paths.Q_TABLE_ENTRIES, "Q-table entries", top=tops.get(paths.Q_TABLE_ENTRIES)),
        series_view(paths.EXPLORATION, "Exploration rate"),
        series_view(paths.VALUE_CUTOFFS, "Value cutoffs", top=tops.get(paths.VALUE_CUTOFFS)),
        series_view(paths.STAGE, "Stage", top=tops.get(paths.STAGE)),
    )
    layout = rrb.Horizontal(
        rrb.Vertical(search, tried, row_shares=[3, 2]),
        rrb.Vertical(
            curves, events_view("Events", ("INFO", "WARN", "ERROR", "DEBUG")), row_shares=[3, 1]
        ),
        column_shares=[3, 2],
    )
    return blueprint(layout, paths.EPISODE, follow=True)
