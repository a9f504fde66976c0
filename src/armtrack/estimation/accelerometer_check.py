"""Does the accelerometer read g when the sensor is still? A check of the sensor's own calibration.

A 6D filter takes its inclination from the accelerometer, so an accelerometer bias or scale error
``e`` (m/s^2) tilts every inclination it gives by up to ``atan(e / g)``; the arm angles inherit it and
no fusion can see it (the heading corrections align gyroscope-defined axes, not accelerometers).
At rest the reading is gravity alone, so ``|acc| - g`` there shows the error's component along
gravity. On OpenAXES (ADXL355 accelerometers) it is 0.34-0.42 m/s^2 (3.5-4 %) and two thirds of every
method's joint-angle error (docs/accuracy.md, round 5); the real Myo sessions read within 2 %.

:func:`rest_norm_check` takes the samples whose angular rate is below :data:`REST_RATE_RAD_S` (VQF's
rest threshold), needs :data:`MIN_REST_S` of them, and compares their median ``|acc|`` with g. Beyond
:data:`TOLERANCE` (3 %: the sensitivity tolerance of MEMS accelerometers such as the Myo's MPU-9150
family, per their datasheets) the result carries a message for the user. It only reports: the data
are used as recorded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from armtrack.core.arrays import check_series
from armtrack.core.recording import GRAVITY_M_S2

REST_RATE_RAD_S = math.radians(2.0)
MIN_REST_S = 1.0
TOLERANCE = 0.03


@dataclass(frozen=True)
class AccelerometerCheck:
    """Median ``|acc|`` at rest (m/s^2), its relative deviation from g, the rest time used (s), and a
    message when the deviation exceeds :data:`TOLERANCE` (``None`` otherwise)."""

    rest_norm_m_s2: float
    deviation: float
    rest_s: float
    message: str | None

    @property
    def tilt_deg(self) -> float:
        """Inclination error an error of this size across gravity gives (deg)."""
        return math.degrees(math.atan(abs(self.deviation)))


def rest_norm_check(
    acc_m_s2: ArrayLike, gyr_rad_s: ArrayLike, dt_s: float, sensor: str = "sensor"
) -> AccelerometerCheck | None:
    """Check one sensor (see module docstring); ``None`` when it is still for less than :data:`MIN_REST_S`."""
    acc = check_series("acc_m_s2", acc_m_s2)
    gyr = check_series("gyr_rad_s", gyr_rad_s, len(acc))
    if not dt_s > 0:
        raise ValueError(f"dt_s must be positive, got {dt_s}")
    rest = np.linalg.norm(gyr, axis=1) < REST_RATE_RAD_S
    rest_s = float(rest.sum()) * dt_s
    if rest_s < MIN_REST_S:
        return None
    norm = float(np.median(np.linalg.norm(acc[rest], axis=1)))
    dev = norm / GRAVITY_M_S2 - 1.0
    check = AccelerometerCheck(norm, dev, rest_s, None)
    if abs(dev) <= TOLERANCE:
        return check
    message = (
        f"{sensor}: while still ({rest_s:.1f} s), its accelerometer reads {norm:.2f} m/s^2 against"
        f" g = {GRAVITY_M_S2:.2f} ({100 * dev:+.1f} %, beyond the {100 * TOLERANCE:.0f} % a calibrated"
        f" accelerometer keeps): a bias or scale error of this size tilts the inclination, and the arm"
        f" angles, by up to {check.tilt_deg:.1f} deg; calibrate the accelerometer (static poses) to"
        " remove it"
    )
    return AccelerometerCheck(norm, dev, rest_s, message)
