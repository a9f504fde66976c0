"""Segment frames and joint-angle definitions (ISB, Wu et al. 2005), shared by simulator and kinematics.

Frames (right arm; see ``docs/conventions.md``):

* **world**: z up (against gravity), x and y horizontal (x forward, y left when the body faces +x).
* **ref** (gravity-aligned thorax substitute, ISB axes): X forward, Y up, Z to the right.
  ``q_world_from_ref = Rx(+90 deg)`` for a body facing world +x; in general it also carries a
  heading (rotation about world z) that calibration finds.
* **humerus** / **forearm** (ISB segment frames): Y along the long axis pointing proximally (from
  elbow to shoulder / from wrist to elbow), X anterior, Z lateral (to the right for the right arm).
  In the anatomical pose (arm hanging, elbow extended, palm forward) both equal ``ref``.
* **sensor** (Myo): x along the band's long axis pointing distally (towards the hand: the report's
  arm vector ``(1, 0, 0)``), z out of the skin; the default mounting is ``q_segment_from_sensor =
  Rz(-90 deg)`` (sensor x = segment -Y, sensor y = segment X, sensor z = segment Z), with an optional
  twist about the segment's long axis (how the band sits round the arm).

Joint angles (radians inside, degrees at the edges):

* shoulder, humerus relative to ref, ISB Y-X-Y: ``q_ref_from_humerus = Ry(plane) Rx(-elevation)
  Ry(rotation)``. ``plane`` 0 = abduction in the frontal plane, +90 deg = forward flexion;
  ``elevation`` >= 0 is the arm raised away from hanging (ISB's X rotation is negative for elevation,
  we report its magnitude); ``rotation`` positive = internal (axial) rotation. Gimbal lock at
  elevation 0 (and 180 deg): plane and rotation are then one rotation about Y; see
  :func:`shoulder_angles_from_quat` for how it is split.
* elbow, forearm relative to humerus, ISB Z-X-Y: ``q_humerus_from_forearm = Rz(flexion)
  Rx(-carrying) Ry(pronation)``. ``flexion`` positive bends the hand forward/up; ``carrying``
  positive = valgus (forearm deviating laterally); ``pronation`` positive = pronation (palm turning
  medially/backwards), 0 = palm forward in the anatomical pose.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from armtrack.core.quat import qmult, quat_from_axis_angle, quat_from_rotation

FloatArray = NDArray[np.float64]

X_AXIS = np.array([1.0, 0.0, 0.0])
Y_AXIS = np.array([0.0, 1.0, 0.0])
Z_AXIS = np.array([0.0, 0.0, 1.0])

#: ref (ISB axes, Y up) expressed in the z-up world, body facing world +x.
Q_WORLD_FROM_REF: FloatArray = quat_from_axis_angle(X_AXIS, np.pi / 2)
#: Default Myo mounting: sensor x along the segment pointing distally, sensor z lateral.
Q_SEGMENT_FROM_SENSOR_DEFAULT: FloatArray = quat_from_axis_angle(Z_AXIS, -np.pi / 2)


def _rx(a: ArrayLike) -> FloatArray:
    return quat_from_axis_angle(X_AXIS, a)


def _ry(a: ArrayLike) -> FloatArray:
    return quat_from_axis_angle(Y_AXIS, a)


def _rz(a: ArrayLike) -> FloatArray:
    return quat_from_axis_angle(Z_AXIS, a)


def quat_ref_from_humerus(
    plane_rad: ArrayLike, elevation_rad: ArrayLike, rotation_rad: ArrayLike
) -> FloatArray:
    """Humerus orientation in ``ref`` from ISB shoulder angles (Y-X-Y, see module docstring)."""
    return qmult(qmult(_ry(plane_rad), _rx(-np.asarray(elevation_rad, dtype=float))), _ry(rotation_rad))


def quat_humerus_from_forearm(
    flexion_rad: ArrayLike, pronation_rad: ArrayLike, carrying_rad: ArrayLike = 0.0
) -> FloatArray:
    """Forearm orientation in the humerus frame from ISB elbow angles (Z-X-Y)."""
    flexion_rad = np.asarray(flexion_rad, dtype=float)
    carrying = np.broadcast_to(np.asarray(carrying_rad, dtype=float), flexion_rad.shape)
    return qmult(qmult(_rz(flexion_rad), _rx(-carrying)), _ry(pronation_rad))


def quat_mounting(twist_rad: float = 0.0) -> FloatArray:
    """``q_segment_from_sensor`` for a band along the segment, turned by ``twist_rad`` about its long axis."""
    return qmult(_ry(twist_rad), Q_SEGMENT_FROM_SENSOR_DEFAULT)


#: Elevation (rad) below which plane and axial rotation are reported as one axial rotation. Replacing
#: ``Ry(plane) Rx(-e) Ry(rot)`` by ``Rx(-e) Ry(plane + rot)`` moves the orientation by at most ~2 e.
SHOULDER_LOCK_RAD = 1e-6


def shoulder_angles_from_quat(q_ref_from_humerus: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ISB shoulder angles ``(plane, elevation, rotation)`` in rad from ``q_ref_from_humerus``.

    Intrinsic Y-X-Y decomposition with ``elevation`` in ``[0, pi]``. Near gimbal lock (elevation
    below ~1e-6 rad, arm hanging straight down) plane and axial rotation are not separable: the
    whole rotation about Y is reported as axial ``rotation`` and ``plane`` is set to 0.
    """
    # q = Ry(a) Rx(b) Ry(c) with b in [0, pi]; with elevation >= 0 we write it as
    # Ry(a + pi) Rx(-b) Ry(c + pi). From the rotation matrix R (explicit, vectorised):
    #   R e_y = (sin a sin b, cos b, cos a sin b),  e_y^T R = (sin b sin c, cos b, -sin b cos c)
    w, x, y, z = _unit_components(q_ref_from_humerus)
    r01, r21 = 2 * (x * y - w * z), 2 * (y * z + w * x)
    r10, r12 = 2 * (x * y + w * z), 2 * (y * z - w * x)
    r11 = 1 - 2 * (x * x + z * z)
    elevation = np.arctan2(np.hypot(r01, r21), r11)
    plane = np.arctan2(-r01, -r21)
    rotation = np.arctan2(-r10, r12)
    locked = elevation < SHOULDER_LOCK_RAD
    if np.any(locked):  # R = Ry(plane + rotation): report it all as axial rotation
        total = np.arctan2(2 * (x * z + w * y), 1 - 2 * (y * y + z * z))
        plane = np.where(locked, 0.0, plane)
        rotation = np.where(locked, total, rotation)
    if np.ndim(q_ref_from_humerus) == 1:
        return plane[0], elevation[0], rotation[0]
    return plane, elevation, rotation


