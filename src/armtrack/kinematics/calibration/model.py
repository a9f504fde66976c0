"""The calibration record, the left-arm mirror, and the frame and axis helpers every method shares.

A :class:`Calibration` holds, for each band, the constant rotation ``q_<segment>_from_<sensor>``
from the band's sensor frame to the ISB segment frame (Y along the segment pointing proximally, X
anterior, Z lateral; see ``docs/conventions.md``), the reference heading (the body's forward
direction in the world frame: ``q_world_from_ref = heading_quat(heading_ref_rad) * Q_WORLD_FROM_REF``),
segment lengths and which arm. Segment frames follow from the sensor orientations as::

    q_world_from_humerus = q_world_from_upper * conj(q_humerus_from_upper_sensor)

Left arm: every computation runs on a *mirrored* arm. The mirror negates the world ``y`` and the
sensor ``y`` axis (:func:`mirror_quat`, :func:`mirror_vectors`), which turns a left arm into a right
arm; the mountings of a left-arm calibration relate the mirrored sensor to the right-arm ISB frames,
and ``heading_ref_rad`` stays the real heading (the mirrored body faces ``-heading_ref_rad``). A band
worn on the left arm with x distal and z out of the lateral side thus has the default mounting.

Frame helpers (:func:`quat_segment_from_axes`, :func:`align_axis`, :func:`axis_in_sensor`,
:func:`mounting_twist`) take and return vectors in sensor coordinates and scalar-first quaternions
``q_segment_from_sensor``. Also here: the thresholds more than one method uses (quasi-static
samples, the physiological flexion range) and the private helpers the other modules of
:mod:`armtrack.kinematics.calibration` share (side handling, ``_replace``, ``_unit``,
``_static_mask``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from armtrack.core.anatomy import Q_SEGMENT_FROM_SENSOR_DEFAULT, Q_WORLD_FROM_REF, X_AXIS, Y_AXIS, Z_AXIS
from armtrack.core.arrays import row_norm
from armtrack.core.quat import (
    canonical,
    heading_quat,
    normalize,
    qconj,
    qmult,
    qrotate,
    quat_from_rotation,
)
from armtrack.core.recording import GRAVITY_M_S2
from armtrack.kinematics.anthropometry import DEFAULT_HEIGHT_M, segment_lengths

FloatArray = NDArray[np.float64]

SIDES = ("right", "left")

#: A sample counts as quasi-static when |acc| is within this of g (m/s^2) ...
STATIC_ACC_TOL_M_S2 = 0.1 * GRAVITY_M_S2
#: ... and |gyr| is below this (rad/s, ~17 deg/s).
STATIC_GYR_MAX_RAD_S = 0.3
#: Physiological elbow flexion range used to fix the axis signs (rad): -10 .. 160 deg.
FLEXION_RANGE_RAD = (math.radians(-10.0), math.radians(160.0))


@dataclass
class Calibration:
    """Sensor-to-segment mountings, reference heading, segment lengths and side (SI units).

    ``q_humerus_from_upper_sensor`` / ``q_forearm_from_forearm_sensor``: scalar-first ``(4,)``.
    ``heading_ref_rad``: heading (about world z) of the body's forward direction. Lengths in m.
    ``side``: ``"right"`` (default) or ``"left"`` (mirrored, see module docstring). ``method`` names how
    it was obtained; ``quality`` holds JSON-able diagnostics (numbers, strings, booleans).
    """

    q_humerus_from_upper_sensor: FloatArray = field(
        default_factory=lambda: Q_SEGMENT_FROM_SENSOR_DEFAULT.copy()
    )
    q_forearm_from_forearm_sensor: FloatArray = field(
        default_factory=lambda: Q_SEGMENT_FROM_SENSOR_DEFAULT.copy()
    )
    heading_ref_rad: float = 0.0
    upper_arm_length_m: float = field(default_factory=lambda: segment_lengths(DEFAULT_HEIGHT_M).upper_arm_m)
    forearm_length_m: float = field(default_factory=lambda: segment_lengths(DEFAULT_HEIGHT_M).forearm_m)
    side: str = "right"
    method: str = "default"
    quality: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("q_humerus_from_upper_sensor", "q_forearm_from_forearm_sensor"):
            q = np.asarray(getattr(self, name), dtype=float)
            if q.shape != (4,) or not np.all(np.isfinite(q)):
                raise ValueError(f"{name} must be a finite quaternion [w, x, y, z], got {q!r}")
            setattr(self, name, canonical(normalize(q)))
        if self.side not in SIDES:
            raise ValueError(f"side must be one of {SIDES}, got {self.side!r}")
        for name in ("upper_arm_length_m", "forearm_length_m"):
            v = float(getattr(self, name))
            if not (np.isfinite(v) and 0.0 < v < 1.5):
                raise ValueError(f"{name} must be a length in metres in (0, 1.5), got {v!r}")
            setattr(self, name, v)
        self.heading_ref_rad = float(self.heading_ref_rad)

    def q_world_from_ref(self) -> FloatArray:
        """The gravity-aligned reference frame in the (mirrored, for a left arm) world."""
        h = self.heading_ref_rad if self.side == "right" else -self.heading_ref_rad
        return qmult(heading_quat(h), Q_WORLD_FROM_REF)

    def with_lengths(
        self, height_m: float | None = None, upper_m: float | None = None, forearm_m: float | None = None
    ) -> Calibration:
        """A copy with segment lengths from a body height (Winter's table) and/or given directly (m)."""
        lengths = segment_lengths(height_m) if height_m is not None else None
        return _replace(
            self,
            upper_arm_length_m=upper_m
            if upper_m is not None
            else (lengths.upper_arm_m if lengths else self.upper_arm_length_m),
            forearm_length_m=forearm_m
            if forearm_m is not None
            else (lengths.forearm_m if lengths else self.forearm_length_m),
        )


def _replace(cal: Calibration, **changes: Any) -> Calibration:
    d = {
        "q_humerus_from_upper_sensor": cal.q_humerus_from_upper_sensor,
        "q_forearm_from_forearm_sensor": cal.q_forearm_from_forearm_sensor,
        "heading_ref_rad": cal.heading_ref_rad,
        "upper_arm_length_m": cal.upper_arm_length_m,
        "forearm_length_m": cal.forearm_length_m,
        "side": cal.side,
        "method": cal.method,
        "quality": dict(cal.quality),
    }
    d.update(changes)
    return Calibration(**d)


# --------------------------------------------------------------------------------------------- mirror
def mirror_quat(q: ArrayLike) -> FloatArray:
    """Mirror ``q_world_from_sensor`` of a left-arm band into the equivalent right-arm band.

    Conjugation by ``M = diag(1, -1, 1)`` on both sides (world y and sensor y negated):
    ``[w, x, y, z] -> [w, -x, y, -z]``. Its own inverse.
    """
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, 1.0, -1.0])


