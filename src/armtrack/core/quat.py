"""Quaternion conventions of armtrack, in one place.

Every quaternion in armtrack is a Hamilton, unit, *active* quaternion stored **scalar first**
``[w, x, y, z]``. Names say which frames it links: ``q_world_from_upper`` maps a vector given in the
upper-arm sensor frame into the world frame::

    v_world = q_world_from_upper * v_upper * conj(q_world_from_upper)

Compose so that neighbouring frame names cancel::

    q_upper_from_forearm = qmult(qconj(q_world_from_upper), q_world_from_forearm)

Arrays broadcast: a single quaternion has shape ``(4,)``, a series ``(N, 4)``. Other layouts
(scipy's and Myo Data Capture's ``x, y, z, w``) are converted only at the edges, with
:func:`quat_wxyz_from_xyzw` / :func:`quat_xyzw_from_wxyz`.

The world frame is z up (against gravity); heading about z is arbitrary without a magnetometer.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from armtrack.core.arrays import rows_matmul

FloatArray = NDArray[np.float64]

IDENTITY_WXYZ: FloatArray = np.array([1.0, 0.0, 0.0, 0.0])


def quat_wxyz_from_xyzw(q_xyzw: ArrayLike) -> FloatArray:
    """Reorder scalar-last ``[x, y, z, w]`` (scipy, Myo Data Capture) into scalar-first ``[w, x, y, z]``."""
    q = np.asarray(q_xyzw, dtype=float)
    return np.concatenate([q[..., 3:4], q[..., 0:3]], axis=-1)


def quat_xyzw_from_wxyz(q_wxyz: ArrayLike) -> FloatArray:
    """Reorder scalar-first ``[w, x, y, z]`` into scalar-last ``[x, y, z, w]``."""
    q = np.asarray(q_wxyz, dtype=float)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def rotation_from_quat(q_wxyz: ArrayLike) -> Rotation:
    """A scipy ``Rotation`` from scalar-first quaternion(s)."""
    return Rotation.from_quat(quat_xyzw_from_wxyz(q_wxyz))


def quat_from_rotation(rot: Rotation) -> FloatArray:
    """Scalar-first quaternion(s) of a scipy ``Rotation``, sign chosen with ``w >= 0``."""
    return canonical(quat_wxyz_from_xyzw(rot.as_quat()))


def normalize(q: ArrayLike) -> FloatArray:
    """Scale quaternion(s) to unit norm; raises ``ValueError`` for a zero quaternion."""
    q = np.asarray(q, dtype=float)
    n = np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    if np.any(n == 0):
        raise ValueError("cannot normalise a zero quaternion")
    return q / n


def unit_components(q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(w, x, y, z)`` of :func:`normalize` ``(q)``, each of shape ``q.shape[:-1]``, bit for bit.

    The same norms and divisions, but each component is divided straight into its own contiguous
    array: no normalised ``(N, 4)`` copy is written and read back by column. Raises ``ValueError`` for
    a zero quaternion.
    """
    q = np.asarray(q, dtype=float)
    n = np.sqrt(np.einsum("...i,...i->...", q, q))
    if np.any(n == 0):
        raise ValueError("cannot normalise a zero quaternion")
    return q[..., 0] / n, q[..., 1] / n, q[..., 2] / n, q[..., 3] / n


def canonical(q: ArrayLike) -> FloatArray:
    """The same rotation with ``w >= 0`` (q and -q are one rotation)."""
    q = np.array(q, dtype=float)
    sign = np.where(q[..., 0:1] < 0, -1.0, 1.0)
    return q * sign


