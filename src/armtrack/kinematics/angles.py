"""Joint angles: ISB shoulder and elbow angles (Wu et al. 2005) and the report's arm-vector angle.

All angles in rad (``*_deg`` only in :meth:`JointAngles.as_deg`). Definitions (``core/anatomy.py``,
``docs/conventions.md``):

* shoulder = humerus relative to the gravity-aligned ``ref`` (no thorax sensor), ISB Y-X-Y:
  ``q_ref_from_humerus = Ry(plane) Rx(-elevation) Ry(rotation)``; plane 0 = abduction in the frontal
  plane, +90 deg = forward flexion; elevation >= 0; rotation positive = internal.
* elbow = forearm relative to humerus, ISB Z-X-Y: ``q_humerus_from_forearm = Rz(flexion)
  Rx(-carrying) Ry(pronation)``; flexion positive bends the hand up; carrying positive = valgus;
  pronation positive = pronation (0 = palm forward with the arm hanging).
* ``elbow_angle`` (the report's arm-vector angle): the angle between the two *sensors'* x axes in the
  world frame, ``acos(x_upper . x_forearm)`` in ``[0, pi]``; independent of the calibration.

Gimbal lock of the shoulder (elevation 0, arm hanging): plane and axial rotation are then one
rotation about the vertical. With ``continuous=True`` (default for series) the plane is *held* at its
last well-defined value while elevation is below ``gimbal_hold_rad`` (5 deg: with ~1 deg orientation
error the plane's error is ~1/sin(elevation) deg, 11 deg at 5 deg elevation), the well-defined sum
``plane + rotation`` goes into ``rotation``, and both series are unwrapped in time (continuous, not
limited to +-180 deg). Before the first well-defined sample the held plane is 0. This is causal, so
a live stream (:class:`ShoulderContinuity`) gives the same numbers. Inside the hold zone the triple
differs from the exact decomposition by a rotation of at most ``2 * elevation``. With
``continuous=False`` the exact decomposition of ``anatomy.shoulder_angles_from_quat`` is returned
(wrapped to +-180 deg; plane 0 only at exact lock).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.anatomy import elbow_angles_from_quat, shoulder_angles_from_quat
from armtrack.core.arrays import map_rows, remainder_2pi
from armtrack.core.quat import qconj, qconj_mult, qmult, unit_frame_axis
from armtrack.kinematics.calibration.model import Calibration, mirror_quat

FloatArray = NDArray[np.float64]

#: Below this elevation (rad) the plane of elevation is held (see module docstring).
GIMBAL_HOLD_RAD = math.radians(5.0)


@dataclass
class JointAngles:
    """Joint angles in rad, each ``(N,)`` (or floats for a single sample); see module docstring."""

    shoulder_plane: FloatArray
    shoulder_elevation: FloatArray
    shoulder_rotation: FloatArray
    elbow_flexion: FloatArray
    elbow_carrying: FloatArray
    elbow_pronation: FloatArray
    elbow_angle: FloatArray

    def as_deg(self) -> dict[str, FloatArray]:
        """The result-table columns ``*_deg`` (``elbow_angle_deg``, ``elbow_flexion_deg``, ...)."""
        return {
            "elbow_angle_deg": np.degrees(self.elbow_angle),
            "elbow_flexion_deg": np.degrees(self.elbow_flexion),
            "elbow_pronation_deg": np.degrees(self.elbow_pronation),
            "elbow_carrying_deg": np.degrees(self.elbow_carrying),
            "shoulder_plane_deg": np.degrees(self.shoulder_plane),
            "shoulder_elevation_deg": np.degrees(self.shoulder_elevation),
            "shoulder_rotation_deg": np.degrees(self.shoulder_rotation),
        }


def arm_vector_angle(q_world_from_upper: ArrayLike, q_world_from_forearm: ArrayLike) -> FloatArray:
    """The report's elbow angle: angle (rad, ``[0, pi]``) between both sensors' x axes in the world."""
    xu = unit_frame_axis(q_world_from_upper, 0)
    xf = unit_frame_axis(q_world_from_forearm, 0)
    # angle between unit vectors, precise at 0 and pi: 2 atan2(|a - b|, |a + b|)
    d, s = xu - xf, xu + xf
    return 2.0 * np.arctan2(
        np.sqrt(np.einsum("...i,...i->...", d, d)), np.sqrt(np.einsum("...i,...i->...", s, s))
    )


def arm_vector_angle_from_relative(q_upper_from_forearm: ArrayLike) -> FloatArray:
    """:func:`arm_vector_angle` from the relative orientation alone (the upper band's x axis is
    ``(1, 0, 0)`` in its own frame; the forearm band's is column 0 of ``q_upper_from_forearm``)."""
    xf = unit_frame_axis(q_upper_from_forearm, 0)
    # |x_u - x_f| and |x_u + x_f| with x_u = e_x
    d = np.sqrt((xf[..., 0] - 1.0) ** 2 + xf[..., 1] ** 2 + xf[..., 2] ** 2)
    s = np.sqrt((xf[..., 0] + 1.0) ** 2 + xf[..., 1] ** 2 + xf[..., 2] ** 2)
    return 2.0 * np.arctan2(d, s)


def segment_orientations(
    q_world_from_upper: ArrayLike, q_world_from_forearm: ArrayLike, cal: Calibration
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(q_ref_from_humerus, q_world_from_humerus, q_world_from_forearm_seg)`` from sensor orientations.

    ``q_world_from_humerus = q_world_from_upper * conj(q_humerus_from_upper_sensor)`` (likewise for the
    forearm); for a left arm the sensor orientations are mirrored first and the segment frames are
    those of the mirrored (right) arm in the mirrored world (see ``calibration`` module docstring).
    """
    qu = np.asarray(q_world_from_upper, dtype=float)
    qf = np.asarray(q_world_from_forearm, dtype=float)
    if qu.shape[-1] != 4 or qf.shape[-1] != 4:
        raise ValueError(f"orientations must have shape (4,) or (N, 4), got {qu.shape} and {qf.shape}")
    if cal.side == "left":
        qu, qf = mirror_quat(qu), mirror_quat(qf)
    q_wh = qmult(qu, qconj(cal.q_humerus_from_upper_sensor))
    q_wf = qmult(qf, qconj(cal.q_forearm_from_forearm_sensor))
    q_rh = qmult(qconj(cal.q_world_from_ref()), q_wh)
    return q_rh, q_wh, q_wf


def _wrap(a: FloatArray) -> FloatArray:
    """Angle(s) wrapped to ``[-pi, pi)`` (``np.remainder(a + pi, 2 pi) - pi``)."""
    return remainder_2pi(a + np.pi) - np.pi


class ShoulderContinuity:
    """Causal gimbal-lock hold and unwrapping of (plane, rotation), sample by sample or in batch.

    State: the held plane (last plane with elevation >= ``hold_rad``; 0 at start) and the previous
    outputs (for unwrapping). :meth:`process` equals a loop of :meth:`update`.
    """

    def __init__(self, hold_rad: float = GIMBAL_HOLD_RAD) -> None:
        self.hold_rad = float(hold_rad)
        self.reset()

    def reset(self) -> None:
        """Forget the held plane and the unwrapping history."""
        self._held = 0.0
        self._prev: tuple[float, float] | None = None

    def update(self, plane: float, elevation: float, rotation: float) -> tuple[float, float]:
        """One sample of exact (wrapped) angles in, continuous ``(plane, rotation)`` out (rad)."""
        p, r = self.process(np.array([plane]), np.array([elevation]), np.array([rotation]))
        return float(p[0]), float(r[0])

    def process(
        self, plane: FloatArray, elevation: FloatArray, rotation: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Arrays ``(N,)`` of exact angles in, continuous ``(plane, rotation)`` ``(N,)`` out (rad)."""
        plane = np.asarray(plane, dtype=float)
        elevation = np.asarray(elevation, dtype=float)
        total = plane + np.asarray(rotation, dtype=float)
        n = len(plane)
        if n == 0:
            return plane.copy(), plane.copy()
        free = (elevation >= self.hold_rad) & np.isfinite(plane)
        # forward-fill the plane from the last free sample (the held value before the first one)
        idx = np.where(free, np.arange(n), -1)
        idx = np.maximum.accumulate(idx)
        held = np.where(idx >= 0, plane[np.maximum(idx, 0)], self._held)
        p = np.where(free, plane, held)
        r = total - p
        p, r = _wrap(p), _wrap(r)
        ok = np.isfinite(p) & np.isfinite(r)
        if ok.all():  # the common case: unwrap the whole series, no copies through the mask
            out_p, out_r = self._unwrap(p, r)
        else:
            out_p = np.full(n, np.nan)
            out_r = np.full(n, np.nan)
            if np.any(ok):
                out_p[ok], out_r[ok] = self._unwrap(p[ok], r[ok])
        if np.isfinite(held[-1]):
            self._held = float(held[-1])
        return out_p, out_r

    def _unwrap(self, pp: FloatArray, rr: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Finite wrapped ``(plane, rotation)`` (non-empty) unwrapped from the previous outputs on:
        ``out[i] = out[i-1] + wrap(raw[i] - out[i-1])``; remembers the last outputs."""
        p0, r0 = self._prev if self._prev is not None else (pp[0], rr[0])
        out_p = p0 + np.cumsum(_wrap(np.diff(np.concatenate([[p0], pp]))))
        out_r = r0 + np.cumsum(_wrap(np.diff(np.concatenate([[r0], rr]))))
        self._prev = (float(out_p[-1]), float(out_r[-1]))
        return out_p, out_r


def joint_angles(
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    cal: Calibration,
    *,
    continuous: bool = True,
    gimbal_hold_rad: float = GIMBAL_HOLD_RAD,
) -> JointAngles:
    """ISB shoulder and elbow angles and the arm-vector angle from sensor orientations (rad).

    ``q_world_from_upper`` / ``q_world_from_forearm``: scalar-first ``(4,)`` or ``(N, 4)``, one shared
    world frame (heading-consistent). A single quaternion gives float fields, and ``continuous`` only
    applies to series (see the module docstring for the gimbal-lock handling).
    """
    segments = segment_orientations(q_world_from_upper, q_world_from_forearm, cal)
    return joint_angles_from_segments(
        segments,
        q_world_from_upper,
        q_world_from_forearm,
        continuous=continuous,
        gimbal_hold_rad=gimbal_hold_rad,
    )


def joint_angles_from_segments(
    segments: tuple[FloatArray, FloatArray, FloatArray],
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    *,
    continuous: bool = True,
    gimbal_hold_rad: float = GIMBAL_HOLD_RAD,
    q_upper_from_forearm: ArrayLike | None = None,
) -> JointAngles:
    """:func:`joint_angles` from the output of :func:`segment_orientations` (computed once, shared
    with forward kinematics) and the sensor orientations (for the arm-vector angle; or give their
    relative orientation ``q_upper_from_forearm`` when it is at hand)."""
    q_rh, q_wh, q_wf = (np.asarray(q, dtype=float) for q in segments)
    if q_upper_from_forearm is not None:
        vectors: tuple[FloatArray, ...] = (np.asarray(q_upper_from_forearm, dtype=float),)
    else:
        vectors = (np.asarray(q_world_from_upper, dtype=float), np.asarray(q_world_from_forearm, dtype=float))
    # each sample on its own: blockwise over a series (the same numbers, from the CPU cache)
    exact = map_rows(exact_angles, q_rh, q_wh, q_wf, *vectors)
    return joint_angles_from_exact(exact, np.ndim(q_rh) == 1, continuous, gimbal_hold_rad)


def exact_angles(q_rh: FloatArray, q_wh: FloatArray, q_wf: FloatArray, *vec: FloatArray) -> tuple:
    """The exact (wrapped) angles of each sample, in :class:`JointAngles`' order, from the segment
    orientations of :func:`segment_orientations` and the arm vectors' source: the relative orientation
    ``q_upper_from_forearm`` alone, or both sensor orientations (upper, forearm). Per sample only (any
    block of rows gives the same numbers)."""
    angle = arm_vector_angle_from_relative(*vec) if len(vec) == 1 else arm_vector_angle(*vec)
    return (
        *shoulder_angles_from_quat(q_rh),
        *elbow_angles_from_quat(qconj_mult(q_wh, q_wf)),
        angle,
    )


def joint_angles_from_exact(
    exact: tuple, single: bool, continuous: bool = True, gimbal_hold_rad: float = GIMBAL_HOLD_RAD
) -> JointAngles:
    """:class:`JointAngles` of :func:`exact_angles`' output: the shoulder's plane and rotation made
    continuous over a series (``continuous``, :class:`ShoulderContinuity`); floats for one sample
    (``single``)."""
    plane, elev, rot, flex, carry, pron, angle = exact
    if continuous and not single:
        plane, rot = ShoulderContinuity(gimbal_hold_rad).process(plane, elev, rot)
    vals = [plane, elev, rot, flex, carry, pron, angle]
    if single:
        vals = [float(v) for v in vals]
    return JointAngles(*vals)  # type: ignore[arg-type]
