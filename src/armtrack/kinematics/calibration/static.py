"""Calibration from static poses: hanging, T-pose, or both.

At rest the accelerometer measures "up" (the specific force against gravity), which fixes one
segment axis per pose in each sensor frame (samples are averaged; any twist of the band about the
arm, either way round, and any position along the segment):

* :func:`calibrate_static` ``pose="hanging"``: arm hanging, elbow straight (palm forward or facing the
  thigh — it does not matter): gravity gives each segment's long axis ``Y`` in its sensor frame.
* :func:`calibrate_static` ``pose="tpose"``: arm abducted 90 deg in the frontal plane, elbow straight,
  palm down, no humeral rotation: gravity (up) gives the humerus ``Z`` and the forearm ``-X`` (palm
  down = 90 deg pronation from the anatomical palm-forward pose). With ``q_world_from_upper`` the
  arm's horizontal direction also gives the reference heading.
* :func:`calibrate_two_poses`: hanging + T-pose, the full frames from static poses only.

Left-arm data are mirrored first (see :mod:`armtrack.kinematics.calibration.model`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.anatomy import X_AXIS, Y_AXIS, Z_AXIS
from armtrack.core.quat import normalize, qconj, qmult, qrotate
from armtrack.kinematics.calibration.model import (
    Calibration,
    _check_side,
    _replace,
    _side_q,
    _side_v,
    _unit,
    align_axis,
    quat_segment_from_axes,
)

FloatArray = NDArray[np.float64]


def _mean_direction(v: ArrayLike, what: str) -> FloatArray:
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        v = v[None, :]
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"{what}: expected a vector (3,) or samples (N, 3), got shape {v.shape}")
    return _unit(np.nanmean(v, axis=0), what)


def calibrate_static(
    pose: str,
    acc_upper: ArrayLike,
    acc_forearm: ArrayLike,
    q_world_from_upper: ArrayLike | None = None,
    q_world_from_forearm: ArrayLike | None = None,
    *,
    base: Calibration | None = None,
    side: str = "right",
) -> Calibration:
    """Refine ``base`` (default: default mounting) from one static pose; fixes one axis per segment.

    ``acc_*``: accelerometer in the sensor frame, m/s^2, ``(3,)`` or ``(N, 3)`` samples of the still
    pose (averaged). At rest the accelerometer measures "up" (specific force against gravity).

    * ``"hanging"``: arm hanging, elbow extended: up = humerus ``Y`` = forearm ``Y``.
    * ``"tpose"``: arm abducted 90 deg in the frontal plane, elbow extended, palm down, no humeral
      rotation: up = humerus ``Z`` = forearm ``-X``. With ``q_world_from_upper`` (world, heading
      consistent with later data) the reference heading is set so the arm points to the body's side.

    Each axis is set by the smallest rotation of the base mounting; the rest comes from ``base``.
    ``q_world_from_forearm`` is accepted for symmetry and unused.
    """
    _check_side(side)
    base = base if base is not None else Calibration(side=side)
    if base.side != side:
        raise ValueError(f"base calibration is for the {base.side} arm, but side={side!r}")
    up_u = _mean_direction(_side_v(acc_upper, side), f"{pose} pose, upper accelerometer")
    up_f = _mean_direction(_side_v(acc_forearm, side), f"{pose} pose, forearm accelerometer")
    heading = base.heading_ref_rad
    quality = dict(base.quality)
    if pose == "hanging":
        q_hu = align_axis(base.q_humerus_from_upper_sensor, Y_AXIS, up_u)
        q_fu = align_axis(base.q_forearm_from_forearm_sensor, Y_AXIS, up_f)
        quality["hanging_long_axis_upper_sensor"] = up_u.tolist()
        quality["hanging_long_axis_forearm_sensor"] = up_f.tolist()
    elif pose == "tpose":
        q_hu = align_axis(base.q_humerus_from_upper_sensor, Z_AXIS, up_u)
        q_fu = align_axis(base.q_forearm_from_forearm_sensor, -X_AXIS, up_f)
        if q_world_from_upper is not None:
            heading = _heading_from_tpose(q_world_from_upper, q_hu, side)
            quality["heading_source"] = "tpose"
    else:
        raise ValueError(f"unknown static pose {pose!r}; expected 'hanging' or 'tpose'")
    method = f"{base.method}+{pose}" if base.method not in ("default", "") else pose
    return _replace(
        base,
        q_humerus_from_upper_sensor=q_hu,
        q_forearm_from_forearm_sensor=q_fu,
        heading_ref_rad=heading,
        method=method,
        quality=quality,
    )


def _heading_from_tpose(q_world_from_upper: ArrayLike, q_humerus_from_upper: FloatArray, side: str) -> float:
    """Real-world reference heading from the humerus direction in a T-pose (arm points to the side)."""
    q = np.asarray(q_world_from_upper, float)
    if q.ndim == 2:  # a still pose: the mean of hemisphere-aligned samples
        q = (q * np.sign(q @ q[0])[:, None]).mean(axis=0)
    q = _side_q(normalize(q), side)
    distal_world = qrotate(qmult(q, qconj(q_humerus_from_upper)), -Y_AXIS)
    # right arm: distal = body's right = Rz(h) (0, -1, 0)  ->  h = atan2(dy, dx) + 90 deg
    h = math.atan2(float(distal_world[1]), float(distal_world[0])) + math.pi / 2
    h = math.remainder(h, 2 * math.pi)
    return h if side == "right" else -h


def calibrate_two_poses(
    hanging: tuple[ArrayLike, ArrayLike],
    tpose: tuple[ArrayLike, ArrayLike],
    q_world_from_upper_tpose: ArrayLike | None = None,
    *,
    side: str = "right",
    base: Calibration | None = None,
) -> Calibration:
    """Full mountings from two static poses: ``hanging = (acc_upper, acc_forearm)`` gives ``Y``,
    ``tpose = (acc_upper, acc_forearm)`` gives humerus ``Z`` / forearm ``-X`` (orthogonalised to ``Y``).
    See :func:`calibrate_static` for the poses; the heading comes from the T-pose when
    ``q_world_from_upper_tpose`` is given."""
    _check_side(side)
    base = base if base is not None else Calibration(side=side)
    y_u = _mean_direction(_side_v(hanging[0], side), "hanging pose, upper accelerometer")
    y_f = _mean_direction(_side_v(hanging[1], side), "hanging pose, forearm accelerometer")
    up_u = _mean_direction(_side_v(tpose[0], side), "T-pose, upper accelerometer")
    up_f = _mean_direction(_side_v(tpose[1], side), "T-pose, forearm accelerometer")
    q_hu = quat_segment_from_axes(y_u, z_s=up_u)
    q_fu = quat_segment_from_axes(y_f, x_s=-up_f)
    quality = {
        "orthogonality_upper_deg": math.degrees(math.asin(min(1.0, abs(float(np.dot(y_u, up_u)))))),
        "orthogonality_forearm_deg": math.degrees(math.asin(min(1.0, abs(float(np.dot(y_f, up_f)))))),
    }
    heading = base.heading_ref_rad
    if q_world_from_upper_tpose is not None:
        heading = _heading_from_tpose(q_world_from_upper_tpose, q_hu, side)
        quality["heading_source"] = "tpose"
    return _replace(
        base,
        q_humerus_from_upper_sensor=q_hu,
        q_forearm_from_forearm_sensor=q_fu,
        heading_ref_rad=heading,
        method="hanging+tpose",
        quality=quality,
    )