def qconj(q: ArrayLike) -> FloatArray:
    """Conjugate (inverse of a unit quaternion): ``q_b_from_a -> q_a_from_b``."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def qmult(q1: ArrayLike, q2: ArrayLike) -> FloatArray:
    """Hamilton product ``q1 * q2`` (apply ``q2`` first, then ``q1``); broadcasts over leading axes."""
    a = np.asarray(q1, dtype=float)
    b = np.asarray(q2, dtype=float)
    # a constant times a series (the common case: mountings, calibrations) is one small matmul,
    # blockwise on the calling thread (:func:`rows_matmul`)
    if a.ndim == 1 and b.ndim == 2:
        return rows_matmul(b, _left_matrix(a).T)
    if b.ndim == 1 and a.ndim == 2:
        return rows_matmul(a, _right_matrix(b).T)
    w1, x1, y1, z1 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    w2, x2, y2, z2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def qconj_mult(q1: ArrayLike, q2: ArrayLike) -> FloatArray:
    """``qmult(qconj(q1), q2)`` bit for bit, without the conjugate's copy: the relative orientation
    ``q_a_from_b = qconj_mult(q_world_from_a, q_world_from_b)``.

    The Hamilton product with ``q1``'s vector part negated, each term's sign folded into its sum
    (``a - (-x) y`` is ``a + x y`` exactly in floating point); a constant and a series go through
    :func:`qmult`'s matrix product, as there.
    """
    a = np.asarray(q1, dtype=float)
    b = np.asarray(q2, dtype=float)
    if (a.ndim, b.ndim) in ((1, 2), (2, 1)):
        return qmult(qconj(a), b)
    w1, x1, y1, z1 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    w2, x2, y2, z2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    out[..., 1] = w1 * x2 - x1 * w2 - y1 * z2 + z1 * y2
    out[..., 2] = w1 * y2 + x1 * z2 - y1 * w2 - z1 * x2
    out[..., 3] = w1 * z2 - x1 * y2 + y1 * x2 - z1 * w2
    return out


def _left_matrix(q: FloatArray) -> FloatArray:
    """``L`` with ``q * p = L @ p`` (p a column quaternion)."""
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def _right_matrix(q: FloatArray) -> FloatArray:
    """``R`` with ``p * q = R @ p``."""
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


def qrotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotate vector(s) ``v`` by ``q``: ``q * v * conj(q)`` (frame ``from`` -> frame ``to``)."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    # v + w t + u x t with t = 2 u x v (u = vector part), written out: no temporaries of np.cross
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    out = np.empty(np.broadcast_shapes((*q.shape[:-1], 3), v.shape))
    out[..., 0] = vx + w * tx + (y * tz - z * ty)
    out[..., 1] = vy + w * ty + (z * tx - x * tz)
    out[..., 2] = vz + w * tz + (x * ty - y * tx)
    return out


def frame_axis(q: ArrayLike, i: int) -> FloatArray:
    """The ``i``-th axis (0 = x, 1 = y, 2 = z) of the rotated frame in the outer frame: column ``i`` of
    :func:`matrix_from_quat` (``qrotate(q, e_i)``, cheaper), for unit ``q``."""
    q = np.asarray(q, dtype=float)
    return _frame_axis(q[..., 0], q[..., 1], q[..., 2], q[..., 3], i)


def unit_frame_axis(q: ArrayLike, i: int) -> FloatArray:
    """:func:`frame_axis` of :func:`normalize` ``(q)``, bit for bit, from :func:`unit_components`."""
    return _frame_axis(*unit_components(q), i)


def _frame_axis(w: FloatArray, x: FloatArray, y: FloatArray, z: FloatArray, i: int) -> FloatArray:
    """:func:`frame_axis` from the components of unit quaternion(s)."""
    out = np.empty((*np.shape(w), 3))
    if i == 0:
        out[..., 0], out[..., 1], out[..., 2] = (
            1 - 2 * (y * y + z * z),
            2 * (x * y + w * z),
            2 * (x * z - w * y),
        )
    elif i == 1:
        out[..., 0], out[..., 1], out[..., 2] = (
            2 * (x * y - w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z + w * x),
        )
    elif i == 2:
        out[..., 0], out[..., 1], out[..., 2] = (
            2 * (x * z + w * y),
            2 * (y * z - w * x),
            1 - 2 * (x * x + y * y),
        )
    else:
        raise ValueError(f"axis index must be 0, 1 or 2, got {i}")
    return out


def matrix_from_quat(q: ArrayLike) -> FloatArray:
    """Rotation matrix (or ``(N, 3, 3)`` matrices) of ``q``: ``v_to = R @ v_from``."""
    q = normalize(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def quat_from_axis_angle(axis: ArrayLike, angle_rad: ArrayLike) -> FloatArray:
    """Quaternion(s) rotating by ``angle_rad`` about the unit ``axis`` (right-hand rule)."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(angle_rad, dtype=float)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def quat_from_rotvec(rotvec: ArrayLike) -> FloatArray:
    """Quaternion(s) of rotation vector(s) (axis * angle, rad); exact near zero."""
    rv = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rv, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(a/2)/a, with its limit 1/2 at a = 0
    scale = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half), scale * rv], axis=-1)


