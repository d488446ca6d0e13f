"""Driving the lab from headless Chromium (Playwright with Debian's /usr/bin/chromium), for the
browser tests and the screenshots. Recipes from shared/BROWSER-TESTING.md: software WebGL
through SwiftShader, no environment map, no shadows, an ~800×500 viewport.
"""
from __future__ import annotations

import io
import shutil
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def chromium_available() -> bool:
    return Path(CHROMIUM).exists() or shutil.which("chromium") is not None


@contextmanager
def browser_page(url: str, width: int = 1000, height: int = 640, timeout_ms: int = 60_000):
    """A Playwright page on `url`, waited until viser's panel is there."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            page.set_default_timeout(timeout_ms)
            page.goto(url)
            page.get_by_role("tab", name="Pile").wait_for()
            yield page
        finally:
            browser.close()


def coloured_fraction(png: bytes, spread: int = 60) -> float:
    """Share of pixels whose RGB max - min exceeds `spread` (strong colour: a blank or grey canvas
    scores ~0)."""
    import imageio.v3 as iio

    img = np.asarray(iio.imread(io.BytesIO(png)))[..., :3].astype(np.int16)
    return float(np.mean(img.max(axis=2) - img.min(axis=2) > spread))


def canvas_png(page) -> bytes:
    return page.locator("canvas").first.screenshot()


def wait_until(predicate, timeout: float = 30.0, poll: float = 0.1) -> bool:
    end = time.perf_counter() + timeout
    while time.perf_counter() < end:
        if predicate():
            return True
        time.sleep(poll)
    return bool(predicate())
