"""Device-clock estimation for a sensor whose packets carry no timestamp (the Myo's IMU stream).

The Myo samples its IMU on its own crystal at a nominal 50 Hz (period ``T`` close to 20 ms, off by the
crystal's tolerance, ~0.01-0.1 %) but sends no time or counter. The host stamps each notification on
arrival, and arrival = production time + latency, latency >= a constant minimum: BLE delivers
notifications only at connection events, so they come in bursts (several packets within a millisecond,
then a gap of one connection interval), plus operating-system jitter. Both only ever *add* delay. Packets
can be lost.

:class:`DeviceClock` estimates for every packet its production time on the host clock,
``t = b + n * T``, with ``n`` the device sample index (lost packets skip indices). The constant minimum
latency is unobservable and is absorbed into ``b``, so every arrival lies on or above the line; the
*relative latency* of a packet is ``r = arrival - (b + n T) >= 0``.

- **Offset** ``b``: a lower envelope of ``arrival - n T``. It is lowered at once when a packet arrives
  below the line and rises slowly (``relax_s_per_s``, 2 ms per s) so that it follows a rising latency
  floor and a small period error.
- **Period** ``T``: per block of ``block_size`` packets the earliest point (smallest ``arrival - n T``)
  is kept; ``T`` is the median of the slopes between envelope points at least half the ring apart
  (Theil-Sen over long baselines, robust to a mis-numbered point), over the last ``n_blocks`` blocks,
  clamped to ``max_period_error`` around nominal; the nominal period is used until 3 blocks are in.
- **Spread** ``S``: the 99th percentile of a histogram of relative latencies (1 ms bins, forgotten
  with a time constant of ~10 blocks; packets enter it when they leave the check window, so after any
  late renumbering). A percentile, not the maximum, so that a few mis-numbered packets cannot inflate
  it. The histogram is also the latency likelihood for counting losses.
- **Index of an arrival** (maximum likelihood against the current line, no lookahead): the next index
  ``n + 1`` is taken unless the no-loss hypothesis is implausible, i.e. the arrival is later than the
  expected slot by more than ``spread_factor * S + T / 2`` (3 S + T / 2) *and* not earlier than the
  slot after it (an arrival earlier than the next slot cannot follow a loss). Then the number of lost
  packets ``k >= 1`` is the one whose remaining latency ``r - k T`` is most likely under the histogram
  (ties: fewest losses). So 1.5-3 ms of exponential jitter (``S`` ~ 7-14 ms) does not produce a loss.
- **Hidden losses** (a loss inside the normal latency spread is not declared at once): when every
  packet in the last ``W`` (``W = max(loss_window, 2 S / T + 3)`` packets, a few connection intervals)
  sits at least ``late_loss_fraction * T`` above the line, the index was ``k`` too low; it is raised
  (reported with ``late=True``; the stamps of up to ``W`` packets before were early by ``k`` periods).
- **Over-counted losses**: a packet more than ``T / 2`` below the line within ``W`` packets of a declared
  loss means the loss count was too high; the line is lowered by whole periods (the stamps from then on
  are right; the indices keep the offset, as emitted indices never go back).

The output is causal, O(1) per packet (O(``n_blocks^2`` + histogram bins) once per block), non-decreasing
and never after the arrival.

Limits (physical, not of this estimator): the constant minimum latency cannot be known, and when the BLE
connection interval is an exact multiple of ``T`` the phase between production and delivery stays
fixed for minutes, so the offset of the stamps can be up to one period and changes only slowly. A loss
hidden inside the latency spread of a bursty link is only found at the window check.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_HIST_BIN_S = 0.001  # latency histogram bin width, s
_HIST_BINS = 250  # 0 .. 0.25 s
_HIST_DECAY = 0.9  # per block: forgets with a time constant of ~10 blocks
_SPREAD_QUANTILE = 0.99  # the plausible latency spread: robust to a few mis-numbered packets


@dataclass(frozen=True, slots=True)
class ClockStamp:
    """The estimate for one packet.

    ``t_s``: estimated production time on the host clock, s. ``index``: device sample index since the
    last (re)sync. ``n_lost``: packets judged lost just before this one (0 normally). ``late``: the loss
    was found at a window check, after stamps that were already given out.
    """

    t_s: float
    index: int
    n_lost: int = 0
    late: bool = False


class DeviceClock:
    """Online lower-envelope estimate of a timestamp-less sensor's clock (see module docstring).

    ``period_s``: nominal sample period (0.02 s for the Myo's 50 Hz). ``block_size``: packets per
    envelope block (50 = 1 s). ``n_blocks``: blocks in the period fit and the spread memory (10 = 10 s).
    ``max_period_error``: clamp of the estimated period around nominal (0.002 = 0.2 %, twice a
    crystal's tolerance). ``loss_window``: the least number of packets that must all sit
    ``late_loss_fraction * T`` above the line to reveal a hidden loss (5; more for a wide latency
    spread). ``initial_max_delay_s``: assumed latency spread before one block has been seen (0.1 s,
    above any BLE connection interval the Myo accepts). ``spread_factor``: how far beyond the largest
    latency spread an arrival must be to declare a loss at once (3). ``relax_s_per_s``: upward drift of

    offset, s per s (0.002, above the 1 ms/s of a 0.1 % period error before the period is fitted).
    """

    def __init__(
        self,
        period_s: float = 0.02,
        *,
        block_size: int = 50,
        n_blocks: int = 10,
        max_period_error: float = 0.002,
        loss_window: int = 5,
        late_loss_fraction: float = 0.75,
        initial_max_delay_s: float = 0.1,
        spread_factor: float = 3.0,
        relax_s_per_s: float = 0.002,
    ) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0, got {period_s}")
        if block_size < 2 or n_blocks < 3:
            raise ValueError(f"block_size must be >= 2 and n_blocks >= 3, got {block_size}, {n_blocks}")
        if loss_window < 2:
            raise ValueError(f"loss_window must be >= 2, got {loss_window}")
        if not 0.5 <= late_loss_fraction < 1.0:
            raise ValueError(f"late_loss_fraction must be in [0.5, 1), got {late_loss_fraction}")
        if not (spread_factor >= 1.0 and relax_s_per_s >= 0.0 and initial_max_delay_s > 0.0):
            raise ValueError(
                "need spread_factor >= 1, relax_s_per_s >= 0, initial_max_delay_s > 0, got "
                f"{spread_factor}, {relax_s_per_s}, {initial_max_delay_s}"
            )
        self.nominal_period_s = float(period_s)
        self.block_size = int(block_size)
        self.n_blocks = int(n_blocks)
        self.max_period_error = float(max_period_error)
        self.loss_window = int(loss_window)
        self.late_loss_fraction = float(late_loss_fraction)
        self.initial_max_delay_s = float(initial_max_delay_s)
        self.spread_factor = float(spread_factor)
        self.relax_s_per_s = float(relax_s_per_s)
        self.reset()

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget everything, including the period estimate."""
        self._T = self.nominal_period_s
        self.resync()

    def resync(self) -> None:
        """Start a new line (after a disconnect: the sample phase is new) but keep the period estimate."""
        self._b = 0.0
        self._n: int | None = None
        self._last_a = -math.inf
        self._last_t = -math.inf
        self._ring: deque[tuple[int, float]] = deque(maxlen=self.n_blocks)  # block envelope points
        self._spread = self.initial_max_delay_s
        self._window: deque[tuple[int, float]] = deque()  # last W packets (index, arrival)
        self._w = max(self.loss_window, math.ceil(2.0 * self._spread / self._T) + 3)
        self._hist = np.zeros(_HIST_BINS)
        self._last_loss_n: int | None = None
        self._start_block()

    def _start_block(self) -> None:
        self._blk_count = 0
        self._blk_min_o = math.inf
        self._blk_min_n = 0
        self._blk_min_a = 0.0

    @property
    def period_s(self) -> float:
        """Current estimate of the device's sample period, s."""
        return self._T

    @property
    def rate_hz(self) -> float:
        """Current estimate of the device's sample rate, Hz."""
        return 1.0 / self._T

    @property
    def spread_s(self) -> float:
        """99th percentile of the recent relative latencies (the plausible latency spread), s."""
        return self._spread

    # ---------------------------------------------------------------- update
    def update(self, arrival_s: float) -> ClockStamp:
        """Take one packet's host arrival time (s, non-decreasing) and return its :class:`ClockStamp`."""
        a = float(arrival_s)
        if not math.isfinite(a):
            raise ValueError(f"arrival time must be finite, got {arrival_s!r}")
        if a < self._last_a:
            raise ValueError(f"arrival times must be non-decreasing: {a!r} after {self._last_a!r}")
        T = self._T
        lost = 0
        late = 0
        if self._n is None:
            n = 0
            self._b = a
        else:
            self._b += self.relax_s_per_s * (a - self._last_a)
            n = self._n + 1
            d = a - (self._b + n * T)
            if d > self.spread_factor * self._spread + 0.5 * T and d >= 0.9 * T:
                lost = self._ml_losses(d)
                n += lost
                d -= lost * T
                self._last_loss_n = n
                # packets just before this one that sit a period or more above the line were already
                # after (part of) this loss, hidden at the time: renumber them before they leave the
                # window, or their latency (~T) enters the histogram, inflates the spread and hides the
                # next losses (found by hypothesis: 9 % losses, no jitter, spread stuck at 20 ms, index
                # 3 off at the end); the indices already given out keep theirs
                self._renumber_late_run(lost)
            if d < 0.0:
                if d < -0.5 * T and self._recent_loss():
                    self._renumber_before(self._last_loss_n, round(-d / T))  # type: ignore[arg-type]
                self._b += d
        self._last_a = a
        self._window.append((n, a))
        while len(self._window) > self._w:
            self._retire(*self._window.popleft())
        if len(self._window) >= self._w:
            b = self._b
            r_min = min(pa - (b + pn * T) for pn, pa in self._window)
            if r_min >= self.late_loss_fraction * T:
                late = max(1, round(r_min / T))
                self._renumber_window(late)
                n += late
        self._n = n
        o = a - n * T
        if o < self._blk_min_o:
            self._blk_min_o, self._blk_min_n, self._blk_min_a = o, n, a
        t = min(self._b + n * T, a)
        t = max(t, self._last_t)
        self._last_t = t
        self._blk_count += 1
        if self._blk_count >= self.block_size:
            self._close_block()
        return ClockStamp(t_s=t, index=n, n_lost=lost + late, late=late > 0)

    def _ml_losses(self, d: float) -> int:
        """Number of lost packets (>= 1) for a packet ``d`` s later than its expected slot.

        Candidates leave a remaining latency in ``[-T/10, S]``; the most likely one under the latency
        histogram wins (ties: the fewest losses). Without a candidate: the one leaving the least latency.
        """
        T = self._T
        k_hi = max(1, math.floor((d + 0.1 * T) / T))
        k_lo = max(1, math.ceil((d - self._spread) / T))
        if k_lo >= k_hi:
            return k_hi
        best_k, best_p = k_lo, -1.0
        for k in range(k_lo, k_hi + 1):
            p = self._hist[min(_HIST_BINS - 1, max(0, int((d - k * T) / _HIST_BIN_S)))]
            if p > best_p:
                best_k, best_p = k, p
        return best_k

    def _recent_loss(self) -> bool:
        return (
            self._last_loss_n is not None and bool(self._window) and self._last_loss_n >= self._window[0][0]
        )

    def _renumber_before(self, n_from: int, k: int) -> None:
        """The loss declared at index ``n_from`` was ``k`` too many: shift what came before it by ``k``."""
        self._window = deque((pn + k if pn < n_from else pn, pa) for pn, pa in self._window)
        self._ring = deque(
            ((pn + k if pn < n_from else pn, pa) for pn, pa in self._ring), maxlen=self.n_blocks
        )
        if self._blk_min_n < n_from:
            self._blk_min_n += k
            self._blk_min_o -= k * self._T
        self._last_loss_n = None

    def _renumber_window(self, k: int) -> None:
        """A hidden loss of ``k`` packets before the whole window: raise the window's indices by ``k``."""
        self._raise_window_from(0, k)
        self._last_loss_n = None

    def _raise_window_from(self, first: int, k: int) -> None:
        """Raise the indices of the window's packets from position ``first`` on by ``k`` (and the
        block's earliest point with them when it is one of those packets)."""
        n_first = self._window[first][0]
        self._window = deque(
            (pn + k, pa) if i >= first else (pn, pa) for i, (pn, pa) in enumerate(self._window)
        )
        if self._blk_min_n >= n_first:
            self._blk_min_n += k
            self._blk_min_o -= k * self._T

    def _renumber_late_run(self, max_k: int) -> None:
        """Raise the indices of the newest run of window packets that sit at least ``late_loss_fraction
        * T`` above the line (the packets after a loss that was not declared) by the whole periods of
        their smallest lead, at most ``max_k`` (window only; emitted indices keep theirs)."""
        b, T, lim = self._b, self._T, self.late_loss_fraction * self._T
        pending = list(self._window)
        first = len(pending)
        while first > 0 and pending[first - 1][1] - (b + pending[first - 1][0] * T) >= lim:
            first -= 1
        if first == len(pending):
            return
        lead = min(pa - (b + pn * T) for pn, pa in pending[first:])
        self._raise_window_from(first, min(max_k, max(1, round(lead / T))))

    def _retire(self, n: int, a: float) -> None:
        """A packet leaves the check window: its index is final; record its relative latency."""
        r = max(0.0, a - (self._b + n * self._T))
        self._hist[min(_HIST_BINS - 1, int(r / _HIST_BIN_S))] += 1.0

    def _close_block(self) -> None:
        """End a block: store its envelope point, refit the period, update the spread and window."""
        self._ring.append((self._blk_min_n, self._blk_min_a))
        if len(self._ring) >= 3:
            pts = list(self._ring)
            m = len(pts)
            h = (m + 1) // 2
            slopes = [
                (pts[j][1] - pts[i][1]) / (pts[j][0] - pts[i][0])
                for i in range(m)
                for j in range(i + h, m)
                if pts[j][0] != pts[i][0]
            ]
            if slopes:
                lo = self.nominal_period_s * (1.0 - self.max_period_error)
                hi = self.nominal_period_s * (1.0 + self.max_period_error)
                T_new = min(max(float(np.median(slopes)), lo), hi)
                if self._n is not None:
                    self._b += self._n * (self._T - T_new)  # pivot the line at the current index
                self._T = T_new
        cum = np.cumsum(self._hist)
        if cum[-1] > 0.0:  # the 99th percentile of the recent relative latencies (upper bin edge)
            self._spread = (int(np.searchsorted(cum, _SPREAD_QUANTILE * cum[-1])) + 1) * _HIST_BIN_S
        self._w = max(self.loss_window, math.ceil(2.0 * self._spread / self._T) + 3)
        self._hist *= _HIST_DECAY
        self._start_block()

    # ----------------------------------------------------------------- batch
    def process(self, arrivals_s: FloatArray) -> tuple[FloatArray, IntArray, IntArray]:
        """Arrival times ``(N,)`` -> estimated times ``(N,)`` s, indices ``(N,)``, lost counts ``(N,)``.

        Equal to a loop of :meth:`update` (state carries over between calls).
        """
        arr = np.asarray(arrivals_s, dtype=float)
        if arr.ndim != 1:
            raise ValueError(f"arrivals must be 1-D, got shape {arr.shape}")
        t = np.empty(len(arr))
        idx = np.empty(len(arr), dtype=np.int64)
        lost = np.empty(len(arr), dtype=np.int64)
        for i, a in enumerate(arr):
            try:
                s = self.update(float(a))
            except ValueError as exc:
                raise ValueError(f"arrival sample {i}: {exc}") from None
            t[i], idx[i], lost[i] = s.t_s, s.index, s.n_lost
        return t, idx, lost
