"""Put two sensors' device clocks on one host clock, and count their gaps.

Each Myo stamps its samples with its own clock (or the driver stamps them on arrival); the two clocks
have different offsets and drift apart by tens of ppm. :class:`ClockAligner` maps one sensor's device
time ``t_dev`` to host time (``time.perf_counter`` seconds) with the classic minimum-delay estimate::

    offset_k = min(offset_{k-1} + relax_s_per_s * (h_k - h_{k-1}),  h_k - t_dev_k)
    t_host(t_dev) = t_dev + offset_k

The minimum of ``arrival - device time`` is the transport delay of the fastest packet; BLE jitter only
ever adds delay, so the minimum is a clean estimate, and the slow upward relaxation (default 1 ms per
second, i.e. 1000 ppm, far above crystal drift) lets it follow a clock that runs slow. A device clock
jump (backwards, or forward by more than ``reset_after_s``) restarts the estimate.

:class:`GapCounter` counts missing samples from the device-time steps: a step longer than 1.5 nominal
periods is a gap of ``round(step / period) - 1`` lost samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from armtrack.estimation.base import GAP_PERIODS, samples_lost


@dataclass
class ClockAligner:
    """Device time -> host time for one sensor (seconds; see module docstring)."""

    relax_s_per_s: float = 1e-3
    reset_after_s: float = 2.0
    offset_s: float = math.nan
    _last_host_s: float = math.nan
    _last_dev_s: float = math.nan

    def update(self, t_dev_s: float, t_host_s: float) -> float:
        """Take one sample's device time and host arrival time; return its time on the host clock."""
        jump = not math.isnan(self._last_dev_s) and (
            t_dev_s < self._last_dev_s or t_dev_s - self._last_dev_s > self.reset_after_s
        )
        raw = t_host_s - t_dev_s
        if math.isnan(self.offset_s) or jump:
            self.offset_s = raw
        else:
            relaxed = self.offset_s + self.relax_s_per_s * max(0.0, t_host_s - self._last_host_s)
            self.offset_s = min(relaxed, raw)
        self._last_host_s = t_host_s
        self._last_dev_s = t_dev_s
        return t_dev_s + self.offset_s

    def reset(self) -> None:
        """Forget the offset."""
        self.offset_s = math.nan
        self._last_host_s = math.nan
        self._last_dev_s = math.nan


@dataclass
class GapCounter:
    """Counts gaps and lost samples of one sensor from its device-time steps (period in s)."""

    period_s: float
    gaps: int = 0
    lost_samples: int = 0
    samples: int = 0
    _last_dev_s: float = math.nan

    def update(self, t_dev_s: float) -> int:
        """Take one sample's device time; return the number of samples lost just before it."""
        self.samples += 1
        lost = 0
        if not math.isnan(self._last_dev_s):
            step = t_dev_s - self._last_dev_s
            if (
                step > GAP_PERIODS * self.period_s
            ):  # the rule's threshold, so that no array is made per sample
                lost = int(samples_lost(step, self.period_s))
                self.gaps += 1
                self.lost_samples += lost
        self._last_dev_s = t_dev_s
        return lost
