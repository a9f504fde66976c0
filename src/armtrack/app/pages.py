"""The app's pages: ``/`` (live arm, plots, band status, buttons) and ``/replay`` (file + time slider).

Every tab builds its own elements and only *reads* the controller's pipeline. The sensor clock is the
pipeline task, never a UI timer:

* **3D view: event-driven, rate-limited.** Each tab registers a frame listener with the controller.
  A new frame goes through a :class:`~armtrack.app.throttle.FrameThrottle`: if at least
  :data:`~armtrack.app.throttle.VIEW_MIN_INTERVAL_S` (1/30 s) has passed since the tab's last scene
  update, the scene is posed at once, in the pipeline task right after the frame was published to the
  sinks, as one batched message (each further hop through the event loop measurably added to the
  latency's tail); otherwise the frame is skipped (at 50 Hz: every 2nd frame is shown, 25 Hz). No
  polling timer sits between a sample's arrival and the screen, so the latency is processing only.
* **Plots, frame counter, angles, calibration feedback** from the ring buffer at :data:`PLOT_HZ`;
  the plots only send their new points (:class:`~armtrack.app.plots.ScrollingPlots`).
* **Band status** and the **elbow-heading status** (learning the axes from the motion, or corrected)
  at :data:`STATUS_HZ`.

Markers for tests (NiceGUI ``User``: ``marker=``; browser: ``data-testid``): ``frame-counter`` (text
``frames N | elbow X deg``), ``band-upper`` / ``band-forearm``, ``calib-message``, ``heading-status``,
``record-status``, ``arm-scene``.
"""

from __future__ import annotations

import asyncio
import math
import tempfile
from pathlib import Path

from nicegui import events, ui

from armtrack.app.controller import LiveController
from armtrack.app.plots import ScrollingPlots
from armtrack.app.replay import load_replay_frames
from armtrack.app.scene import ArmScene
from armtrack.app.throttle import FrameThrottle
from armtrack.core.frame import ArmFrame

PLOT_HZ = 10.0
STATUS_HZ = 2.0
PLOT_WINDOW_S = 10.0
#: Plot points at least 0.08 s apart (12.5 points/s): smooth for human motion, a quarter of 50 Hz.
PLOT_MIN_DT_S = 0.08

ELBOW_SERIES = (("elbow_flexion_deg", "flexion"), ("elbow_pronation_deg", "pronation"))
SHOULDER_SERIES = (
    ("shoulder_plane_deg", "plane of elevation"),
    ("shoulder_elevation_deg", "elevation"),
    ("shoulder_rotation_deg", "axial rotation"),
)


def _fmt(v: float, unit: str = " deg") -> str:
    return f"{v:.1f}{unit}" if math.isfinite(v) else "-"


def frame_counter_text(frames: int, frame: ArmFrame | None) -> str:
    """The text of the ``frame-counter`` label."""
    elbow = frame.elbow_flexion_deg if frame is not None else math.nan
    return f"frames {frames} | elbow {_fmt(elbow)}"


def _band_text(ctrl: LiveController, sensor: str) -> str:
    pipe = ctrl.pipeline
    if pipe is None:
        return f"{sensor}: not connected"
    b = pipe.bands[sensor]
    state = "connected" if pipe.connected(sensor) else "disconnected"
    batt = f"{b.battery_pct:.0f}%" if math.isfinite(b.battery_pct) else "?"
    text = f"{sensor}: {state} | battery {batt} | {b.rate_hz:.1f} Hz | gaps {b.gaps} ({b.lost_samples} lost)"
    from_rest = getattr(pipe.solver, "bias_from_rest", None)
    if from_rest is not None and b.samples:
        text += (
            " | gyro bias: from a rest" if from_rest(sensor) else " | gyro bias: learning (hold still 2 s)"
        )
    return text


def _heading_text(ctrl: LiveController) -> str:
    pipe = ctrl.pipeline
    if pipe is None or not ctrl.connected:
        return "elbow heading: not connected"
    return str(getattr(pipe.solver, "heading_status", ""))


