"""The replay in a real browser: `grasp-rl replay RUN --serve` serves the web viewer on
127.0.0.1, headless Chromium (Debian's, driven by Playwright) opens it with WebGL, and the
screenshot must show the object and the hand in their colours.

Nothing leaves the machine: every request that is not to 127.0.0.1 is aborted (the viewer's
fonts, telemetry and update checks). Set GRASP_RL_REPLAY_SCREENSHOT=PATH to keep the
screenshot (docs/replay.png is made this way).
"""

from __future__ import annotations

import colorsys
import dataclasses
import io
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
if not CHROMIUM.is_file():
    pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium)", allow_module_level=True)
sync_api = pytest.importorskip(
    "playwright.sync_api", reason="playwright is not installed (pip install playwright)"
)

from PIL import Image  # noqa: E402  (rerun-sdk depends on Pillow)

from grasp_rl.training.agent_run import AgentRun  # noqa: E402
from grasp_rl.training.config import ObjectConfig, TrainConfig  # noqa: E402
from grasp_rl.viz.rerun_log import HAND_COLOR, OBJECT_COLOR  # noqa: E402

VIEWPORT = {"width": 960, "height": 600}
FIRST_FRAME_S = 40.0
MIN_PIXELS = 1000
LOOPBACK = re.compile(r"^(https?|wss?)://127\.0\.0\.1[:/]")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader"]


def hue_mask(image: np.ndarray, rgb: tuple[int, int, int], width_deg: float = 12.0) -> np.ndarray:
    """(H, W) pixels of `image` (H, W, 3) with the hue of `rgb` (any shading), saturated."""
    a = image.astype(float) / 255.0
    hi, lo = a.max(axis=2), a.min(axis=2)
    chroma = hi - lo
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    safe = np.where(chroma > 0, chroma, 1.0)
    hue = (
        np.select(
            [hi == r, hi == g],
            [((g - b) / safe) % 6.0, (b - r) / safe + 2.0],
            default=(r - g) / safe + 4.0,
        )
        * 60.0
    )  # degrees
    target = colorsys.rgb_to_hsv(*(c / 255.0 for c in rgb))[0] * 360.0
    off = np.abs((hue - target + 180.0) % 360.0 - 180.0)
    saturated = (chroma > 0.45 * hi) & (hi > 0.15)
    return saturated & (off < width_deg)


def colour_counts(png: bytes) -> tuple[int, int, np.ndarray]:
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))[40:]  # below the top bar
    return int(hue_mask(image, OBJECT_COLOR).sum()), int(hue_mask(image, HAND_COLOR).sum()), image


def test_hue_mask_finds_shaded_colours_and_nothing_else():
    shades = np.array([[[int(c * f) for c in OBJECT_COLOR] for f in (0.3, 0.6, 1.0)]], np.uint8)
    assert hue_mask(shades, OBJECT_COLOR).all() and not hue_mask(shades, HAND_COLOR).any()
    greys = np.array([[[v, v, v] for v in (0, 90, 200, 255)]], np.uint8)
    assert not hue_mask(greys, OBJECT_COLOR).any() and not hue_mask(greys, HAND_COLOR).any()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("run")
    config = dataclasses.replace(
        TrainConfig(), method="td-lambda", object=ObjectConfig(name="cylinder"), episodes=80, seed=1
    )
    run = AgentRun(config, folder)
    run.run(progress=False)
    assert len(run.grasp_set) >= 1, "the replay needs a grasp"
    return folder


def _steady(history: list[tuple[int, int]], frames: int = 2) -> bool:
    """The last `frames` colour counts agree within 2 %."""
    if len(history) < frames:
        return False
    last = np.array(history[-frames:], dtype=float)
    return bool(np.all(np.ptp(last, axis=0) <= 0.02 * last.max(axis=0)))


def _port_answers(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.2):
            return True
    except OSError:
        return False


def test_the_served_replay_draws_the_object_and_the_hand(run_dir, tmp_path):
    command = [sys.executable, "-c", "from grasp_rl.cli import main; main()"]
    server = subprocess.Popen(
        [*command, "replay", str(run_dir), "--serve", "--web-port", "0", "--grpc-port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    web_port = grpc_port = None
    try:
        url = None
        for line in server.stdout:
            match = re.search(r"web viewer: (http://127\.0\.0\.1:(\d+)/\S+)", line)
            if match:
                url, web_port = match.group(1), int(match.group(2))
                break
        assert url is not None, server.stderr.read()
        grpc_port = int(re.search(r"127\.0\.0\.1%3A(\d+)", url).group(1))
        assert _port_answers(web_port) and _port_answers(grpc_port)
        blocked: list[str] = []

        def only_loopback(route) -> None:
            request = route.request.url
            if LOOPBACK.match(request) or request.startswith(("data:", "blob:")):
                route.continue_()
            else:
                blocked.append(route.request.url)
                route.abort()

        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS
            )
            page = browser.new_page(viewport=VIEWPORT)
            page.route("**/*", only_loopback)
            page.goto(url + "&renderer=webgl")
            # The viewer draws the static meshes first (the hand at the origin) and poses the
            # hand once the rest has streamed in: wait until the picture holds still.
            deadline = time.monotonic() + FIRST_FRAME_S
            history: list[tuple[int, int]] = []
            while time.monotonic() < deadline:
                png = page.screenshot()
                obj, hand, image = colour_counts(png)
                history.append((obj, hand))
                if obj >= MIN_PIXELS and hand >= MIN_PIXELS and _steady(history):
                    break
                time.sleep(1.0)
            browser.close()
        (tmp_path / "replay.png").write_bytes(png)
        keep = os.environ.get("GRASP_RL_REPLAY_SCREENSHOT")
        if keep:
            shutil.copyfile(tmp_path / "replay.png", keep)
        assert obj >= MIN_PIXELS, f"object: {obj} px of its colour (screenshot {tmp_path})"
        assert hand >= MIN_PIXELS, f"hand: {hand} px of its colour (screenshot {tmp_path})"
        # both are drawn in the 3D view (the left part), not in the viewer's side panels
        ys, xs = np.nonzero(hue_mask(image, HAND_COLOR))
        assert np.median(xs) < 0.75 * image.shape[1]
        assert all("127.0.0.1" not in u for u in blocked)
    finally:
        server.send_signal(signal.SIGINT)
        try:
            assert server.wait(timeout=15) == 0
        finally:
            if server.poll() is None:
                server.kill()
    # the command stopped the viewer it started: its ports are free again
    assert web_port is not None and not _port_answers(web_port)
    assert not _port_answers(grpc_port)
