"""The replay in a real browser: `grasp-rl replay FILE --serve` serves the web viewer on
127.0.0.1, headless Chromium (Debian's, driven by Playwright) opens it with WebGL, and the
screenshots must show what a person reviews: a side grasp and a top grasp of the mug framed by
their cameras (the object covering at least a tenth of the 3D view, the hand's links and the
contacts in their colours), the whole set at a glance coloured by verification, a grasp in
motion, and the search of a training run as palm paths.

Nothing leaves the machine: every request that is not to 127.0.0.1 is aborted (the viewer's
fonts, telemetry and update checks). Set GRASP_RL_REPLAY_SCREENSHOT=FOLDER to keep the
screenshots there (docs/replay-*.png and docs/train.png are made this way).
"""

from __future__ import annotations

import colorsys
import contextlib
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
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
if not CHROMIUM.is_file():
    pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium)", allow_module_level=True)
sync_api = pytest.importorskip(
    "playwright.sync_api", reason="playwright is not installed (pip install playwright)"
)

from grasp_sets import MUG_GRASPS, grasp_file  # noqa: E402
from PIL import Image  # noqa: E402  (rerun-sdk depends on Pillow)

from grasp_rl.training.cascade import CascadeRun  # noqa: E402
from grasp_rl.training.config import ObjectConfig, TrainConfig  # noqa: E402
from grasp_rl.viz import style  # noqa: E402
from grasp_rl.viz.training_log import TrainingLogger  # noqa: E402
from grasp_rl.viz.viewer import WebViewer  # noqa: E402

VIEWPORT = {"width": 960, "height": 600}
FIRST_FRAME_S = 60.0
MIN_PIXELS = 400
MIN_OBJECT_SHARE = 0.10
LOOPBACK = re.compile(r"^(https?|wss?)://127\.0\.0\.1[:/]")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader"]


def hue_mask(
    image: np.ndarray, rgb: tuple[int, int, int], width_deg: float = 12.0, chroma: float = 0.45
) -> np.ndarray:
    """(H, W) pixels of `image` (H, W, 3) with the hue of `rgb` (any shading), saturated."""
    a = image.astype(float) / 255.0
    hi, lo = a.max(axis=2), a.min(axis=2)
    c = hi - lo
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    safe = np.where(c > 0, c, 1.0)
    hue = (
        np.select(
            [hi == r, hi == g],
            [((g - b) / safe) % 6.0, (b - r) / safe + 2.0],
            default=(r - g) / safe + 4.0,
        )
        * 60.0
    )  # degrees
    target = colorsys.rgb_to_hsv(*(v / 255.0 for v in rgb))[0] * 360.0
    off = np.abs((hue - target + 180.0) % 360.0 - 180.0)
    return (c > chroma * hi) & (hi > 0.15) & (off < width_deg)


def seen_through(rgb: tuple[int, int, int]) -> tuple[int, int, int]:
    """A see-through hand colour as it shows over the dark background."""
    a = style.HAND_ALPHA / 255.0
    return tuple(int(a * c + (1 - a) * b) for c, b in zip(rgb, style.BACKGROUND, strict=True))


def hand_mask(image: np.ndarray, see_through: bool = True) -> np.ndarray:
    colours = style.HAND_PART_COLORS.values()
    masks = [hue_mask(image, seen_through(c) if see_through else c, 8.0) for c in colours]
    return np.logical_or.reduce(masks)


def view_box(image: np.ndarray, x0: float, x1: float, y0: float = 0.0, y1: float = 1.0):
    """The bounding box (top, bottom, left, right) of the 3D view within the given fractions
    of the screenshot: what is not the viewer's light chrome (panels, title bars)."""
    h, w = image.shape[:2]
    part = image[int(y0 * h) : int(y1 * h), int(x0 * w) : int(x1 * w)].astype(int)
    scene = part.min(axis=2) < 215  # the chrome is white, its borders light grey
    rows = np.flatnonzero(scene.sum(axis=1) > 0.5 * scene.shape[1])
    cols = np.flatnonzero(scene.sum(axis=0) > 0.5 * scene.shape[0])
    assert rows.size and cols.size, "no 3D view on screen"
    return (
        int(y0 * h) + rows[0],
        int(y0 * h) + rows[-1] + 1,
        int(x0 * w) + cols[0],
        int(x0 * w) + cols[-1] + 1,
    )


def crop(image: np.ndarray, box) -> np.ndarray:
    top, bottom, left, right = box
    return image[top:bottom, left:right]


