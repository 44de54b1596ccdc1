"""The replay page in a real browser: Debian's chromium, headless, driven by playwright.

Checks that the page loads without console errors or network requests, that the scene is drawn
(the robot's joints are dark pixels on the light background of a screenshot), that the slider
moves the robot and that Play animates it. WebGL runs on chromium's software renderer
(SwiftShader). Skipped, with the reason, when chromium or playwright is absent; CI installs both:
``apt-get install -y chromium`` and ``pip install playwright`` (never ``playwright install``);
``TROCAR_REQUIRE_BROWSER=1`` turns the skip into a failure.
"""

from __future__ import annotations

import io
import os
import shutil

import numpy as np
import pytest

import trocar
from trocar.report.replay import write_replay_html

from . import synthetic_log

REQUIRED = os.environ.get("TROCAR_REQUIRE_BROWSER", "") not in ("", "0")
"""Set TROCAR_REQUIRE_BROWSER=1 (CI) to fail instead of skipping when the browser is missing."""


def _missing(reason: str) -> None:
    if REQUIRED:
        pytest.fail(f"TROCAR_REQUIRE_BROWSER is set but {reason}", pytrace=False)
    pytest.skip(reason, allow_module_level=True)


try:
    from playwright.sync_api import sync_playwright
except ImportError:  # pragma: no cover - depends on the environment
    _missing("playwright is not installed (pip install playwright)")


def _chromium() -> str | None:
    for candidate in (
        os.environ.get("TROCAR_CHROMIUM"),
        "/usr/bin/chromium",
        shutil.which("chromium"),
        shutil.which("chromium-browser"),
    ):
        if candidate and os.path.isfile(candidate) and os.access(candidate, os.X_OK):
            return candidate
    return None


CHROMIUM = _chromium()
if CHROMIUM is None:  # pragma: no cover - depends on the environment
    _missing("chromium is not installed (apt-get install -y chromium, or set TROCAR_CHROMIUM)")

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--enable-unsafe-swiftshader",  # WebGL on the software renderer (a local, trusted page)
]
VIEWPORT = {"width": 800, "height": 600}
BACKGROUND_RGB = np.array([0xF3, 0xF4, 0xF6]) / 255.0  # scene.background of the page


class Session:
    """One page of the replay in chromium, with what the page said and asked for."""

    def __init__(self, page, console, requests):
        self.page = page
        self.console = console
        self.requests = requests

    def state(self, expr: str):
        return self.page.evaluate(f"window.trocarReplay.{expr}")

    def wait_renders(self, n: int = 3) -> None:
        start = self.state("renders")
        self.page.wait_for_function(f"window.trocarReplay.renders >= {start + n}", timeout=20_000)

    def screenshot(self) -> np.ndarray:
        """RGB in [0, 1], (height, width, 3), CSS pixels (device scale factor 1)."""
        from matplotlib.image import imread

        png = self.page.screenshot(type="png")
        return imread(io.BytesIO(png), format="png")[..., :3]

    def joint_pixels(self) -> list[tuple[int, int]]:
        """Screen positions [CSS px] of the joint-frame origins at the current frame."""
        n = self.page.evaluate(
            "JSON.parse(document.getElementById('trocar-data').textContent).origins_per_frame"
        )
        points = []
        for j in range(n):
            x, y = self.state(f"screenPoint('joint', {j})")
            points.append((int(round(x)), int(round(y))))
        return points


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    robot = trocar.load_robot("d2m2")
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    write_replay_html(synthetic_log(duration_s=2.0), robot, path, fps=25)
    console: list[tuple[str, str]] = []
    requests: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS, timeout=60_000
        )
        try:
            page = browser.new_page(viewport=VIEWPORT, device_scale_factor=1)
            page.on("console", lambda m: console.append((m.type, m.text)))
            page.on("pageerror", lambda exc: console.append(("pageerror", str(exc))))

            def route(r):
                url = r.request.url
                if url.startswith("file:"):
                    r.continue_()
                else:  # the page must not need the network: record and refuse
                    requests.append(url)
                    r.abort()

            page.route("**/*", route)
            page.goto(path.as_uri(), wait_until="load")
            page.wait_for_function(
                "window.trocarReplay && window.trocarReplay.renders > 2", timeout=30_000
            )
            # the overlay panels are HTML, not the scene: hide them for the pixel checks
            page.add_style_tag(content="#info, #legend { display: none !important; }")
            yield Session(page, console, requests)
        finally:
            browser.close()


def _dark(image: np.ndarray, xy: tuple[int, int], radius: int = 2) -> bool:
    """A dark pixel (a joint sphere, a link) near ``xy``; the background and grid are light."""
    x, y = xy
    h, w, _ = image.shape
    if not (0 <= x < w and 0 <= y < h):
        return False
    patch = image[max(0, y - radius) : y + radius + 1, max(0, x - radius) : x + radius + 1]
    return bool(patch.mean(axis=2).min() < 0.35)


def test_page_loads_without_errors_or_network(session):
    errors = [(kind, text) for kind, text in session.console if kind in ("error", "pageerror")]
    assert errors == []
    assert session.requests == []
    assert session.state("frames") == 51
    assert session.state("frame") == 0
    assert session.page.evaluate("document.querySelectorAll('canvas').length") == 1


def test_scene_is_drawn(session):
    image = session.screenshot()
    canvas = image[: VIEWPORT["height"] - 56]  # above the control bar
    background = np.all(np.abs(canvas - BACKGROUND_RGB) < 0.02, axis=2)
    assert 0.02 < 1.0 - background.mean() < 0.9  # something drawn, not a blank or black page
    points = session.joint_pixels()
    drawn = [p for p in points if _dark(image, p)]
    assert len(drawn) == len(points), f"joint origins {points}, dark at {drawn}"


def test_slider_moves_the_robot(session):
    page = session.page
    page.focus("#slider")
    page.keyboard.press("Home")
    session.wait_renders()
    before = session.screenshot()
    joints_before = session.joint_pixels()
    page.keyboard.press("End")  # a user's move of the slider: an input event
    assert session.state("frame") == session.state("frames") - 1
    session.wait_renders()
    after = session.screenshot()
    joints_after = session.joint_pixels()
    moved = np.abs(after - before).max(axis=2) > 0.1
    assert moved[: VIEWPORT["height"] - 56].sum() > 300  # the drawing changed, not just the bar
    shift = np.hypot(*np.subtract(joints_after[-1], joints_before[-1]))
    assert shift > 5.0  # the wrist moved on the screen by more than 5 px ...
    assert _dark(after, joints_after[-1])
    readout = page.text_content("#r-t")
    assert readout.startswith("2.000")  # ... and the readout follows: t = 2 s at the end


def test_play_animates(session):
    page = session.page
    page.focus("#slider")
    page.keyboard.press("Home")
    page.select_option("#speed", "4")
    page.click("#play")
    assert session.state("playing") is True
    # 2 s of run at 4×: it plays through every frame and stops at the end
    page.wait_for_function(
        "!window.trocarReplay.playing && window.trocarReplay.frame === window.trocarReplay.frames - 1",
        timeout=20_000,
    )
    assert page.text_content("#play") == "Play"
