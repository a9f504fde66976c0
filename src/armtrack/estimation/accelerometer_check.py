"""Does the accelerometer read g when the sensor is still? A symptom check of its calibration.

A 6D filter takes its inclination from the direction of the accelerometer's reading. At rest that
reading is gravity alone, so its length should be g. A length off g says the accelerometer is not
calibrated, and what that costs depends on the error: a uniform scale error changes only the length
and tilts nothing, a bias along gravity neither; but a bias is one vector in the sensor frame, so in
other poses it lies across gravity, and there a bias of that size tilts the inclination (and the arm
angles) by up to ``atan(e / g)``; per-axis scale errors tilt too. The check cannot tell these apart,
nor see a rotation between the accelerometer's and the gyroscope's axes (the larger error on
OpenAXES, docs/accuracy.md round 5, whose accelerometers also read 3.4-4.3 % off g at rest); it
tells the user that the sensor wants a calibration. The real Myo sessions read within 2 % of g.

:func:`rest_norm_check` uses the still stretches: runs of at least :data:`MIN_RUN_S` in which the
angular rate stays below :data:`REST_RATE_RAD_S` (VQF's rest threshold) and the reading within
:data:`REST_ACC_M_S2` of the run's median (no shaking). It needs :data:`MIN_REST_S` of them in all,
and compares their median length with g. Beyond :data:`TOLERANCE` (3 %: the sensitivity tolerance
of MEMS accelerometers such as the Myo's MPU-9150 family, per their datasheets) the result carries a
message. It only reports: the data are used as recorded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.arrays import check_series, row_norm, true_runs
from armtrack.core.recording import GRAVITY_M_S2

REST_RATE_RAD_S = math.radians(2.0)
REST_ACC_M_S2 = 0.5
MIN_RUN_S = 0.5
MIN_REST_S = 1.0
TOLERANCE = 0.03


@dataclass(frozen=True)
class AccelerometerCheck:
    """Median ``|acc|`` while still (m/s^2), its relative deviation from g, the still time used (s),
    and a message when the deviation exceeds :data:`TOLERANCE` (``None`` otherwise)."""

    rest_norm_m_s2: float
    deviation: float
    rest_s: float
    message: str | None

    @property
    def tilt_deg(self) -> float:
        """Inclination error a bias of this size gives where it lies across gravity (deg)."""
        return math.degrees(math.atan(abs(self.deviation)))


def still_mask(
    acc: NDArray[np.float64],
    gyr: NDArray[np.float64],
    dt_s: float,
    *,
    gyr_norm: NDArray[np.float64] | None = None,
) -> NDArray[np.bool_]:
    """Samples inside still runs (see module docstring). ``gyr_norm``: :func:`row_norm` of ``gyr`` when
    the caller has it."""
    slow = (row_norm(gyr) if gyr_norm is None else gyr_norm) < REST_RATE_RAD_S
    out = np.zeros(len(acc), dtype=bool)
    min_len = max(2, math.ceil(MIN_RUN_S / dt_s))
    for a, b in true_runs(slow):
        if b - a < min_len:
            continue
        run = acc[a:b]
        calm = row_norm(run - np.median(run, axis=0)) < REST_ACC_M_S2
        out[a:b] = calm
    return out


def rest_norm_check(
    acc_m_s2: ArrayLike,
    gyr_rad_s: ArrayLike,
    dt_s: float,
    sensor: str = "sensor",
    *,
    gyr_norm: ArrayLike | None = None,
) -> AccelerometerCheck | None:
    """Check one sensor (see module docstring); ``None`` when it is still for less than :data:`MIN_REST_S`.

    ``gyr_norm``: the rate's norm per sample, :func:`row_norm` of ``gyr_rad_s`` ``(N,)``, when the
    caller has it (computed here otherwise).
    """
    acc = check_series("acc_m_s2", acc_m_s2)
    gyr = check_series("gyr_rad_s", gyr_rad_s, len(acc))
    if not dt_s > 0:
        raise ValueError(f"dt_s must be positive, got {dt_s}")
    norm_g = None
    if gyr_norm is not None:
        norm_g = np.asarray(gyr_norm, dtype=float)
        if norm_g.shape != (len(gyr),):
            raise ValueError(f"gyr_norm must have shape ({len(gyr)},), got {norm_g.shape}")
    rest = still_mask(acc, gyr, dt_s, gyr_norm=norm_g)
    rest_s = float(rest.sum()) * dt_s
    if rest_s < MIN_REST_S:
        return None
    norm = float(np.median(row_norm(acc[rest])))
    dev = norm / GRAVITY_M_S2 - 1.0
    check = AccelerometerCheck(norm, dev, rest_s, None)
    if abs(dev) <= TOLERANCE:
        return check
    message = (
        f"{sensor}: while still ({rest_s:.1f} s), its accelerometer reads {norm:.2f} m/s^2 against"
        f" g = {GRAVITY_M_S2:.2f} ({100 * dev:+.1f} %, beyond the {100 * TOLERANCE:.0f} % of a calibrated"
        " accelerometer): it is not calibrated. A uniform scale error is harmless, but a bias of this"
        f" size tilts the inclination, and the arm angles, by up to {check.tilt_deg:.1f} deg in poses"
        " where it lies across gravity; calibrate the accelerometer (static poses)"
    )
    return replace(check, message=message)
