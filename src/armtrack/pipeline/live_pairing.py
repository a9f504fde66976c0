"""Time-aligned sample pairs for the live heading corrector: each forearm sample with the upper arm at
its instant.

The elbow's constraint compares the two sensors at one instant. Live, the two bands stream
independently: each samples on its own crystal (the two sample grids have any phase), and their
packets arrive interleaved, in BLE bursts and with jitter, so the newest upper-arm sample when a
forearm sample arrives can be a period or more older than it, or newer. Pairing each forearm sample
with whatever upper sample came last feeds the corrector a pair that is up to a period apart: a lag
that biases its axis fits and its heading. Measured through :class:`~armtrack.pipeline.live_solver.
VqfArmSolver` on the DIODEM pairs resampled to 50 Hz (docs/live.md): rigid s3-s4 1.74-1.76 deg with
the newest upper sample, 0.54 paired; foam s3-s4 7.35-10.57 against 6.46.

:class:`ForearmPairing` keeps the last few upper-arm samples (time on the clock both sensors share,
``q_world_from_upper``, gyroscope, accelerometer) and a queue of forearm samples waiting for an upper
sample at or after their time. Each waiting forearm sample is released by one rule:

* an upper sample at or after it is in: paired with the upper arm interpolated at its time (slerp
  for the orientation, linear for rates and accelerations), unless the two samples around it are
  more than two waits apart (a gap in the upper stream: no interpolation across it);
* otherwise, once it is ``max_wait_s`` older than the newest time seen (the upper band stalled):
  paired with the nearest upper sample propagated by its gyroscope, if that is at most
  ``max_wait_s`` away;
* no upper sample that close (none yet, or the band gone): dropped; once pairs have started, its
  step is added to the next released pair's ``dt_s``, so the corrector's clock still counts the time
  it did not see (its drift model widens over it).

Pairs come out in the forearm's order, at most ``max_wait_s`` late: the heading offset they drive
changes over tens of seconds, and the corrector already runs a few samples behind in its thread
(:mod:`armtrack.pipeline.live_heading`). A clock that goes back (a restart) releases everything
waiting by the same rule and starts over.

Conventions: times in seconds on the shared clock, ``q_world_from_*`` scalar first, rad/s, m/s^2.
"""

from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.quat import qconj_mult, qmult, quat_from_rotvec, rotvec_from_quat

FloatArray = NDArray[np.float64]

#: Seconds a forearm sample waits for an upper-arm sample at or after its time: above a period plus a
#: BLE connection interval or two (the usual skew of two bands, 20-50 ms at 50 Hz), and below the
#: live pipeline's 0.25 s after which a band counts as disconnected.
MAX_WAIT_S = 0.1
#: Upper-arm samples kept for interpolation (a forearm sample is at most ``MAX_WAIT_S`` old).
HISTORY = 16


class SamplePair(NamedTuple):
    """One corrector input: both sensors at the forearm sample's instant (``dt_s``: its step)."""

    q_world_from_upper: FloatArray
    q_world_from_forearm: FloatArray
    gyr_upper_rad_s: FloatArray
    gyr_forearm_rad_s: FloatArray
    acc_upper_m_s2: FloatArray
    acc_forearm_m_s2: FloatArray
    dt_s: float | None


class _Sample(NamedTuple):
    t_s: float
    q: FloatArray
    gyr: FloatArray
    acc: FloatArray
    dt_s: float | None = None


def _vec(x: ArrayLike) -> FloatArray:
    return np.array(x, dtype=float).reshape(3)


