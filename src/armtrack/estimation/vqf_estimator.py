"""armtrack's default orientation estimator: VQF (Laidig & Seel, Information Fusion 91, 2023), 6D.

Each sensor's ``q_world_from_sensor`` comes from its accelerometer and gyroscope alone (no
magnetometer: Myos have none that is usable), so inclination is exact up to VQF's accuracy and
heading starts at 0 and drifts slowly with the residual gyro bias (VQF estimates and removes most of
it, at rest and in motion). World frame: z up; heading arbitrary.

``VqfEstimator`` is causal (live use): ``update`` per sample, ``process`` on arrays with the same
numbers (it calls VQF's own batch routine). ``offline_orientation`` runs VQF's offline variant over a
whole recording (forward-backward: better bias estimate and no start-up transient), for files.

Irregular sampling: VQF assumes a fixed period ``Ts``. Timestamp jitter is ignored (the sensor
samples on a regular clock; see :func:`armtrack.estimation.base.step_periods`) and a dropped packet,
a step of ``k`` periods, is integrated in ``k`` steps of the samples linearly interpolated between the
one before the gap and the one after (gyroscope and accelerometer; causal: the sample after the gap
is the one being processed); the output is given at the real samples only. Measured on the DIODEM
recordings with 3 % of the samples lost in 40 ms bursts (``bench.accuracy.variants``, kind ``loss``),
this halves what the loss costs the corrected relative orientation against the earlier rule, one
gyroscope sample scaled by ``k``, which turns the whole gap at the rate of its last sample.
Gaps longer than :data:`MAX_GAP_S` are integrated over that long. With regular sampling
the samples go in as they are (the same numbers).
"""

from __future__ import annotations

import numpy as np
import vqf
from numpy.typing import ArrayLike, NDArray

from armtrack.estimation.base import BatchPeriods, check_period, periods_from_steps, step_periods

FloatArray = NDArray[np.float64]

#: Longest gap (s) integrated across; longer ones are clipped to it, so a reconnect after seconds
#: does not turn the rates at its ends into a huge rotation. Half a second: within it an arm's
#: movement (0.5-2 Hz) has not yet turned back, so the interpolated rate still says how far it went.
MAX_GAP_S = 0.5


def _substeps(periods_s: FloatArray, ts: float) -> NDArray[np.int64]:
    """Integration steps per sample: the whole periods of its step, from 1 to those of :data:`MAX_GAP_S`."""
    most = max(1, round(MAX_GAP_S / ts))
    return np.clip(np.round(np.asarray(periods_s, dtype=float) / ts), 1, most).astype(np.int64)


def _fill_gaps(
    acc: FloatArray, gyr: FloatArray, k: NDArray[np.int64], prev: tuple[FloatArray, FloatArray] | None
) -> tuple[FloatArray, FloatArray, NDArray[np.int64] | None]:
    """The samples with each gap filled (module docstring): sample ``i`` preceded by ``k[i] - 1``
    rows interpolated linearly from sample ``i - 1`` (``prev`` for ``i = 0``; no fill without one).

    Returns the filled ``acc``, ``gyr`` and the rows of the real samples in them (None when nothing
    was filled: the arrays are the ones given).
    """
    k = k.copy()
    if prev is None and len(k):
        k[0] = 1
    if not (k > 1).any():
        return acc, gyr, None
    n = len(k)
    rows = np.repeat(np.arange(n), k)
    real = np.cumsum(k) - 1
    frac = (np.arange(len(rows)) - np.repeat(real - k + 1, k) + 1) / k[rows]  # j / k, j = 1 .. k
    filled = []
    for x, x_prev in ((acc, None if prev is None else prev[0]), (gyr, None if prev is None else prev[1])):
        before = np.vstack([x[:1] if x_prev is None else x_prev[None], x[:-1]])
        out = before[rows] + frac[:, None] * (x[rows] - before[rows])
        out[real] = x  # the real samples exactly as measured
        filled.append(np.ascontiguousarray(out))
    return filled[0], filled[1], real


