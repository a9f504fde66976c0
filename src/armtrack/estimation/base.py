"""The interface every orientation estimator follows.

An estimator turns one sensor's samples (SI units) into its orientation ``q_world_from_sensor``
(scalar first, world z up). It is a streaming stage: the constructor takes the nominal sample
period ``dt_s``; :meth:`update` takes one sample and returns the orientation after it;
:meth:`process` takes whole arrays and returns ``(N, 4)`` with the same numbers as a loop of
``update``; :meth:`reset` forgets all state. ``dt_s`` per sample (for jitter and gaps) may be given
to ``update`` and, as ``t``, to ``process``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


class OrientationEstimator(Protocol):
    """One sensor's orientation estimator (see module docstring)."""

    name: str
    dt_s: float

    def update(
        self,
        acc_m_s2: FloatArray,
        gyr_rad_s: FloatArray,
        quat_onboard_wxyz: FloatArray | None = None,
        dt_s: float | None = None,
    ) -> FloatArray:
        """Take one sample, return ``q_world_from_sensor`` ``(4,)`` after it."""
        ...

    def process(
        self,
        acc_m_s2: FloatArray,
        gyr_rad_s: FloatArray,
        quat_onboard_wxyz: FloatArray | None = None,
        t: FloatArray | None = None,
    ) -> FloatArray:
        """Whole arrays ``(N, 3)`` in, ``(N, 4)`` orientations out (equal to a loop of ``update``)."""
        ...

    def reset(self) -> None:
        """Forget all state."""
        ...


def step_periods(t: FloatArray | None, n: int, dt_s: float) -> FloatArray:
    """Per-sample integration periods from timestamps, on the sensor's regular clock.

    Sensors like the Myo sample on a regular device clock; the timestamps a host writes jitter
    around it (BLE batching, scheduling). So a step is taken as a whole number of nominal periods,
    ``max(1, round((t[i] - t[i-1]) / dt_s)) * dt_s``: jitter does not enter the integration, a dropped
    packet (a step of about two periods) integrates over two periods. ``dt[0] = dt_s``.
    """
    if t is None:
        return np.full(n, dt_s)
    t = np.asarray(t, dtype=float)
    dt = np.empty(n)
    if n:
        dt[0] = dt_s
        dt[1:] = periods_from_steps(np.diff(t), dt_s)
    return dt


def periods_from_steps(step_s: FloatArray | float, dt_s: float) -> FloatArray:
    """Timestamp steps -> integration periods: whole multiples (at least one) of ``dt_s``."""
    return np.maximum(1.0, np.round(np.asarray(step_s, dtype=float) / dt_s)) * dt_s


#: A step longer than this many periods is a gap (one sample lost at least).
GAP_PERIODS = 1.5


def samples_lost(step_s: FloatArray | float, dt_s: float) -> NDArray[np.int64]:
    """Samples lost in each timestamp step: 0 up to :data:`GAP_PERIODS` periods ``dt_s``, else the
    whole periods it spans less one (at least one): the live gap counter's and ``process``'s rule."""
    r = np.asarray(step_s, dtype=float) / dt_s
    return np.where(r > GAP_PERIODS, np.maximum(np.round(r), 2) - 1, 0).astype(np.int64)


def check_period(dt_s: float) -> float:
    """``dt_s`` as a float, or ``ValueError`` if it is not a positive sample period."""
    if not dt_s > 0:
        raise ValueError(f"sample period must be positive, got {dt_s}")
    return float(dt_s)


class BatchPeriods:
    """Integration periods of successive batch calls of a streaming stage (see :func:`step_periods`).

    Remembers the last timestamp of the previous call, so that a recording processed in pieces gives
    the same periods as processed whole.
    """

    def __init__(self, dt_s: float) -> None:
        self.dt_s = check_period(dt_s)
        self.t_last: float | None = None

    def reset(self) -> None:
        """Forget the last timestamp."""
        self.t_last = None

    def __call__(self, t: ArrayLike | None, n: int) -> FloatArray:
        """Periods ``(n,)`` for timestamps ``t`` (nominal periods without ``t``)."""
        if t is None:
            return np.full(n, self.dt_s)
        t_arr = np.asarray(t, dtype=float)
        dt = step_periods(t_arr, n, self.dt_s)
        if n:
            if self.t_last is not None:
                dt[0] = periods_from_steps(t_arr[0] - self.t_last, self.dt_s)
            self.t_last = float(t_arr[-1])
        return dt