def register_pages(ctrl: LiveController) -> None:
    """Define ``/`` and ``/replay`` for the session ``ctrl``."""

    @ui.page("/")
    def live_page() -> None:
        with ui.row().classes("items-center w-full"):
            ui.label("armtrack").classes("text-2xl font-bold")
            ui.label(f"source: {ctrl.source_name}").classes("text-gray-500")
            ui.link("replay", "/replay")
            counter = ui.label(frame_counter_text(0, None)).mark("frame-counter")
            counter.props('data-testid="frame-counter"')
        with ui.row().classes("w-full no-wrap"):
            arm = ArmScene(640, 480)
            with ui.column().classes("grow"):
                bands = {
                    s: ui.label(_band_text(ctrl, s)).mark(f"band-{s}").classes("font-mono text-sm")
                    for s in ("upper", "forearm")
                }
                angles = ui.label("").classes("font-mono text-sm").mark("angles")
                with ui.row():
                    connect_btn = ui.button("Disconnect" if ctrl.connected else "Connect").mark("connect")
                    ui.button("Calibrate", on_click=lambda: _calibrate()).mark("calibrate")
                    ui.button("Reset heading", on_click=lambda: _reset_heading()).mark("reset-heading")
                    record_btn = ui.button("Record").mark("record")
                calib = ui.label("not calibrated").mark("calib-message").classes("text-blue-800")
                heading = ui.label(_heading_text(ctrl)).mark("heading-status").classes("text-sm")
                record_status = ui.label("not recording").mark("record-status").classes("text-sm")
                error = ui.label("").classes("text-red-700")
        plots = ScrollingPlots(
            (("Elbow", ELBOW_SERIES), ("Shoulder (ISB)", SHOULDER_SERIES)),
            window_s=PLOT_WINDOW_S,
            min_dt_s=PLOT_MIN_DT_S,
        )
        client = ui.context.client
        loop = asyncio.get_running_loop()

        async def _toggle_connect() -> None:
            if ctrl.connected:
                await ctrl.disconnect()
            else:
                await ctrl.connect()
            connect_btn.text = "Disconnect" if ctrl.connected else "Connect"

        def _calibrate() -> None:
            if ctrl.pipeline is None:
                ui.notify("connect first", type="warning")
                return
            ctrl.calibrate()

        def _reset_heading() -> None:
            if ctrl.pipeline is None:
                ui.notify("connect first", type="warning")
                return
            ctrl.reset_heading()
            ui.notify("heading reset: the arm's current direction is forward")

        def _toggle_record() -> None:
            if ctrl.recording:
                path = ctrl.stop_recording()
                ui.notify(f"recording saved: {path}")
            elif ctrl.pipeline is None:
                ui.notify("connect first", type="warning")
                return
            else:
                ctrl.start_recording()
            record_btn.text = "Stop recording" if ctrl.recording else "Record"

        connect_btn.on_click(_toggle_connect)
        record_btn.on_click(_toggle_record)

        def _pose(frame: ArmFrame) -> None:  # in the pipeline task, right after the frame was published
            if not client.is_deleted:
                arm.update(frame)  # ~0.2 ms: queues one message, never waits for the browser

        throttle: FrameThrottle[ArmFrame] = FrameThrottle(_pose, loop.call_later)
        ctrl.add_frame_listener(throttle.offer)

        def _forget() -> None:
            ctrl.remove_frame_listener(throttle.offer)
            throttle.close()

        client.on_delete(_forget)
        if ctrl.pipeline is not None:
            arm.update(ctrl.pipeline.latest)

        def _status_tick() -> None:
            for s, label in bands.items():
                label.text = _band_text(ctrl, s)
            error.text = ctrl.last_error
            heading.text = _heading_text(ctrl)
            if ctrl.recording:
                rec = ctrl.recorder
                record_status.text = f"recording {rec.path} ({rec.samples_written} samples)"
            else:
                record_status.text = "not recording"

        shown = {"pipeline": ctrl.pipeline}

        def _plot_tick() -> None:
            pipe = ctrl.pipeline
            if pipe is None:
                return
            if pipe is not shown["pipeline"]:  # reconnected: a new clock and ring buffer
                shown["pipeline"] = pipe
                plots.reset()
            counter.text = frame_counter_text(pipe.frames, pipe.latest)
            calib.text = pipe.calibration.message
            f = pipe.latest
            if f is not None:
                angles.text = " | ".join(
                    f"{label} {_fmt(getattr(f, attr))}" for attr, label in (*ELBOW_SERIES, *SHOULDER_SERIES)
                )
            plots.push(pipe.history)

        ui.timer(1.0 / PLOT_HZ, _plot_tick)
        ui.timer(1.0 / STATUS_HZ, _status_tick)

    @ui.page("/replay")
    def replay_page() -> None:
        state: dict[str, list[ArmFrame]] = {"frames": []}
        with ui.row().classes("items-center"):
            ui.label("armtrack replay").classes("text-2xl font-bold")
            ui.link("live", "/")
        with ui.row().classes("items-center w-full"):
            path_in = ui.input("result or recording file (path on this machine)").classes("w-96").mark("path")
            ui.button("Load", on_click=lambda: _load(path_in.value)).mark("load")
            ui.upload(label="or upload", auto_upload=True, on_upload=lambda e: _upload(e)).props(
                "accept=.csv"
            )
        status = ui.label("no file loaded").mark("replay-status")
        arm = ArmScene(640, 480)
        slider = ui.slider(min=0, max=1, step=1, value=0).classes("w-full").mark("slider")
        readout = ui.label("").classes("font-mono text-sm").mark("replay-readout")

        def _show(i: int) -> None:
            frames = state["frames"]
            if not frames:
                return
            f = frames[max(0, min(int(i), len(frames) - 1))]
            arm.update(f)
            readout.text = f"t {f.t:.2f} s | " + " | ".join(
                f"{label} {_fmt(getattr(f, attr))}" for attr, label in (*ELBOW_SERIES, *SHOULDER_SERIES)
            )

        def _load(path: str | Path | None, shown_name: str | None = None) -> None:
            try:
                frames = load_replay_frames(Path(str(path or "")).expanduser())
            except (OSError, ValueError) as exc:
                status.text = f"cannot load: {exc}"
                return
            state["frames"] = frames
            slider.props["max"] = len(frames) - 1
            slider.update()
            slider.value = 0
            span = frames[-1].t - frames[0].t
            status.text = f"{shown_name or path}: {len(frames)} frames, {span:.1f} s"
            _show(0)

        async def _upload(e: events.UploadEventArguments) -> None:
            tmp = Path(tempfile.mkdtemp(prefix="armtrack-replay-")) / Path(e.file.name).name
            await e.file.save(tmp)
            _load(tmp, e.file.name)

        slider.on_value_change(lambda e: _show(int(e.value or 0)))
