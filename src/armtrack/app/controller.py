"""The app's session controller: owns the live pipeline task, the recorder and the buttons' actions.

UI-free (no NiceGUI import) so it can be tested and driven headlessly. One controller serves every
browser tab: the pipeline runs once. Tabs subscribe with :meth:`LiveController.add_frame_listener`
to be told of each new frame (the 3D view is event-driven from it, rate-limited by
:class:`~armtrack.app.throttle.FrameThrottle`), and read the ring buffer from their own slow timers
(plots, status). The listeners survive a reconnect (a new pipeline).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from armtrack.core.frame import ArmFrame
from armtrack.pipeline.live import LivePipeline, Sink
from armtrack.pipeline.live_sources import LiveSource, make_source

log = logging.getLogger(__name__)


class LiveController:
    """Connect / disconnect, calibrate, reset heading, record (see module docstring).

    ``source_factory`` builds a fresh :class:`LiveSource` on every :meth:`connect` (``"sim"``,
    ``"myo"`` or a recording path are accepted as shorthand). ``recordings_dir`` is where
    :meth:`start_recording` puts files named ``armtrack-YYYYmmdd-HHMMSS.csv``; ``source_name`` is
    shown in the page header.
    """

    def __init__(
        self,
        source_factory: Callable[[], LiveSource] | str = "sim",
        *,
        sinks: Sequence[Sink] = (),
        recordings_dir: str | Path = "recordings",
        source_name: str | None = None,
    ) -> None:
        if isinstance(source_factory, str):
            name = source_factory
            self.source_name = name
            self._factory: Callable[[], LiveSource] = lambda: make_source(name)
        else:
            self.source_name = source_name or getattr(source_factory, "__name__", "custom")
            self._factory = source_factory
        self.sinks = list(sinks)
        self.recordings_dir = Path(recordings_dir)
        self.pipeline: LivePipeline | None = None
        self.task: asyncio.Task[Any] | None = None
        self.recorder: Any = None
        self.last_error: str = ""
        self._listeners: list[Callable[[ArmFrame], None]] = []
        self.listener_errors = 0

    # -- frame listeners ---------------------------------------------------------------------------
    def add_frame_listener(self, listener: Callable[[ArmFrame], None]) -> None:
        """Call ``listener(frame)`` for every new frame, in the pipeline task: it must return at once."""
        self._listeners.append(listener)

    def remove_frame_listener(self, listener: Callable[[ArmFrame], None]) -> None:
        """Stop calling ``listener`` (unknown listeners are ignored)."""
        if listener in self._listeners:
            self._listeners.remove(listener)

    def _fan_out(self, frame: ArmFrame) -> None:
        for listener in list(self._listeners):
            try:
                listener(frame)
            except Exception:  # a broken tab never stops capture
                self.listener_errors += 1
                if self.listener_errors == 1:
                    log.exception("frame listener %r failed; counting further failures", listener)

    # -- connection --------------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        """Whether the pipeline task is running."""
        return self.task is not None and not self.task.done()

    async def connect(self) -> None:
        """Start (or restart) the pipeline on a fresh source."""
        await self.disconnect()
        self.last_error = ""
        self.pipeline = LivePipeline(self._factory(), self.sinks, on_frame=self._fan_out)
        self.task = asyncio.create_task(self._run(self.pipeline), name="armtrack-live")

    async def _run(self, pipe: LivePipeline) -> None:
        try:
            await pipe.run()
        except asyncio.CancelledError:
            raise
        except Exception as exc:  # shown in the UI, not swallowed
            self.last_error = f"{type(exc).__name__}: {exc}"
            log.exception("live pipeline stopped")

    async def disconnect(self) -> None:
        """Stop the pipeline task (the recorder, if any, is stopped too)."""
        self.stop_recording()
        if self.task is not None and not self.task.done():
            self.task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self.task
        self.task = None
        if self.pipeline is not None:
            self.pipeline.close()  # its worker thread; the last frame stays on show

    # -- buttons -----------------------------------------------------------------------------------
    def calibrate(self) -> None:
        """Start the guided calibration (hold still, then flex the elbow)."""
        if self.pipeline is None:
            raise RuntimeError("connect first")
        self.pipeline.calibration.start()

    def reset_heading(self) -> None:
        """Take the current upper-arm heading as 'forward'."""
        if self.pipeline is None:
            raise RuntimeError("connect first")
        self.pipeline.solver.reset_heading()

    @property
    def recording(self) -> bool:
        """Whether raw samples are being recorded."""
        return self.recorder is not None

    def start_recording(self, path: str | Path | None = None) -> Path:
        """Record raw samples from now on (long format, crash-safe); returns the file path."""
        if self.pipeline is None:
            raise RuntimeError("connect first")
        if self.recorder is not None:
            return self.recorder.path
        from armtrack.sinks.recorder import RecorderSink

        if path is None:
            self.recordings_dir.mkdir(parents=True, exist_ok=True)
            path = self.recordings_dir / time.strftime("armtrack-%Y%m%d-%H%M%S.csv")
        meta = {"rate_hz": self.pipeline.rate_hz, "source": self.pipeline.source.name}
        self.recorder = RecorderSink(path, meta=meta)
        self.pipeline.add_raw_sink(self.recorder)
        return self.recorder.path

    def stop_recording(self) -> Path | None:
        """Stop recording; returns the file written (``None`` if none was running)."""
        rec, self.recorder = self.recorder, None
        if rec is None:
            return None
        if self.pipeline is not None:
            self.pipeline.remove_raw_sink(rec)
        rec.close()
        return rec.path
