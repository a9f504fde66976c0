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
a step of ``k`` periods, is handled by scaling that gyroscope sample by ``k``, so the strapdown
integration rotates by the measured rate over the real interval; the accelerometer correction keeps
its nominal time constant. With regular sampling the scale is exactly 1.
"""

from __future__ import annotations

import numpy as np
import vqf
from numpy.typing import ArrayLike, NDArray

from armtrack.estimation.base import BatchPeriods, check_period, periods_from_steps, step_periods

FloatArray = NDArray[np.float64]

#: Largest gap (in sample periods) integrated in one step; longer gaps are clipped to this many
#: periods so a reconnect after seconds does not turn one gyro sample into a huge rotation.
MAX_GAP_PERIODS = 10.0


def _gyro_scale(dt: FloatArray, ts: float) -> FloatArray:
    return np.clip(dt / ts, 0.0, MAX_GAP_PERIODS)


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
        """One sample -> ``q_world_from_sensor`` ``(4,)``."""
        scale = 1.0 if dt_s is None else float(_gyro_scale(periods_from_steps(dt_s, self.dt_s), self.dt_s))
        gyr = np.ascontiguousarray(np.asarray(gyr_rad_s, dtype=float) * scale)
        acc = np.ascontiguousarray(np.asarray(acc_m_s2, dtype=float))
        self._vqf.update(gyr, acc)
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
        if t is not None:
            gyr = gyr * _gyro_scale(self._periods(t, n), self.dt_s)[:, None]
        out = self._vqf.updateBatch(np.ascontiguousarray(gyr), acc)
        self.rest_detected = np.asarray(out["restDetected"], dtype=bool)
        self.at_rest = bool(self.rest_detected[-1])
        return np.asarray(out["quat6D"], dtype=float)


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

    ``t``: the sample times, for the gyroscope's scaling at dropped samples (module docstring); with
    regular sampling every scale is exactly 1 and the gyroscope goes in as it is (the same numbers).
    """
    acc = np.ascontiguousarray(np.asarray(acc_m_s2, dtype=float))
    gyr = np.asarray(gyr_rad_s, dtype=float)
    if t is not None:
        scale = _gyro_scale(step_periods(np.asarray(t, dtype=float), len(acc), dt_s), dt_s)
        if not np.all(scale == 1.0):
            gyr = gyr * scale[:, None]
    out = vqf.offlineVQF(np.ascontiguousarray(gyr), acc, None, float(dt_s), dict(params) or None)
    return np.asarray(out["quat6D"], dtype=float)