def elbow_angles_from_quat(q_humerus_from_forearm: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ISB elbow angles ``(flexion, carrying, pronation)`` in rad from ``q_humerus_from_forearm``.

    Intrinsic Z-X-Y decomposition; ``carrying`` lies in ``[-pi/2, pi/2]`` and the anatomical range
    (|carrying| < 30 deg) is far from that sequence's gimbal lock at +-90 deg (where flexion and
    pronation are one rotation: it is all reported as flexion, pronation 0).
    """
    # q = Rz(f) Rx(-carrying) Ry(p). From the rotation matrix R (explicit, vectorised):
    #   e_z^T R = (-cos b sin p, sin b, cos b cos p),  R e_y = (-sin f cos b, cos f cos b, sin b)
    w, x, y, z = _unit_components(q_humerus_from_forearm)
    r20, r22 = 2 * (x * z - w * y), 1 - 2 * (x * x + y * y)
    r21 = 2 * (y * z + w * x)
    r01, r11 = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z)
    cos_b = np.hypot(r20, r22)
    flexion = np.arctan2(-r01, r11)
    carrying = -np.arctan2(r21, cos_b)
    pronation = np.arctan2(-r20, r22)
    locked = cos_b < 1e-9  # carrying +-90 deg: R = Rz(flexion +- pronation) Rx(...), report it as flexion
    if np.any(locked):
        total = np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))
        flexion = np.where(locked, total, flexion)
        pronation = np.where(locked, 0.0, pronation)
    if np.ndim(q_humerus_from_forearm) == 1:
        return flexion[0], carrying[0], pronation[0]
    return flexion, carrying, pronation


def _unit_components(q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(w, x, y, z)`` of the normalised quaternion(s), each ``(N,)`` (``(1,)`` for one)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    n = np.sqrt(np.einsum("ij,ij->i", q, q))
    # each component divided into its own contiguous array (the values of q / n[:, None])
    return q[:, 0] / n, q[:, 1] / n, q[:, 2] / n, q[:, 3] / n


def _wrap(a: ArrayLike) -> FloatArray:
    """Wrap angle(s) to ``(-pi, pi]``."""
    a = np.asarray(a, dtype=float)
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


def quat_from_euler_intrinsic(seq: str, angles_rad: ArrayLike) -> FloatArray:
    """Scalar-first quaternion(s) of intrinsic Euler angles (upper-case scipy sequence)."""
    return quat_from_rotation(Rotation.from_euler(seq, angles_rad))
