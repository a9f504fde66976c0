"""The web app with NiceGUI's browserless ``User``: live page, buttons, recording, replay, token."""

from __future__ import annotations

import asyncio
import os
import re
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

import httpx
import pytest

pytest.importorskip("nicegui")

from nicegui import core, ui
from nicegui.testing.general import nicegui_reset_globals, prepare_simulation
from nicegui.testing.user import User

from armtrack.app.controller import LiveController
from armtrack.app.main import TokenMiddleware, build_app, check_host_token, is_loopback
from armtrack.core.recording_long import read_long_samples
from armtrack.pipeline.live_sources import SimLiveSource


@asynccontextmanager
async def app_user(ctrl: LiveController) -> AsyncIterator[User]:
    """Like ``nicegui.testing.user_simulation``, but with armtrack's pages built for ``ctrl``."""
    with nicegui_reset_globals():
        os.environ["NICEGUI_USER_SIMULATION"] = "true"
        try:
            prepare_simulation()
            build_app(ctrl)
            ui.run(storage_secret="test")
            async with (
                core.app.router.lifespan_context(core.app),
                httpx.AsyncClient(transport=httpx.ASGITransport(core.app), base_url="http://test") as client,
            ):
                yield User(client)
        finally:
            os.environ.pop("NICEGUI_USER_SIMULATION", None)


def frames_of(user: User) -> int:
    label = user.find(marker="frame-counter").elements.pop()
    m = re.match(r"frames (\d+)", label.text)
    assert m, label.text
    return int(m.group(1))


def text_of(user: User, marker: str) -> str:
    return user.find(marker=marker).elements.pop().text


async def wait_for_text(user: User, marker: str, pattern: str, timeout_s: float = 5.0) -> None:
    try:
        await wait_for(lambda: re.search(pattern, text_of(user, marker)) is not None, timeout_s)
    except AssertionError:
        raise AssertionError(f"{marker}: {text_of(user, marker)!r} does not match {pattern!r}") from None


async def wait_for(cond, timeout_s: float = 5.0) -> None:
    for _ in range(int(timeout_s / 0.05)):
        if cond():
            return
        await asyncio.sleep(0.05)
    raise AssertionError("condition not met in time")


@pytest.mark.asyncio
async def test_live_page_shows_moving_arm_bands_and_buttons(tmp_path: Path) -> None:
    ctrl = LiveController(lambda: SimLiveSource(seed=1), recordings_dir=tmp_path, source_name="sim")
    async with app_user(ctrl) as user:
        await user.open("/")
        await user.should_see(marker="arm-scene")
        for text in ("Calibrate", "Reset heading", "Record", "Disconnect"):
            await user.should_see(text)
        await wait_for(lambda: frames_of(user) > 10)
        n1 = frames_of(user)
        await wait_for(lambda: frames_of(user) > n1 + 10)
        await wait_for_text(user, "band-upper", r"upper: connected \| battery 100% \| \d+\.\d Hz")
        await wait_for_text(user, "band-forearm", r"forearm: connected")
        # the simulated session starts with the arm still: VQF takes each gyroscope's bias from it
        for band in ("band-upper", "band-forearm"):
            await wait_for_text(user, band, r"\| gyro bias: from a rest$", timeout_s=10.0)
        await wait_for_text(user, "heading-status", r"^elbow heading: (learning|corrected)")
        # guided calibration starts with "hold still"
        user.find(marker="calibrate").click()
        await wait_for_text(user, "calib-message", "(?i)still")
        # disconnect stops the frames, connect restarts them
        user.find("Disconnect").click()
        await wait_for(lambda: not ctrl.connected)
        await user.should_see("Connect")
        user.find("Connect").click()
        await wait_for(lambda: ctrl.connected)


@pytest.mark.asyncio
async def test_record_button_writes_raw_samples_in_the_long_format(tmp_path: Path) -> None:
    ctrl = LiveController(lambda: SimLiveSource(seed=2), recordings_dir=tmp_path, source_name="sim")
    async with app_user(ctrl) as user:
        await user.open("/")
        await wait_for(lambda: ctrl.pipeline is not None and ctrl.pipeline.frames > 5)
        user.find(marker="record").click()
        await wait_for(lambda: ctrl.recording)
        n0 = ctrl.pipeline.frames
        await wait_for(lambda: ctrl.pipeline.frames > n0 + 25)
        await wait_for_text(user, "record-status", "recording .*armtrack-")
        user.find(marker="record").click()
        await wait_for(lambda: not ctrl.recording)
        files = list(tmp_path.glob("armtrack-*.csv"))
        assert len(files) == 1
        long = read_long_samples(files[0])
        assert len(long.samples["upper"].t_host) >= 20 and len(long.samples["forearm"].t_host) >= 20
        assert long.meta["source"] == "sim"
        # and the replay page plays it back with a slider
        await user.open("/replay")
        user.find(marker="path").type(str(files[0]))
        user.find(marker="load").click()
        await wait_for_text(user, "replay-status", r"\d+ frames")
        await wait_for_text(user, "replay-readout", r"t \d+\.\d\d s \| flexion")


@pytest.mark.asyncio
async def test_replay_page_reports_a_missing_file(tmp_path: Path) -> None:
    ctrl = LiveController(lambda: SimLiveSource(seed=2), recordings_dir=tmp_path, source_name="sim")
    async with app_user(ctrl) as user:
        await user.open("/replay")
        user.find(marker="path").type(str(tmp_path / "nope.csv"))
        user.find(marker="load").click()
        await wait_for_text(user, "replay-status", "cannot load: .*nope.csv")


def test_loopback_and_token_rules() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")
    assert check_host_token("127.0.0.1", None) is None
    generated = check_host_token("0.0.0.0", None)
    assert generated and len(generated) >= 16
    assert check_host_token("0.0.0.0", "my-secret-token") == "my-secret-token"


@pytest.mark.asyncio
async def test_token_middleware_rejects_requests_without_the_token() -> None:
    async def app(scope, receive, send):
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b"ok"})

    guarded = TokenMiddleware(app, "s3cret-token")

    async def get(url: str, cookie: str | None = None) -> httpx.Response:
        headers = {"cookie": cookie} if cookie else {}
        async with httpx.AsyncClient(transport=httpx.ASGITransport(guarded), base_url="http://x") as c:
            return await c.get(url, headers=headers)

    assert (await get("/")).status_code == 403
    assert (await get("/?token=wrong")).status_code == 403
    r = await get("/?token=s3cret-token")
    assert r.status_code == 200 and "armtrack_token=s3cret-token" in r.headers["set-cookie"]
    assert (await get("/other", "armtrack_token=s3cret-token")).status_code == 200
    assert (await get("/other", "armtrack_token=nope")).status_code == 403


@pytest.mark.asyncio
async def test_reconnecting_leaves_no_heading_worker_threads_behind(tmp_path: Path) -> None:
    import threading

    def workers() -> int:
        return sum(t.name == "heading-corrector" and t.is_alive() for t in threading.enumerate())

    before = workers()
    ctrl = LiveController(lambda: SimLiveSource(seed=3), recordings_dir=tmp_path, source_name="sim")
    for _ in range(3):
        await ctrl.connect()
        await wait_for(lambda: ctrl.pipeline is not None and ctrl.pipeline.frames > 5)
    assert workers() == before + 1  # the running session's only
    await ctrl.disconnect()
    assert workers() == before
    assert ctrl.pipeline is not None and ctrl.pipeline.latest is not None  # the last frame stays on show
