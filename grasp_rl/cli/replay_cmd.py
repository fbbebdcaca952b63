"""`grasp-rl replay`: the review recording of a run's grasps, saved, served or shown."""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Annotated

import typer

from grasp_rl.cli.app import app
from grasp_rl.core.errors import ConfigError, OutputError
from grasp_rl.viz.viewer import GRPC_PORT, WEB_PORT


@app.command()
def replay(
    source: Annotated[Path, typer.Argument(help="A run folder or a grasp file (.h5).")],
    save: Annotated[
        Path | None,
        typer.Option(help="Write the recording here (default: DIR/replay.rrd, NAME-replay.rrd)."),
    ] = None,
    serve: Annotated[
        bool, typer.Option("--serve", help="Serve the web viewer on 127.0.0.1 until Ctrl-C.")
    ] = False,
    spawn: Annotated[
        bool, typer.Option("--spawn", help="Open the native viewer (needs a display).")
    ] = False,
    web_port: Annotated[int, typer.Option(help="HTTP port of the web viewer (0: any).")] = WEB_PORT,
    grpc_port: Annotated[
        int, typer.Option(help="Port the web viewer reads the data from (0: any).")
    ] = GRPC_PORT,
    grasp: Annotated[
        int | None,
        typer.Option("--grasp", help="Open at the grasp of this rank (1 = best ε).", min=1),
    ] = None,
    motion: Annotated[
        int,
        typer.Option(
            help="Simulate the N best grasps again and record them in motion (timeline "
            "'motion'); about a second each.",
            min=0,
        ),
    ] = 0,
    show_motion: Annotated[
        bool, typer.Option("--show-motion", help="Open on the grasps in motion (needs --motion).")
    ] = False,
) -> None:
    """Review the grasps found, best ε first, on a `grasp` timeline (← → step through them):
    each grasp framed from the side its fingers face (see-through hand, contacts, friction
    cones, the hold test per direction), every grasp at a glance coloured by verification or
    ε, and a card with the verification first.

    Open a saved file later with `rerun FILE.rrd`.
    """
    from grasp_rl.viz.replay import default_output, load_grasp_set, write_replay
    from grasp_rl.viz.viewer import WebViewer, has_display, spawn_viewer

    if serve and spawn:
        raise ConfigError("choose one of --serve and --spawn")
    if show_motion and not motion:
        raise ConfigError("--show-motion needs grasps in motion: add --motion N")
    for flag, port in (("--web-port", web_port), ("--grpc-port", grpc_port)):
        if not 0 <= port <= 65535:
            raise ConfigError(f"{flag} must lie within 0..65535, got {port}")
    if spawn and not has_display():
        raise ConfigError("--spawn needs a display (no DISPLAY or WAYLAND_DISPLAY); use --serve")
    grasps = load_grasp_set(source)
    out = save if save is not None else default_output(source)
    if not out.parent.is_dir():
        raise OutputError(f"cannot write {out}: {out.parent} is not a folder")
    summary = write_replay(grasps, out, at=grasp, motion=motion, show_motion=show_motion)
    print(f"{summary.grasps} grasps (best ε {summary.best_epsilon:.4f}) -> {summary.path}")
    if summary.motions:
        print(f"{summary.motions} in motion (timeline 'motion'), {summary.motion_s:.1f} s")
    if spawn:
        spawn_viewer(out)
        return
    if serve:
        viewer = WebViewer(out, web_port=web_port, grpc_port=grpc_port)
        url = viewer.start()
        # A terminated command must not leave the server behind: SIGTERM unwinds like Ctrl-C.
        signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
        try:
            print(f"web viewer: {url}")
            print("(add &renderer=webgl to the URL where the browser lacks WebGPU; Ctrl-C stops)")
            sys.stdout.flush()
            viewer.wait()
        except KeyboardInterrupt:
            pass
        finally:
            viewer.stop()
