"""End to end: ``armtrack demo`` served to headless Chromium; the 3D arm is drawn and it moves."""

from __future__ import annotations

import io
import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("playwright")
CHROMIUM = "/usr/bin/chromium"
pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).exists(), reason=f"{CHROMIUM} not installed"),
]

CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--enable-unsafe-swiftshader",
]  # fmt: skip

# runs `armtrack demo` through its command module, whether or not cli.main lists it yet
LAUNCHER = (
    "import argparse, sys; from armtrack.cli import demo_cmd; p = argparse.ArgumentParser(); "
    "s = p.add_subparsers(); demo_cmd.register(s); a = p.parse_args(sys.argv[1:]); sys.exit(a.func(a))"
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def demo_command(port: int, tmp: Path) -> list[str]:
    args = ["demo", "--no-browser", "--port", str(port), "--recordings", str(tmp)]
    from armtrack.cli import main as cli_main

    if "armtrack.cli.demo_cmd" in getattr(cli_main, "COMMAND_MODULES", ()):
        return [sys.executable, "-m", "armtrack.cli.main", *args]
    return [sys.executable, "-c", LAUNCHER, *args]


def orange_pixels(png: bytes) -> int:
    """Pixels of the forearm's colour (#e0883a, shaded) in a screenshot."""
    import matplotlib.image as mpimg

    img = mpimg.imread(io.BytesIO(png), format="png")[..., :3]
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.sum((r > 0.5) & (r - b > 0.25) & (g > 0.25 * r) & (g < 0.8 * r)))


@pytest.fixture
def demo_server(tmp_path: Path):
    port = free_port()
    # NiceGUI switches to its own test mode when it sees pytest's variables: hide them from the server
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST")}
    env["PYTHONUNBUFFERED"] = "1"
    proc = subprocess.Popen(
        demo_command(port, tmp_path), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env
    )
    url = f"http://127.0.0.1:{port}/"
    try:
        for _ in range(300):
            if proc.poll() is not None:
                pytest.fail(f"armtrack demo exited: {proc.stdout.read() if proc.stdout else ''}")
            try:
                with urllib.request.urlopen(url, timeout=1) as r:
                    if r.status == 200:
                        break
            except OSError:
                time.sleep(0.1)
        else:
            pytest.fail("armtrack demo did not answer within 30 s")
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


def test_demo_shows_a_moving_arm(demo_server: str, tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 1000})
            page.goto(demo_server)
            canvas = page.locator('[data-testid="arm-scene"] canvas').first
            canvas.wait_for(state="visible", timeout=20_000)
            counter = page.locator('[data-testid="frame-counter"]')
            sel = "[data-testid=frame-counter]"
            js = f"() => /frames [1-9][0-9]+/.test(document.querySelector('{sel}').innerText)"
            page.wait_for_function(js, timeout=20_000)
            first_count = counter.inner_text()
            # let three.js render the arm: software WebGL on a loaded 2-core machine can take seconds
            deadline = time.monotonic() + 15.0
            shot1 = canvas.screenshot()
            while orange_pixels(shot1) <= 100 and time.monotonic() < deadline:
                time.sleep(0.5)
                shot1 = canvas.screenshot()
            time.sleep(1.0)
            shot2 = canvas.screenshot()
            (tmp_path / "arm1.png").write_bytes(shot1)
            (tmp_path / "arm2.png").write_bytes(shot2)
            assert counter.inner_text() != first_count
            stats = json.load(urllib.request.urlopen(demo_server + "api/stats?window_s=2", timeout=5))
        finally:
            browser.close()
    assert orange_pixels(shot1) > 100, "the forearm is not in the picture"
    import matplotlib.image as mpimg

    a = mpimg.imread(io.BytesIO(shot1), format="png")[..., :3]
    b = mpimg.imread(io.BytesIO(shot2), format="png")[..., :3]
    changed = np.mean(np.any(np.abs(a - b) > 0.05, axis=-1))
    assert changed > 0.001, f"the scene did not move ({changed:.4%} of pixels changed)"
    # the scene updates reached the WebSocket, at most 30 per second (event-driven, rate-limited)
    queued, sent = stats["latency_arrival_to_scene"]["n"], stats["latency_arrival_to_scene_sent"]["n"]
    assert 1 <= sent <= queued + 1 and queued <= 2 * 30 + 1, stats
