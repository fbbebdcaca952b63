"""Showing a recording: the web viewer served on this machine only, or the native viewer.

Both run the `rerun` executable that ships with the rerun-sdk wheel (the `rerun_cli`
package). `WebViewer` starts ``rerun --serve-web FILE --bind 127.0.0.1`` (an HTTP server for
the viewer's page and a gRPC server for the data, both on the loopback interface: Rerun's own
default binds every interface) and waits until both answer.
"""

from __future__ import annotations

import importlib.util
import os
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
from pathlib import Path

from grasp_rl.core.errors import GraspRLError

HOST = "127.0.0.1"
WEB_PORT = 9090
GRPC_PORT = 9876


class ViewerError(GraspRLError):
    """The viewer cannot be started (no display, port in use, no rerun executable)."""


def rerun_executable() -> Path:
    """The `rerun` binary shipped with the rerun-sdk wheel."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or not spec.submodule_search_locations:
        raise ViewerError(
            "the rerun viewer is not installed (the rerun-sdk package lacks rerun_cli)"
        )
    exe = Path(next(iter(spec.submodule_search_locations))) / (
        "rerun.exe" if sys.platform.startswith("win") else "rerun"
    )
    if not exe.is_file():
        raise ViewerError(f"the rerun viewer executable is missing: {exe}")
    return exe


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket() as s:
        s.bind((HOST, 0))
        return int(s.getsockname()[1])


def _check_free(port: int, flag: str) -> None:
    with socket.socket() as s:
        try:
            s.bind((HOST, port))
        except OSError:
            raise ViewerError(
                f"port {port} on {HOST} is in use; choose another with {flag}"
            ) from None


def _answers(port: int) -> bool:
    try:
        with socket.create_connection((HOST, port), timeout=0.2):
            return True
    except OSError:
        return False


def viewer_url(web_port: int, grpc_port: int, *, renderer: str | None = None) -> str:
    """The page that opens the web viewer on the recording served at `grpc_port`."""
    data = urllib.parse.quote(f"rerun+http://{HOST}:{grpc_port}/proxy", safe="")
    extra = f"&renderer={renderer}" if renderer else ""
    return f"http://{HOST}:{web_port}/?url={data}{extra}"


class WebViewer:
    """``rerun --serve-web`` of one .rrd file on 127.0.0.1, as a context manager.

    Args:
        rrd: the recording to serve.
        web_port: HTTP port of the viewer's page (0: a free one).
        grpc_port: gRPC port the page reads the recording from (0: a free one).
    """

    def __init__(self, rrd: Path, *, web_port: int = WEB_PORT, grpc_port: int = GRPC_PORT):
        if not rrd.is_file():
            raise ViewerError(f"{rrd}: no such recording")
        self.rrd = rrd
        self.web_port = web_port or free_port()
        self.grpc_port = grpc_port or free_port()
        if self.web_port == self.grpc_port:
            raise ViewerError(f"--web-port and --grpc-port must differ, both are {self.web_port}")
        self._process: subprocess.Popen[bytes] | None = None
        self._log = tempfile.TemporaryFile()

    @property
    def url(self) -> str:
        return viewer_url(self.web_port, self.grpc_port)

    def start(self, timeout: float = 30.0) -> str:
        """Start the server and wait until both ports answer; returns the viewer URL."""
        _check_free(self.web_port, "--web-port")
        _check_free(self.grpc_port, "--grpc-port")
        command = [
            str(rerun_executable()),
            "--serve-web",
            str(self.rrd),
            "--bind",
            HOST,
            "--port",
            str(self.grpc_port),
            "--web-viewer-port",
            str(self.web_port),
        ]
        self._process = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT
        )
        deadline = time.monotonic() + timeout
        while not (_answers(self.web_port) and _answers(self.grpc_port)):
            if self._process.poll() is not None:
                raise ViewerError(
                    f"the rerun web viewer exited ({self._process.returncode}): {self._tail()}"
                )
            if time.monotonic() > deadline:
                self.stop()
                raise ViewerError(f"the rerun web viewer did not start within {timeout:.0f} s")
            time.sleep(0.1)
        return self.url

    def _tail(self) -> str:
        self._log.seek(0)
        lines = self._log.read().decode(errors="replace").strip().splitlines()
        return lines[-1] if lines else "no output"

    def wait(self) -> int:
        """Block until the server exits (e.g. on Ctrl-C); returns its exit code."""
        assert self._process is not None, "start() first"
        return self._process.wait()

    def stop(self) -> None:
        """Stop the server (terminate, then kill after 5 s)."""
        p, self._process = self._process, None
        if p is not None and p.poll() is None:
            p.terminate()
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self._log.close()

    def __enter__(self) -> WebViewer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def has_display() -> bool:
    """Whether a native window can open here (always on macOS and Windows)."""
    if sys.platform == "darwin" or sys.platform.startswith("win"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def spawn_viewer(rrd: Path) -> None:
    """Open `rrd` in the native viewer, detached from this process."""
    if not has_display():
        raise ViewerError("--spawn needs a display (no DISPLAY or WAYLAND_DISPLAY); use --serve")
    subprocess.Popen(
        [str(rerun_executable()), str(rrd)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