class ForearmPairing:
    """Forearm samples paired with the upper arm at their instants (see module docstring)."""

    def __init__(self, max_wait_s: float = MAX_WAIT_S, history: int = HISTORY) -> None:
        if not max_wait_s > 0:
            raise ValueError(f"max_wait_s must be positive, got {max_wait_s}")
        if history < 2:
            raise ValueError(f"history must be at least 2 samples, got {history}")
        self.max_wait_s = float(max_wait_s)
        self._upper: deque[_Sample] = deque(maxlen=int(history))
        self._waiting: deque[_Sample] = deque()
        self._now_s = -math.inf
        self._unseen_dt_s = 0.0
        self._paired_any = False
        #: forearm samples released with an extrapolated upper arm (it had stalled), and dropped
        #: (no upper sample yet, or none within ``max_wait_s``)
        self.extrapolated = 0
        self.dropped = 0

    def reset(self) -> None:
        """Forget all samples (the counters are kept)."""
        self._upper.clear()
        self._waiting.clear()
        self._now_s = -math.inf

    @property
    def waiting(self) -> int:
        """Forearm samples not yet released."""
        return len(self._waiting)

    def add_upper(
        self, t_s: float, q_world_from_upper: ArrayLike, gyr_rad_s: ArrayLike, acc_m_s2: ArrayLike
    ) -> list[SamplePair]:
        """Take one upper-arm sample; return the pairs it releases (list of :class:`SamplePair`)."""
        t = float(t_s)
        out: list[SamplePair] = []
        if self._upper and t < self._upper[-1].t_s:
            out += self._flush()
        q = np.array(q_world_from_upper, dtype=float).reshape(4)
        self._upper.append(_Sample(t, q, _vec(gyr_rad_s), _vec(acc_m_s2)))
        return out + self._release(t)

    def add_forearm(
        self,
        t_s: float,
        q_world_from_forearm: ArrayLike,
        gyr_rad_s: ArrayLike,
        acc_m_s2: ArrayLike,
        dt_s: float | None = None,
    ) -> list[SamplePair]:
        """Take one forearm sample (``dt_s``: its step, passed on to the corrector); return the pairs
        released now (list of :class:`SamplePair`), this sample's among them once an upper sample at
        or after its time is in."""
        t = float(t_s)
        out: list[SamplePair] = []
        if self._waiting and t < self._waiting[-1].t_s:
            out += self._flush()
        q = np.array(q_world_from_forearm, dtype=float).reshape(4)
        self._waiting.append(_Sample(t, q, _vec(gyr_rad_s), _vec(acc_m_s2), dt_s))
        return out + self._release(t)

    def _release(self, t_s: float) -> list[SamplePair]:
        self._now_s = max(self._now_s, t_s)
        out = []
        while self._waiting:
            f = self._waiting[0]
            after = bool(self._upper) and self._upper[-1].t_s >= f.t_s
            if not after and self._now_s - f.t_s <= self.max_wait_s:
                break  # an upper sample at or after it may still come
            self._waiting.popleft()
            pairs = self._release_one(f)
            if pairs and not after:
                self.extrapolated += 1
            out += pairs
        return out

    def _release_one(self, f: _Sample) -> list[SamplePair]:
        upper = self._upper_at(f.t_s)
        if upper is None:
            self._drop(f)
            return []
        return [self._pair(f, upper)]

    def _flush(self) -> list[SamplePair]:
        """A clock went back: release everything waiting with the upper samples so far, start over."""
        out = [pair for f in self._waiting for pair in self._release_one(f)]
        self.reset()
        return out

    def _drop(self, f: _Sample) -> None:
        self.dropped += 1
        if self._paired_any and f.dt_s is not None:  # before the first pair the corrector has no clock
            self._unseen_dt_s += f.dt_s

    def _upper_at(self, t_s: float) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """The upper arm at ``t_s``: interpolated between the samples around it (at most two waits
        apart), else the nearest one propagated by its gyroscope if it is at most ``max_wait_s``
        away; None when no upper sample is that close (the band was gone)."""
        ups = self._upper
        if not ups:
            return None
        for a, b in zip(reversed(list(ups)[:-1]), reversed(ups), strict=False):
            if a.t_s <= t_s <= b.t_s:
                if b.t_s - a.t_s > 2.0 * self.max_wait_s:
                    break  # a gap in the upper stream: no interpolation across it
                if b.t_s <= a.t_s:
                    return b.q, b.gyr, b.acc
                w = (t_s - a.t_s) / (b.t_s - a.t_s)
                # slerp: a turned by the fraction w of the rotation from a to b (shortest way)
                q = qmult(a.q, quat_from_rotvec(w * rotvec_from_quat(qconj_mult(a.q, b.q))))
                return q, a.gyr + w * (b.gyr - a.gyr), a.acc + w * (b.acc - a.acc)
        near = min(ups, key=lambda u: abs(u.t_s - t_s))
        step = t_s - near.t_s
        if abs(step) > self.max_wait_s:
            return None
        return qmult(near.q, quat_from_rotvec(near.gyr * step)), near.gyr, near.acc

    def _pair(self, f: _Sample, upper: tuple[FloatArray, FloatArray, FloatArray]) -> SamplePair:
        q_u, g_u, a_u = upper
        self._paired_any = True
        dt = f.dt_s
        if self._unseen_dt_s and dt is not None:
            dt, self._unseen_dt_s = dt + self._unseen_dt_s, 0.0
        return SamplePair(q_u, f.q, g_u, f.gyr, a_u, f.acc, dt)