def mirror_vectors(v: ArrayLike, *, axial: bool = False) -> FloatArray:
    """Mirror sensor-frame vectors with the same ``M``: polar (acc) ``(x, -y, z)``; ``axial`` (gyro)
    ``(-x, y, -z)`` (an angular velocity is a pseudo-vector: ``-M w``)."""
    v = np.asarray(v, dtype=float)
    return v * (np.array([-1.0, 1.0, -1.0]) if axial else np.array([1.0, -1.0, 1.0]))


def _side_q(q: ArrayLike | None, side: str) -> FloatArray | None:
    if q is None:
        return None
    return mirror_quat(q) if side == "left" else np.asarray(q, dtype=float)


def _side_v(v: ArrayLike | None, side: str, *, axial: bool = False) -> FloatArray | None:
    if v is None:
        return None
    return mirror_vectors(v, axial=axial) if side == "left" else np.asarray(v, dtype=float)


def _check_side(side: str) -> None:
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")


# ------------------------------------------------------------------------------------ frame helpers
def _unit(v: ArrayLike, what: str) -> FloatArray:
    v = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-9:
        raise ValueError(f"{what}: cannot take a direction of a zero or non-finite vector {v!r}")
    return v / n


def quat_segment_from_axes(
    y_s: ArrayLike, z_s: ArrayLike | None = None, x_s: ArrayLike | None = None
) -> FloatArray:
    """``q_segment_from_sensor`` from the segment's ``Y`` (exact) and ``Z`` or ``X`` (orthogonalised),
    each given in sensor coordinates. Exactly one of ``z_s`` / ``x_s`` must be given."""
    y = _unit(y_s, "segment Y axis")
    if (z_s is None) == (x_s is None):
        raise ValueError("give exactly one of z_s, x_s besides y_s")
    if z_s is not None:
        z = _unit(np.asarray(z_s, float) - np.dot(z_s, y) * y, "segment Z axis (parallel to Y?)")
        x = np.cross(y, z)
    else:
        x = _unit(np.asarray(x_s, float) - np.dot(x_s, y) * y, "segment X axis (parallel to Y?)")
        z = np.cross(x, y)
    r_segment_from_sensor = np.stack([x, y, z])  # rows: segment axes in sensor coordinates
    return quat_from_rotation(Rotation.from_matrix(r_segment_from_sensor))


def align_axis(q_segment_from_sensor: ArrayLike, axis_segment: ArrayLike, v_sensor: ArrayLike) -> FloatArray:
    """Turn a mounting by the smallest rotation so that the sensor vector ``v_sensor`` maps onto the
    segment axis ``axis_segment`` (the rest of the prior mounting is kept as far as possible)."""
    u = qrotate(q_segment_from_sensor, _unit(v_sensor, "sensor vector"))
    a = _unit(axis_segment, "segment axis")
    c = np.cross(u, a)
    s, d = float(np.linalg.norm(c)), float(np.dot(u, a))
    if s < 1e-12:
        if d > 0:
            return canonical(np.asarray(q_segment_from_sensor, float))
        perp = np.cross(u, X_AXIS if abs(u[0]) < 0.9 else Y_AXIS)
        r = Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp))
    else:
        r = Rotation.from_rotvec(c / s * math.atan2(s, d))
    return canonical(qmult(quat_from_rotation(r), q_segment_from_sensor))


def axis_in_sensor(q_segment_from_sensor: ArrayLike, axis_segment: ArrayLike) -> FloatArray:
    """A segment axis expressed in sensor coordinates."""
    return qrotate(qconj(q_segment_from_sensor), np.asarray(axis_segment, float))


def mounting_twist(q_segment_from_sensor: ArrayLike) -> float:
    """Twist (rad) of a mounting about the segment Y axis relative to the default Myo mounting."""
    d = qmult(q_segment_from_sensor, qconj(Q_SEGMENT_FROM_SENSOR_DEFAULT))
    z = qrotate(d, Z_AXIS)  # where the default's Z went, in segment coordinates
    return math.atan2(float(z[0]), float(z[2]))


# ------------------------------------------------------------------------------ quasi-static samples
def _static_mask(acc: FloatArray, gyr: FloatArray, gyr_max: float = STATIC_GYR_MAX_RAD_S) -> FloatArray:
    return (np.abs(row_norm(acc) - GRAVITY_M_S2) < STATIC_ACC_TOL_M_S2) & (row_norm(gyr) < gyr_max)
