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

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.arrays import map_rows
from armtrack.core.quat import unit_frame_axis
from armtrack.kinematics.angles import segment_orientations
from armtrack.kinematics.calibration import Calibration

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
    if (
        not (np.isfinite(upper_len_m) and np.isfinite(forearm_len_m))
        or upper_len_m <= 0
        or forearm_len_m <= 0
    ):
        raise ValueError(
            f"segment lengths must be positive metres, got upper {upper_len_m!r}, forearm {forearm_len_m!r}"
        )
    qh = np.asarray(q_world_from_humerus, dtype=float)
    qf = np.asarray(q_world_from_forearm_seg, dtype=float)
    for name, q in (("q_world_from_humerus", qh), ("q_world_from_forearm_seg", qf)):
        if q.shape[-1] != 4:
            raise ValueError(f"{name} must have shape (4,) or (N, 4), got {q.shape}")
    lu, lf = float(upper_len_m), float(forearm_len_m)

    def per_sample(qh: FloatArray, qf: FloatArray) -> tuple[FloatArray, FloatArray]:
        # a segment's distal joint lies at -L along its Y axis (column 1 of its rotation matrix)
        elbow = -lu * unit_frame_axis(qh, 1)
        return elbow, elbow - lf * unit_frame_axis(qf, 1)

    return map_rows(per_sample, qh, qf)  # each sample on its own: blockwise over series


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
    elbow, wrist = forward_kinematics(q_wh, q_wf, cal.upper_arm_length_m, cal.forearm_length_m)
    if cal.side == "left":
        flip = np.array([1.0, -1.0, 1.0])
        elbow, wrist = elbow * flip, wrist * flip
    return elbow, wrist