def rotvec_from_quat(q: ArrayLike) -> FloatArray:
    """Rotation vector(s) (axis * angle, rad, angle in ``[0, pi]``) of unit quaternion(s): the inverse
    of :func:`quat_from_rotvec`, sign-safe (q and -q give the same, but at exactly a half turn, where
    either direction is the rotation); exact near zero."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0.0, -q, q)
    v = q[..., 1:4]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    # angle / sin(angle/2), with its limit 2 / w at s = 0
    small = s <= 1e-12
    scale = np.where(small, 2.0 / np.where(small, q[..., :1], 1.0), angle / np.where(small, 1.0, s))
    return scale * v


def rotation_angle(q: ArrayLike) -> FloatArray:
    """Rotation angle in ``[0, pi]`` rad of ``q`` (sign-safe: q and -q give the same angle)."""
    q = np.asarray(q, dtype=float)
    w = np.abs(q[..., 0]) / np.linalg.norm(q, axis=-1)
    v = np.linalg.norm(q[..., 1:4], axis=-1) / np.linalg.norm(q, axis=-1)
    return 2.0 * np.arctan2(v, w)


def angle_between(q1: ArrayLike, q2: ArrayLike) -> FloatArray:
    """Angle in ``[0, pi]`` rad of the rotation that takes ``q1`` to ``q2``."""
    return rotation_angle(qmult(qconj(q1), q2))


def heading_quat(angle_rad: ArrayLike) -> FloatArray:
    """Rotation(s) about the world z axis (heading) by ``angle_rad``."""
    return quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), angle_rad)


def turn_heading(q: ArrayLike, angle_rad: ArrayLike) -> FloatArray:
    """``heading_quat(angle_rad) * q``: orientation(s) turned about the world z axis, written out."""
    q = np.asarray(q, dtype=float)
    half = 0.5 * np.asarray(angle_rad, dtype=float)
    c, s = np.cos(half), np.sin(half)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(np.broadcast_shapes(q.shape, (*np.shape(half), 4)))
    out[..., 0] = c * w - s * z
    out[..., 1] = c * x - s * y
    out[..., 2] = c * y + s * x
    out[..., 3] = c * z + s * w
    return out


def inclination_heading_error(q_est: ArrayLike, q_true: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Split the world-frame error ``q_est * conj(q_true)`` into inclination and heading, rad.

    Inclination is the heading-free part (``2 acos(sqrt(w^2 + z^2))``), heading the rotation about
    world z (``2 atan(|z / w|)``), as in the BROAD benchmark.
    """
    e = qmult(q_est, qconj(q_true))
    w, z = e[..., 0], e[..., 3]
    incl = 2.0 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0.0, 1.0))
    head = 2.0 * np.arctan2(np.abs(z), np.abs(w))
    return incl, head


def unwrap_sign(q: ArrayLike) -> FloatArray:
    """Flip signs along a series so neighbours lie in the same hemisphere (smooth for interpolation)."""
    q = np.array(q, dtype=float)
    if q.ndim != 2 or len(q) == 0:
        return q
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))])
    return q * flips[:, None]


def slerp_series(t_src: ArrayLike, q_src: ArrayLike, t_dst: ArrayLike) -> FloatArray:
    """Spherical-linear interpolation of a quaternion series to new times (clamped at the ends)."""
    from scipy.spatial.transform import Slerp

    t_src = np.asarray(t_src, dtype=float)
    t_dst = np.clip(np.asarray(t_dst, dtype=float), t_src[0], t_src[-1])
    s = Slerp(t_src, rotation_from_quat(q_src))
    return quat_from_rotation(s(t_dst))


def roll_pitch_yaw_from_quat(q_world_from_sensor: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Roll, pitch, yaw (rad) of ``q_world_from_sensor``: the report's aerospace Z-Y-X sequence.

    ``q = Rz(yaw) Ry(pitch) Rx(roll)``; ``pitch`` in ``[-pi/2, pi/2]``, singular at +-90 deg, where
    roll is set to 0 and yaw carries the whole rotation about the vertical (an output format only:
    nothing in armtrack estimates through Euler angles but the report baseline).
    """
    w, x, y, z = unit_components(q_world_from_sensor)
    s_pitch = 2.0 * (w * y - x * z)
    pitch = np.arcsin(np.clip(s_pitch, -1.0, 1.0))
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    locked = np.abs(s_pitch) > 1.0 - 1e-12  # pitch +-90 deg: only yaw -+ roll is defined
    if np.any(locked):  # report it all as yaw, roll 0: R = Rz(yaw) Ry(+-90)
        yaw = np.where(locked, np.arctan2(-2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z)), yaw)
        roll = np.where(locked, 0.0, roll)
    return roll, pitch, yaw


def quat_from_roll_pitch_yaw(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` as scalar-first quaternion(s) (inverse of the function above)."""
    ez = np.array([0.0, 0.0, 1.0])
    ey = np.array([0.0, 1.0, 0.0])
    ex = np.array([1.0, 0.0, 0.0])
    return qmult(
        qmult(quat_from_axis_angle(ez, yaw), quat_from_axis_angle(ey, pitch)), quat_from_axis_angle(ex, roll)
    )
