"""Forward kinematics of the two-segment arm: elbow and wrist positions from segment orientations.

Positions are in metres in the world frame (z up), origin at the shoulder (glenohumeral) joint
centre. A segment's long axis is its ISB ``Y`` axis, pointing proximally, so the distal joint lies at
``-L * Y``:

    elbow = rotate(q_world_from_humerus, [0, -L_upper, 0])
    wrist = elbow + rotate(q_world_from_forearm, [0, -L_forearm, 0])

With the arm hanging (both frames equal to a gravity-aligned ``ref``) the elbow is at ``(0, 0,
-L_upper)`` and the wrist at ``(0, 0, -L_upper - L_forearm)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.arrays import map_rows
from armtrack.core.quat import qconj_mult, unit_frame_axis
from armtrack.kinematics.angles import (
    JointAngles,
    exact_angles,
    joint_angles_from_exact,
    segment_orientations,
)
from armtrack.kinematics.calibration.model import Calibration

FloatArray = NDArray[np.float64]


def forward_kinematics(
    q_world_from_humerus: ArrayLike,
    q_world_from_forearm_seg: ArrayLike,
    upper_len_m: float,
    forearm_len_m: float,
) -> tuple[FloatArray, FloatArray]:
    """Elbow and wrist positions (m, world frame, origin at the shoulder) from segment orientations.

    ``q_world_from_humerus`` / ``q_world_from_forearm_seg``: ISB segment frames (not sensor frames),
    ``(4,)`` or ``(N, 4)``, scalar first. Returns ``(elbow_pos, wrist_pos)``, each ``(3,)`` or
    ``(N, 3)``.
    """
    _check_lengths(upper_len_m, forearm_len_m)
    qh = np.asarray(q_world_from_humerus, dtype=float)
    qf = np.asarray(q_world_from_forearm_seg, dtype=float)
    for name, q in (("q_world_from_humerus", qh), ("q_world_from_forearm_seg", qf)):
        if q.shape[-1] != 4:
            raise ValueError(f"{name} must have shape (4,) or (N, 4), got {q.shape}")
    lu, lf = float(upper_len_m), float(forearm_len_m)
    # each sample on its own: blockwise over series
    return map_rows(lambda qh, qf: _joint_positions(qh, qf, lu, lf), qh, qf)


def _check_lengths(upper_len_m: float, forearm_len_m: float) -> None:
    """``ValueError`` unless both segment lengths are positive (finite) metres."""
    if (
        not (np.isfinite(upper_len_m) and np.isfinite(forearm_len_m))
        or upper_len_m <= 0
        or forearm_len_m <= 0
    ):
        raise ValueError(
            f"segment lengths must be positive metres, got upper {upper_len_m!r}, forearm {forearm_len_m!r}"
        )


def _joint_positions(qh: FloatArray, qf: FloatArray, lu: float, lf: float) -> tuple[FloatArray, FloatArray]:
    """:func:`forward_kinematics` of checked inputs and float lengths (per sample only)."""
    # a segment's distal joint lies at -L along its Y axis (column 1 of its rotation matrix)
    elbow = -lu * unit_frame_axis(qh, 1)
    return elbow, elbow - lf * unit_frame_axis(qf, 1)


@dataclass
class ArmKinematics:
    """:func:`arm_kinematics`: the relative orientation ``q_upper_from_forearm`` (N, 4), the ISB joint
    angles (rad, continuous) and the elbow and wrist positions (m, world frame, origin at the shoulder;
    (N, 3) each)."""

    q_upper_from_forearm: FloatArray
    angles: JointAngles
    elbow_pos: FloatArray
    wrist_pos: FloatArray


def arm_kinematics(
    q_world_from_upper: ArrayLike, q_world_from_forearm: ArrayLike, cal: Calibration
) -> ArmKinematics:
    """Relative orientation, joint angles and joint positions of a series of sensor orientations
    ``(N, 4)`` (one shared world frame) with a calibration, in one pass over the rows.

    The same numbers as ``qconj_mult(q_u, q_f)``, :func:`armtrack.kinematics.angles.joint_angles` (from
    that relative orientation) and :func:`arm_positions`, but each block of rows goes through the
    segment orientations, the angles and the positions while it is in the CPU cache (the segment
    orientations are never written out for the whole series).
    """
    qu = np.asarray(q_world_from_upper, dtype=float)
    qf = np.asarray(q_world_from_forearm, dtype=float)
    if qu.ndim != 2 or qu.shape != qf.shape or qu.shape[1] != 4:
        raise ValueError(f"orientations must both have shape (N, 4), got {qu.shape} and {qf.shape}")
    _check_lengths(cal.upper_arm_length_m, cal.forearm_length_m)
    lu, lf = float(cal.upper_arm_length_m), float(cal.forearm_length_m)

    def per_sample(qu: FloatArray, qf: FloatArray) -> tuple:
        q_rel = qconj_mult(qu, qf)
        q_rh, q_wh, q_wf = segment_orientations(qu, qf, cal)
        return (q_rel, *_joint_positions(q_wh, q_wf, lu, lf), *exact_angles(q_rh, q_wh, q_wf, q_rel))

    q_rel, elbow, wrist, *exact = map_rows(per_sample, qu, qf)
    elbow, wrist = _real_side(elbow, wrist, cal)
    return ArmKinematics(q_rel, joint_angles_from_exact(tuple(exact), False), elbow, wrist)


def arm_positions(
    q_world_from_upper: ArrayLike, q_world_from_forearm: ArrayLike, cal: Calibration
) -> tuple[FloatArray, FloatArray]:
    """Elbow and wrist positions (m, real world frame, origin at the shoulder) from *sensor*
    orientations and a calibration (its mountings and segment lengths).

    For a left arm the kinematics run on the mirrored arm and the positions are mirrored back
    (world ``y`` negated), so they are where the left elbow and wrist really are.
    """
    return positions_from_segments(segment_orientations(q_world_from_upper, q_world_from_forearm, cal), cal)


def positions_from_segments(
    segments: tuple[FloatArray, FloatArray, FloatArray], cal: Calibration
) -> tuple[FloatArray, FloatArray]:
    """:func:`arm_positions` from the output of :func:`segment_orientations` (computed once)."""
    _, q_wh, q_wf = segments
    return _real_side(*forward_kinematics(q_wh, q_wf, cal.upper_arm_length_m, cal.forearm_length_m), cal)


def _real_side(elbow: FloatArray, wrist: FloatArray, cal: Calibration) -> tuple[FloatArray, FloatArray]:
    """Positions of the mirrored (right-handed) kinematics back on the real arm: for a left arm
    world ``y`` negated, else as they are."""
    if cal.side == "left":
        flip = np.array([1.0, -1.0, 1.0])
        return elbow * flip, wrist * flip
    return elbow, wrist
