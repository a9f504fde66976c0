"""The live pipeline: a source's interleaved samples -> per-sample estimation -> arm frames -> UI + sinks.

One asyncio task reads the :class:`~armtrack.pipeline.live_sources.LiveSource`. For each item:

* a :class:`~armtrack.pipeline.live_sources.BandEvent` updates that band's :class:`BandStatus`;
* an ``ImuSample`` is stamped on arrival, mapped to the common host clock
  (:class:`~armtrack.pipeline.live_clock.ClockAligner`), counted for rate and gaps, handed to the raw
  sinks (the recorder), and fed to that sensor's orientation filter.

**Alignment (bounded latency, no added delay).** A frame is produced on every *forearm* sample, with
the latest upper-arm state propagated by its gyro to the forearm sample's time, forwards or
backwards (the upper band's newest sample can be older or newer: two crystals, BLE bursts), by at
most two sample periods (the heading corrector gets exactly paired samples instead:
:mod:`armtrack.pipeline.live_pairing`). When the forearm band is disconnected, frames are produced
on upper-arm samples instead, so the view never freezes; the frame's ``upper_connected`` /
``forearm_connected`` flags say which band is live. A band counts as disconnected after a
``disconnected`` event or ``stale_s`` (0.25 s, ~12 samples at 50 Hz: longer than any BLE retry
burst, short enough to show at once) without a sample.

Each frame is published to (1) :attr:`LivePipeline.latest` (the "latest pose" slot), (2)
:attr:`LivePipeline.history` (a ring buffer for the plots), (3) every sink's non-blocking
``submit(frame)``, and then (4) ``on_frame(frame)``, in this task. The app hangs its tabs' 3D views on
``on_frame``: each view is posed as a frame arrives, rate-limited to at most 30 Hz by the view itself
(``armtrack.app.throttle``), so the UI is event-driven but never sets the sensor clock. Sinks that
raise are counted and never stop capture; ``on_frame`` must return at once.

Latency figures: for every frame, the host time of the triggering sample's arrival and of the
frame's publication (after all ``submit`` calls returned) go into :attr:`LivePipeline.latency_s`.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from armtrack.core.frame import ArmFrame
from armtrack.core.sample import ImuSample
from armtrack.pipeline.live_calib import GuidedCalibration
from armtrack.pipeline.live_clock import ClockAligner, GapCounter
from armtrack.pipeline.live_solver import ArmSolver, VqfArmSolver
from armtrack.pipeline.live_sources import SENSORS, BandEvent, LiveSource, make_source

log = logging.getLogger(__name__)

__all__ = [
    "BandStatus",
    "LivePipeline",
    "LiveSource",
    "LiveStats",
    "Sink",
    "make_source",
    "run_live",
    "run_live_blocking",
]


class Sink(Protocol):
    """A frame consumer: ``submit`` must return at once (queue and drop, never block)."""

    def submit(self, item: Any) -> None: ...


@dataclass
class BandStatus:
    """One band as the UI shows it. ``rate_hz`` is measured over the last ~2 s of arrivals."""

    sensor: str
    connected: bool = False
    battery_pct: float = math.nan
    rate_hz: float = 0.0
    samples: int = 0
    gaps: int = 0
    lost_samples: int = 0
    last_arrival_s: float = math.nan
    _arrivals: deque[float] = field(default_factory=lambda: deque(maxlen=100))

    def note_arrival(self, t_host_s: float) -> None:
        """Count one sample arriving at host time ``t_host_s`` and update the measured rate."""
        self.samples += 1
        self.last_arrival_s = t_host_s
        self._arrivals.append(t_host_s)
        while len(self._arrivals) > 2 and t_host_s - self._arrivals[0] > 2.0:
            self._arrivals.popleft()
        span = self._arrivals[-1] - self._arrivals[0]
        self.rate_hz = (len(self._arrivals) - 1) / span if span > 0 else 0.0


@dataclass
class LiveStats:
    """Summary of a run: counts, and latency from sample arrival to frame publication (s)."""

    samples: dict[str, int]
    frames: int
    gaps: dict[str, int]
    lost_samples: dict[str, int]
    sink_errors: int
    duration_s: float
    latency_median_s: float
    latency_p99_s: float


class LivePipeline:
    """State of one live session (see module docstring). Feed it with :meth:`run` or :meth:`handle`."""

    def __init__(
        self,
        source: LiveSource,
        sinks: Sequence[Sink] = (),
        *,
        solver: ArmSolver | None = None,
        history_s: float = 20.0,
        stale_s: float = 0.25,
        on_frame: Callable[[ArmFrame], None] | None = None,
    ) -> None:
        self.source = source
        self.rate_hz = float(getattr(source, "rate_hz", 50.0))
        self.dt_s = 1.0 / self.rate_hz
        self.solver: Any = solver if solver is not None else VqfArmSolver(self.dt_s)
        self._owns_solver = solver is None
        self.sinks: list[Sink] = list(sinks)
        self.raw_sinks: list[Sink] = []
        self.on_frame = on_frame
        self.stale_s = stale_s
        self.latest: ArmFrame | None = None
        self.frames = 0
        self.history: deque[ArmFrame] = deque(maxlen=max(1, int(history_s * self.rate_hz)))
        self.bands = {n: BandStatus(n) for n in SENSORS}
        self.clocks = {n: ClockAligner() for n in SENSORS}
        self.gap_counters = {n: GapCounter(self.dt_s) for n in SENSORS}
        self.calibration = GuidedCalibration()
        self.latency_s: deque[float] = deque(maxlen=100_000)
        self.sink_errors = 0
        self.running = False
        self._t_aligned = {n: math.nan for n in SENSORS}
        self._t_dev_last = {n: math.nan for n in SENSORS}
        self._t_start = math.nan
        self._stop = asyncio.Event() if _has_loop() else None

    # -- raw sinks (recorder) ----------------------------------------------------------------------
    def add_raw_sink(self, sink: Sink) -> None:
        """Also hand every raw ``ImuSample`` to ``sink.submit`` as it arrives (the recorder)."""
        self.raw_sinks.append(sink)

    def remove_raw_sink(self, sink: Sink) -> None:
        """Stop handing samples to ``sink`` (it is not closed)."""
        if sink in self.raw_sinks:
            self.raw_sinks.remove(sink)

    # -- per item ----------------------------------------------------------------------------------
    def connected(self, sensor: str, now_s: float | None = None) -> bool:
        """Whether ``sensor`` is live: connected and a sample within ``stale_s``."""
        b = self.bands[sensor]
        if not b.connected:
            return False
        now = time.perf_counter() if now_s is None else now_s
        return not math.isnan(b.last_arrival_s) and now - b.last_arrival_s <= self.stale_s

    def handle(self, t_arrival_s: float, item: ImuSample | BandEvent) -> ArmFrame | None:
        """Process one item from the source; returns the frame it produced, if any."""
        if math.isnan(self._t_start):
            self._t_start = t_arrival_s
        if isinstance(item, BandEvent):
            self._handle_event(item)
            for sink in self.raw_sinks:
                self._submit(sink, item)
            return None
        sensor = item.sensor
        if sensor not in self.bands:
            raise ValueError(f"sample at t={item.t_s}: unknown sensor {sensor!r}, expected one of {SENSORS}")
        band = self.bands[sensor]
        band.connected = True
        band.note_arrival(t_arrival_s)
        lost = self.gap_counters[sensor].update(item.t_s)
        band.gaps = self.gap_counters[sensor].gaps
        band.lost_samples = self.gap_counters[sensor].lost_samples
        for sink in self.raw_sinks:
            self._submit(sink, item)
        prev = self._t_dev_last[sensor]
        dt = None if math.isnan(prev) else item.t_s - prev
        if dt is not None and dt <= 0:
            dt = None  # a clock restart: integrate one nominal period
        self._t_dev_last[sensor] = item.t_s
        self._t_aligned[sensor] = self.clocks[sensor].update(item.t_s, t_arrival_s)
        self.solver.update_sensor(item, dt_s=dt, t_s=self._t_aligned[sensor])
        if lost:
            log.debug("%s: %d samples lost before t=%.3f", sensor, lost, item.t_s)
        other = "upper" if sensor == "forearm" else "forearm"
        if sensor == "forearm" or not self.connected(other, t_arrival_s):
            return self._emit(sensor, other, t_arrival_s)
        return None

    def _handle_event(self, ev: BandEvent) -> None:
        band = self.bands.get(ev.sensor)
        if band is None:
            log.warning("event for unknown band %r ignored", ev.sensor)
            return
        if ev.kind == "connected":
            band.connected = True
        elif ev.kind == "disconnected":
            band.connected = False
        elif ev.kind == "battery" and ev.value is not None:
            band.battery_pct = float(ev.value)

    def _emit(self, sensor: str, other: str, t_arrival_s: float) -> ArmFrame:
        t = self._t_aligned[sensor]
        extrapolate = {}
        t_other = self._t_aligned[other]
        if not math.isnan(t_other):
            # forwards or backwards: the other band's newest sample may be older or newer than this one
            extrapolate[other] = min(max(t - t_other, -2.0 * self.dt_s), 2.0 * self.dt_s)
        frame = self.solver.frame(t - self._t_start, extrapolate)
        frame.upper_connected = self.connected("upper", t_arrival_s) and self.solver.ready("upper")
        frame.forearm_connected = self.connected("forearm", t_arrival_s) and self.solver.ready("forearm")
        frame.extra["t_arrival_s"] = t_arrival_s
        if self.calibration.active:
            gu, gf = self.solver.latest_gyr("upper"), self.solver.latest_gyr("forearm")
            self.calibration.update(t, gu, gf, frame.elbow_angle_deg, self.solver)
        self.frames += 1
        self.latest = frame
        self.history.append(frame)
        for sink in self.sinks:
            self._submit(sink, frame)
        if self.on_frame is not None:
            self.on_frame(frame)
        self.latency_s.append(time.perf_counter() - t_arrival_s)
        return frame

    def _submit(self, sink: Sink, item: Any) -> None:
        try:
            sink.submit(item)
        except Exception as exc:  # a broken sink never stops capture
            self.sink_errors += 1
            if self.sink_errors == 1:
                log.warning("sink %r failed (%s); counting further failures", sink, exc)

    # -- the task ----------------------------------------------------------------------------------
    def close(self) -> None:
        """Release what the pipeline started (the solver's worker thread, if it made the solver)."""
        close = getattr(self.solver, "close", None)
        if self._owns_solver and close is not None:
            close()

    def stop(self) -> None:
        """Ask :meth:`run` to return after the current item."""
        if self._stop is not None:
            self._stop.set()

    async def run(self, seconds: float | None = None) -> LiveStats:
        """Read the source until it ends, :meth:`stop` is called, or ``seconds`` of wall time passed."""
        self._stop = asyncio.Event()
        self.running = True
        t0 = time.perf_counter()
        stream = self.source.stream()
        try:
            async for t_arrival, item in stream:
                self.handle(t_arrival, item)
                if self._stop.is_set() or (seconds is not None and time.perf_counter() - t0 >= seconds):
                    break
        finally:
            self.running = False
            aclose = getattr(stream, "aclose", None)
            if aclose is not None:
                await aclose()
        return self.stats(time.perf_counter() - t0)

    def stats(self, duration_s: float) -> LiveStats:
        """The run's :class:`LiveStats` so far."""
        lat = np.asarray(self.latency_s) if self.latency_s else np.array([math.nan])
        return LiveStats(
            samples={n: b.samples for n, b in self.bands.items()},
            frames=self.frames,
            gaps={n: b.gaps for n, b in self.bands.items()},
            lost_samples={n: b.lost_samples for n, b in self.bands.items()},
            sink_errors=self.sink_errors,
            duration_s=duration_s,
            latency_median_s=float(np.median(lat)),
            latency_p99_s=float(np.percentile(lat, 99)),
        )


def _has_loop() -> bool:
    try:
        asyncio.get_running_loop()
    except RuntimeError:
        return False
    return True


async def run_live(
    source: LiveSource,
    sinks: Sequence[Sink],
    seconds: float | None = None,
    on_frame: Callable[[ArmFrame], None] | None = None,
) -> LiveStats:
    """Headless streaming: run the pipeline on ``source`` into ``sinks`` (``submit(frame)``).

    Returns when the source ends or after ``seconds`` of wall time. ``on_frame`` is called with every
    frame (in the pipeline task: keep it quick).
    """
    pipe = LivePipeline(source, sinks, on_frame=on_frame)
    try:
        return await pipe.run(seconds)
    finally:
        pipe.close()


def run_live_blocking(
    source: LiveSource | str,
    sinks: Sequence[Sink],
    seconds: float | None = None,
    on_frame: Callable[[ArmFrame], None] | None = None,
) -> LiveStats:
    """:func:`run_live` from synchronous code (``source`` may be a :func:`make_source` name)."""
    src = make_source(source) if isinstance(source, str) else source
    return asyncio.run(run_live(src, sinks, seconds, on_frame))