class VqfEstimator:
    """Causal 6D VQF per sensor (see module docstring). Onboard quaternions are ignored."""

    name = "vqf"

    def __init__(self, dt_s: float, **params: float) -> None:
        self.dt_s = check_period(dt_s)
        self.params = dict(params)
        self._periods = BatchPeriods(self.dt_s)
        self.reset()

    def reset(self) -> None:
        """Forget all state (orientation, bias estimate, rest detection)."""
        self._vqf = vqf.VQF(self.dt_s, **self.params)
        self._periods.reset()
        self._last: tuple[FloatArray, FloatArray] | None = None  # the latest sample (acc, gyr)
        #: VQF's rest detection per sample of the latest :meth:`process` call (``(N,)`` bool): the
        #: samples where it had seen this sensor's gyroscope and accelerometer still for ``restMinT``
        #: (1.5 s) and was taking the gyroscope bias from them
        self.rest_detected = np.zeros(0, dtype=bool)
        #: whether VQF's rest detection holds at the latest sample (:meth:`update` or :meth:`process`)
        self.at_rest = False

    def update(
        self,
        acc_m_s2: ArrayLike,
        gyr_rad_s: ArrayLike,
        quat_onboard_wxyz: ArrayLike | None = None,
        dt_s: float | None = None,
    ) -> FloatArray:
        """One sample -> ``q_world_from_sensor`` ``(4,)``; ``dt_s``, the step from the sample before,
        fills a gap (module docstring)."""
        gyr = np.ascontiguousarray(np.asarray(gyr_rad_s, dtype=float))
        acc = np.ascontiguousarray(np.asarray(acc_m_s2, dtype=float))
        k = 1 if dt_s is None else int(_substeps(periods_from_steps(dt_s, self.dt_s), self.dt_s))
        if k > 1 and self._last is not None:
            acc_in, gyr_in, _ = _fill_gaps(acc[None], gyr[None], np.array([k]), self._last)
            for j in range(k - 1):  # the rows filled before this sample
                self._vqf.update(np.ascontiguousarray(gyr_in[j]), np.ascontiguousarray(acc_in[j]))
        self._vqf.update(gyr, acc)
        self._last = (acc.copy(), gyr.copy())
        self.at_rest = bool(self._vqf.getRestDetected())
        return np.asarray(self._vqf.getQuat6D(), dtype=float)

    def process(
        self,
        acc_m_s2: ArrayLike,
        gyr_rad_s: ArrayLike,
        quat_onboard_wxyz: ArrayLike | None = None,
        t: ArrayLike | None = None,
    ) -> FloatArray:
        """Arrays ``(N, 3)`` in -> ``q_world_from_sensor`` ``(N, 4)``; state carries over between calls."""
        acc = np.ascontiguousarray(np.asarray(acc_m_s2, dtype=float))
        gyr = np.asarray(gyr_rad_s, dtype=float)
        n = len(acc)
        if n == 0:
            self.rest_detected = np.zeros(0, dtype=bool)
            return np.empty((0, 4))
        k = _substeps(self._periods(t, n), self.dt_s)
        acc_in, gyr_in, real = _fill_gaps(acc, np.ascontiguousarray(gyr), k, self._last)
        out = self._vqf.updateBatch(gyr_in, acc_in)
        self._last = (acc[-1].copy(), gyr[-1].copy())
        rest = np.asarray(out["restDetected"], dtype=bool)
        quat = np.asarray(out["quat6D"], dtype=float)
        if real is not None:
            rest, quat = rest[real], quat[real]
        self.rest_detected = rest
        self.at_rest = bool(rest[-1])
        return quat


class OnboardEstimator:
    """Pass the sensor's onboard quaternion through (the Myo's own fusion; its yaw drifts)."""

    name = "onboard"

    def __init__(self, dt_s: float) -> None:
        self.dt_s = float(dt_s)

    def reset(self) -> None:
        """Stateless."""

    def update(
        self,
        acc_m_s2: ArrayLike,
        gyr_rad_s: ArrayLike,
        quat_onboard_wxyz: ArrayLike | None = None,
        dt_s: float | None = None,
    ) -> FloatArray:
        """One sample -> the onboard quaternion, normalised."""
        q = None if quat_onboard_wxyz is None else np.asarray(quat_onboard_wxyz, dtype=float)[None]
        return self.process(np.asarray(acc_m_s2)[None], np.asarray(gyr_rad_s)[None], q)[0]

    def process(
        self,
        acc_m_s2: ArrayLike,
        gyr_rad_s: ArrayLike,
        quat_onboard_wxyz: ArrayLike | None = None,
        t: ArrayLike | None = None,
    ) -> FloatArray:
        """Arrays in -> onboard quaternions ``(N, 4)``, normalised."""
        if quat_onboard_wxyz is None:
            raise ValueError(
                "the onboard estimator needs the sensor's onboard quaternion (quat_w..z columns)"
            )
        q = np.asarray(quat_onboard_wxyz, dtype=float)
        return q / np.linalg.norm(q, axis=1, keepdims=True)


def offline_orientation(
    acc_m_s2: ArrayLike, gyr_rad_s: ArrayLike, dt_s: float, t: ArrayLike | None = None, **params: float
) -> FloatArray:
    """Non-causal 6D orientation of a whole recording with VQF's offline variant, ``(N, 4)``.

    ``t``: the sample times, whose gaps are filled for the integration (module docstring); with
    regular sampling the samples go in as they are (the same numbers).
    """
    acc = np.ascontiguousarray(np.asarray(acc_m_s2, dtype=float))
    gyr = np.ascontiguousarray(np.asarray(gyr_rad_s, dtype=float))
    real = None
    if t is not None:
        k = _substeps(step_periods(np.asarray(t, dtype=float), len(acc), dt_s), dt_s)
        acc, gyr, real = _fill_gaps(acc, gyr, k, None)
    out = vqf.offlineVQF(gyr, acc, None, float(dt_s), dict(params) or None)
    quat = np.asarray(out["quat6D"], dtype=float)
    return quat if real is None else quat[real]
