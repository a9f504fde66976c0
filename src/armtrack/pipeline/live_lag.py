"""The lag between the two bands' streams, estimated while a live session runs.

Two bands on two Bluetooth LE links are put on the host clock each up to its own link's latency; what
is left between them is a lag the elbow's constraint reads as motion (:mod:`armtrack.kinematics.stream_lag`).
:class:`LiveLagWatch` keeps the last :data:`~armtrack.kinematics.stream_lag.ONLINE_WINDOW_S` of both
bands' raw samples and, at :func:`~armtrack.kinematics.stream_lag.online_due_s` after the first (10,
20, 40, 80, 160 s, then every :data:`~armtrack.kinematics.stream_lag.ONLINE_MAX_SPACING_S`, of the
forearm's clock), estimates the lag on them in a worker thread (up to 1-3 s
of one core per estimate), as ``process --online`` does
(:func:`~armtrack.kinematics.stream_lag.causal_lag_schedule`): :attr:`lag_s` becomes the latest
applied estimate, or 0 again where the data determine a lag under
:data:`~armtrack.kinematics.stream_lag.MIN_LAG_S`. The solver then pairs each forearm sample, stamped
``t``, with the upper arm at ``t - lag_s`` (:class:`~armtrack.pipeline.live_pairing.ForearmPairing`):
the instant it was measured.

The estimate wants one time base: the forearm's stamps, with the upper arm's samples interpolated at
them (linear, once, before the search: the same for every lag tried).

Conventions as :mod:`armtrack.kinematics.stream_lag`: ``lag_s`` > 0 when the forearm's stream is late.
"""

from __future__ import annotations

import threading
from collections import deque

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.kinematics.stream_lag import (
    MIN_LAG_S,
    ONLINE_FIRST_S,
    ONLINE_WINDOW_S,
    ForearmLag,
    estimate_forearm_lag,
    online_due_s,
    rows_at,
)

FloatArray = NDArray[np.float64]


class LiveLagWatch:
    """Both bands' recent samples and the lag between their streams (module docstring).

    ``rate_hz``: the bands' nominal rate (sizes the buffers); ``background``: estimate in a worker
    thread (False: inline, for tests and replays that want the same result every run).
    """

    def __init__(self, rate_hz: float, background: bool = True) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        size = int(np.ceil(ONLINE_WINDOW_S * rate_hz * 1.5)) + 10
        self._size = size
        self.background = background
        self._lock = threading.Lock()
        self.reset()

    def reset(self) -> None:
        """Forget all samples and the lag (a worker still running finishes into the void)."""
        with self._lock:
            self._buf: dict[str, deque[tuple[float, FloatArray, FloatArray]]] = {
                "upper": deque(maxlen=self._size),
                "forearm": deque(maxlen=self._size),
            }
            self._first_s: float | None = None
            self._due_s = float("inf")
            self._n_due = 0
            self._generation = getattr(self, "_generation", 0) + 1
            self._worker: threading.Thread | None = None
            #: the lag in use (s): the forearm's stream read this much later
            self.lag_s = 0.0
            #: every estimate made: ``(forearm time s, result)``
            self.estimates: list[tuple[float, ForearmLag]] = []

    def add(self, sensor: str, t_s: float, acc_m_s2: ArrayLike, gyr_rad_s: ArrayLike) -> None:
        """One raw sample of ``sensor`` ("upper" or "forearm") at ``t_s`` on the shared clock."""
        if sensor not in self._buf:
            raise ValueError(f"unknown sensor {sensor!r}: expected 'upper' or 'forearm'")
        t = float(t_s)
        buf = self._buf[sensor]
        if buf and t < buf[-1][0]:
            self.reset()  # a clock that went back: a new session
            buf = self._buf[sensor]
        buf.append(
            (t, np.array(acc_m_s2, dtype=float).reshape(3), np.array(gyr_rad_s, dtype=float).reshape(3))
        )
        if sensor != "forearm":
            return
        if self._first_s is None:
            self._first_s, self._due_s = t, t + online_due_s(0)
        if t >= self._due_s and (self._worker is None or not self._worker.is_alive()):
            while self._due_s <= t:  # the next due time after now (a busy worker skips one)
                self._n_due += 1
                self._due_s = self._first_s + online_due_s(self._n_due)
            self._start(t)

    def _start(self, t_now: float) -> None:
        snap = self._snapshot(t_now)
        if snap is None:
            return
        gen = self._generation
        if not self.background:
            self._estimate(gen, t_now, snap)
            return
        self._worker = threading.Thread(target=self._estimate, args=(gen, t_now, snap), daemon=True)
        self._worker.start()

    def _snapshot(self, t_now: float) -> tuple[FloatArray, ...] | None:
        """The last window as arrays on the forearm's stamps: ``(t, acc_u, gyr_u, acc_f, gyr_f)``."""
        up = [s for s in self._buf["upper"] if s[0] >= t_now - ONLINE_WINDOW_S - 1.0]
        fo = [s for s in self._buf["forearm"] if s[0] >= t_now - ONLINE_WINDOW_S]
        if len(up) < 10 or len(fo) < 10:
            return None
        tu = np.array([s[0] for s in up])
        tf = np.array([s[0] for s in fo])
        keep = (tf >= tu[0]) & (tf <= tu[-1])  # the upper arm interpolated, never extrapolated
        if keep.sum() < 10 or not np.all(np.diff(tu) > 0) or not np.all(np.diff(tf) > 0):
            return None
        tf = tf[keep]
        acc_f = np.array([s[1] for s in fo])[keep]
        gyr_f = np.array([s[2] for s in fo])[keep]
        acc_u = rows_at(tu, np.array([s[1] for s in up]), tf)
        gyr_u = rows_at(tu, np.array([s[2] for s in up]), tf)
        return tf, acc_u, gyr_u, acc_f, gyr_f

    def _estimate(self, generation: int, t_now: float, snap: tuple[FloatArray, ...]) -> None:
        est = estimate_forearm_lag(*snap)
        with self._lock:
            if generation != self._generation:
                return  # reset meanwhile
            self.estimates.append((t_now, est))
            if est.applied:
                self.lag_s = est.lag_s
            elif est.determined:
                self.lag_s = 0.0

    def wait(self, timeout_s: float | None = None) -> None:
        """Block until a running estimate has finished (tests, replays)."""
        worker = self._worker
        if worker is not None:
            worker.join(timeout_s)

    @property
    def status(self) -> str:
        """One line for the user on the two streams' lag."""
        if self.lag_s:
            late = "late" if self.lag_s > 0 else "early"
            ms = abs(self.lag_s) * 1e3
            return f"stream lag: the forearm band's stream is {ms:.0f} ms {late}; paired at its instants"
        if not self.estimates:
            return f"stream lag: not estimated yet (first after {ONLINE_FIRST_S:.0f} s of both bands)"
        last = self.estimates[-1][1]
        if last.determined:
            ms, floor = last.estimate_s * 1e3, MIN_LAG_S * 1e3
            return f"stream lag: {ms:.0f} ms, under {floor:.0f} ms: paired as stamped"
        return "stream lag: not determined by the motion so far: paired as stamped"