def as_image(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def test_hue_mask_finds_shaded_colours_and_nothing_else():
    shades = np.array(
        [[[int(c * f) for c in style.OBJECT_COLOR] for f in (0.3, 0.6, 1.0)]], np.uint8
    )
    assert hue_mask(shades, style.OBJECT_COLOR).all()
    assert not hue_mask(shades, style.HAND_COLOR).any()
    greys = np.array([[[v, v, v] for v in (0, 90, 200, 255)]], np.uint8)
    assert not hue_mask(greys, style.OBJECT_COLOR).any()
    # each kind of thing has a hue of its own: no mask finds another's colour
    kinds = [
        style.OBJECT_COLOR,
        style.CONTACT_COLOR,
        style.HELD_ALL,
        style.DROPPED,
        *map(seen_through, style.HAND_PART_COLORS.values()),
    ]
    patch = np.array([kinds], np.uint8)
    assert not hue_mask(patch, style.OBJECT_COLOR)[0, 1:].any()
    assert not hue_mask(patch, style.CONTACT_COLOR)[0, [0, 2, 3, 4, 5, 6, 7]].any()
    assert hand_mask(patch)[0, 4:].all() and not hand_mask(patch)[0, :4].any()


@pytest.fixture(scope="module")
def mug_file(tmp_path_factory) -> Path:
    """The mug with a side grasp (rank 1) and a top grasp into the cup (rank 2), verified."""
    return grasp_file(tmp_path_factory.mktemp("mug"), "mug", MUG_GRASPS)


def _port_answers(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.2):
            return True
    except OSError:
        return False


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


def open_page(browser, url: str):
    """A page on `url` that may reach 127.0.0.1 only."""
    page = browser.new_page(viewport=VIEWPORT)
    page.route(
        lambda u: not (LOOPBACK.match(u) or u.startswith(("data:", "blob:"))),
        lambda route: route.abort(),
    )
    page.goto(url + "&renderer=webgl")
    return page


def settle(page, measure, ready, frames: int = 2) -> np.ndarray:
    """Screenshots until `ready(counts)` and the last `frames` counts agree within 2 %: the
    viewer draws the static meshes first and poses the rest as it streams in."""
    deadline = time.monotonic() + FIRST_FRAME_S
    history: list[tuple[int, ...]] = []
    while True:
        page.mouse.move(850, 90)  # the viewer repaints on input (here over the card's text)
        page.mouse.move(860, 95)
        image = as_image(page.screenshot())
        try:
            counts = measure(image)
        except AssertionError:  # not drawn yet
            counts = ()
        history.append(counts)
        steady = False
        if counts and len(history) >= frames and all(history[-frames:]):
            last = np.array(history[-frames:], dtype=float)
            steady = bool(np.all(np.ptp(last, axis=0) <= 0.02 * np.maximum(last.max(axis=0), 1)))
        if (counts and ready(counts) and steady) or time.monotonic() > deadline:
            return image
        time.sleep(1.0)


def keep(image: np.ndarray, name: str, tmp_path: Path) -> Path:
    path = tmp_path / name
    Image.fromarray(image).save(path)
    folder = os.environ.get("GRASP_RL_REPLAY_SCREENSHOT")
    if folder:
        shutil.copyfile(path, Path(folder) / name)
    return path


def grasp_counts(image: np.ndarray) -> tuple[int, int, int, int]:
    """Object, hand and contact pixels in the grasp view (the left part), and its area."""
    view = crop(image, view_box(image, 0.0, 0.598, 0.05, 0.95))
    return (
        int(hue_mask(view, style.OBJECT_COLOR).sum()),
        int(hand_mask(view).sum()),
        int(hue_mask(view, style.CONTACT_COLOR, 10.0).sum()),
        view.shape[0] * view.shape[1],
    )


def overview_counts(image: np.ndarray) -> tuple[int, int]:
    """Object and held-green marker pixels in the overview (the right column's 3D view)."""
    view = crop(image, view_box(image, 0.62, 1.0, 0.3, 0.85))
    return int(hue_mask(view, style.OBJECT_COLOR).sum()), int(hue_mask(view, style.HELD_ALL).sum())


def check_grasp(counts: tuple[int, int, int, int], name: str, shot: Path) -> None:
    obj, hand, contacts, area = counts
    assert obj >= MIN_OBJECT_SHARE * area, f"{name}: object {obj} of {area} px ({shot})"
    assert hand >= MIN_PIXELS, f"{name}: hand {hand} px ({shot})"
    assert contacts >= MIN_PIXELS // 4, f"{name}: contacts {contacts} px ({shot})"


def serve(*args: object) -> tuple[subprocess.Popen, str]:
    """`grasp-rl replay ... --serve` on free ports; returns the process and the viewer URL."""
    command = [sys.executable, "-c", "from grasp_rl.cli import main; main()"]
    server = subprocess.Popen(
        [*command, "replay", *map(str, args), "--serve", "--web-port", "0", "--grpc-port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: `stop` can always end the viewer too
    )
    for line in server.stdout:
        match = re.search(r"web viewer: (http://127\.0\.0\.1:\d+/\S+)", line)
        if match:
            return server, match.group(1)
    raise AssertionError(server.stderr.read())


def stop(server: subprocess.Popen, url: str) -> None:
    """Ctrl-C the command; it must stop the viewer it started and free its ports."""
    server.send_signal(signal.SIGINT)
    try:
        assert server.wait(timeout=60) == 0  # generous: a busy machine is slow to shut down
    finally:
        with contextlib.suppress(ProcessLookupError):  # whatever is left of the group goes
            os.killpg(server.pid, signal.SIGKILL)
    web_port = int(re.search(r"127\.0\.0\.1:(\d+)/", url).group(1))
    grpc_port = int(re.search(r"127\.0\.0\.1%3A(\d+)", url).group(1))
    assert not _port_answers(web_port) and not _port_answers(grpc_port)


def test_the_served_replay_frames_each_grasp_and_shows_the_set(mug_file, browser, tmp_path):
    server, url = serve(mug_file, "--grasp", "1", "--save", tmp_path / "mug.rrd")
    try:
        page = open_page(browser, url)
        shots = {}
        ready = lambda c: c[0] >= MIN_OBJECT_SHARE * c[3] and c[1] >= MIN_PIXELS  # noqa: E731
        image = settle(page, grasp_counts, ready)
        shots["side"] = (image, grasp_counts(image))
        page.mouse.click(850, 120)  # focus the viewer (on the card), then step the grasps
        for _ in range(2):
            page.keyboard.press("ArrowRight")
            time.sleep(0.5)
        image = settle(page, grasp_counts, ready)
        shots["top"] = (image, grasp_counts(image))
        page.close()
    finally:
        stop(server, url)
    for name, (image, counts) in shots.items():
        check_grasp(counts, f"{name} grasp", keep(image, f"replay-{name}.png", tmp_path))
    image = shots["side"][0]
    obj, held = overview_counts(image)
    shot = keep(crop(image, view_box(image, 0.62, 1.0, 0.3, 0.85)), "replay-overview.png", tmp_path)
    assert obj >= MIN_PIXELS and held >= MIN_PIXELS // 4, (obj, held, shot)
    # the two grasps are seen from different sides: the pictures differ
    side, top = (np.asarray(hand_mask(s[0]), bool) for s in shots.values())
    assert (side ^ top).sum() > MIN_PIXELS


def test_the_grasp_in_motion_and_the_search_as_a_path(mug_file, browser, tmp_path):
    server, url = serve(mug_file, "--motion", "1", "--show-motion", "--save", tmp_path / "m.rrd")
    try:
        page = open_page(browser, url)

        def motion_counts(image: np.ndarray) -> tuple[int, int]:
            view = crop(image, view_box(image, 0.0, 0.598, 0.05, 0.8))
            return int(hue_mask(view, style.OBJECT_COLOR).sum()), int(
                hand_mask(view, see_through=False).sum()
            )

        image = settle(page, motion_counts, lambda c: min(c) >= MIN_PIXELS)
        page.close()
    finally:
        stop(server, url)
    obj, hand = motion_counts(image)
    shot = keep(image, "replay-motion.png", tmp_path)
    assert obj >= MIN_PIXELS and hand >= MIN_PIXELS, (obj, hand, shot)

    # the default method, the cascade, in its stages: a short run that finds some grasps
    config = dataclasses.replace(TrainConfig(), object=ObjectConfig(name="cylinder"), episodes=80)
    (tmp_path / "run").mkdir()
    run = CascadeRun(config, tmp_path / "run")
    logger = TrainingLogger.for_run(run)
    run.on_episode = logger.on_episode
    run.run(progress=False)
    logger.close()
    outcomes = [style.OUTCOME_COLORS[k] for k in ("new", "missed", "no-closure")]

    def search_counts(image: np.ndarray) -> tuple[int, int]:
        view = crop(image, view_box(image, 0.0, 0.598, 0.05, 0.95))
        paths = sum(int(hue_mask(view, c, 8.0).sum()) for c in outcomes)
        return int(hue_mask(view, style.OBJECT_COLOR).sum()), paths

    with WebViewer(logger.path, web_port=0, grpc_port=0) as viewer:
        page = open_page(browser, viewer.url)
        image = settle(page, search_counts, lambda c: min(c) >= MIN_PIXELS // 4)
        page.close()
    obj, drawn = search_counts(image)
    shot = keep(image, "train.png", tmp_path)
    assert obj >= MIN_PIXELS // 4 and drawn >= MIN_PIXELS // 4, (obj, drawn, shot)
