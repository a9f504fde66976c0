"""Which elbow model the recording identifies: the 2-DoF elbow, or its degenerate case, the hinge.

Conventions as :mod:`armtrack.kinematics.heading` / :mod:`armtrack.kinematics.elbow2dof`:
``q_world_from_*`` (N, 4) scalar first, rates rad/s, accelerations m/s^2, ``delta_rad`` the heading
(about world z) applied to the forearm sensor's orientation.

The 2-DoF elbow (flexion axis fixed in the upper band, pronation axis in the forearm band) needs a
motion that tells its flexion axis apart: when the forearm does not rotate about its own axis, the
2-DoF twist search is ambiguous by construction (every pronation axis fits a hinge), and a heading
taken from an arbitrary one of the candidates can be far off (OpenAXES circle-150, a robot hinge:
41 deg). The same motion is then exactly a hinge, which the 1-DoF model (one axis in both frames)
does identify. :func:`correct_heading_elbow_or_hinge` therefore runs the 2-DoF correction and, only
when its axes are *not* identified, the hinge correction, and compares how well each corrected result
explains the measured relative angular velocity ``w_rel = R(q_upper_from_forearm) w_f - w_u`` (upper
frame, moving samples): the 2-DoF model allows ``w_rel`` in the plane of ``j1`` and ``R j2``, the hinge
only along ``j_u``; the rms of the rest is each model's residual (rad/s, :func:`unexplained_rate_rms`).
The hinge's residual has two components (perpendicular to a line), the 2-DoF's one (normal to a plane),
so with the same isotropic noise ``r_hinge^2 = 2 r_2dof^2``: the hinge is taken when
``r_hinge^2 <= 2 r_2dof^2``, i.e. when it explains the motion at least as well per constrained
component. The 2-DoF model has one degree of freedom more, so with a right heading and real
pronation its residual is far the smaller (simulated Myo flexion with pronation: 0.02 vs 0.35 rad/s);
the hinge wins on a hinge, and where the 2-DoF result went wrong (the OpenAXES robot hinge: 2-DoF
alone 1.5 / 41 / 1.9 deg, the selection 1.1 / 1.1 / 1.0). Otherwise the 2-DoF result stands with its
warning (a Myo forearm that flexes without pronating: the 2-DoF prior of the pronation axis along the
band's x still gives the right answer there). Which model was
used, and both residuals, are reported (``model``, ``note``).

Known limit: the 2-DoF fit assumes the forearm band's x axis lies along the forearm (the Myo's, the
prior of its pronation axis). IMUs strapped otherwise on a joint that moves as a hinge can make the
2-DoF fit confident and wrong (synthetic hinges with random axes and little upper-arm motion: 12-108
deg); ``--joint hinge`` is the model for them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.quat import qconj, qmult, qrotate
from armtrack.kinematics.axis import MOVING_RATE_RAD_S, HingeAxes
from armtrack.kinematics.elbow2dof import Elbow2DofAxes, correct_heading_elbow_offline
from armtrack.kinematics.heading import correct_heading_offline

FloatArray = NDArray[np.float64]


@dataclass
class ElbowOrHingeCorrection:
    """Result of :func:`correct_heading_elbow_or_hinge`.

    ``model`` is ``"elbow"`` (2-DoF) or ``"hinge"``; ``elbow_axes`` the 2-DoF axes (identified or not,
    for the calibration, which uses them only when identified); ``hinge_axes`` the hinge axes when the
    hinge was tried (else None); ``note`` says what was done and why (empty when the 2-DoF axes were
    identified); ``axes_moves`` where the 2-DoF correction found the flexion axis moved (a band slid),
    ``(s since the first sample, deg)``, when the 2-DoF result is kept.
    """

    q_world_from_forearm: FloatArray
    delta_rad: FloatArray
    model: str
    elbow_axes: Elbow2DofAxes
    hinge_axes: HingeAxes | None
    note: str
    axes_moves: list[tuple[float, float]] = field(default_factory=list)


def correct_heading_elbow_or_hinge(
    t: ArrayLike,
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    gyr_upper: ArrayLike,
    gyr_forearm: ArrayLike,
    acc_upper: ArrayLike | None = None,
    acc_forearm: ArrayLike | None = None,
) -> ElbowOrHingeCorrection:
    """Offline heading correction with the elbow model the motion identifies (module docstring)."""
    elbow = correct_heading_elbow_offline(
        t, q_world_from_upper, q_world_from_forearm, gyr_upper, gyr_forearm, acc_upper, acc_forearm
    )
    if elbow.axes.excited:
        return ElbowOrHingeCorrection(
            elbow.q_world_from_forearm, elbow.delta_rad, "elbow", elbow.axes, None, "", elbow.axes_moves
        )
    hinge = correct_heading_offline(
        t,
        q_world_from_upper,
        q_world_from_forearm,
        gyr_upper,
        gyr_forearm,
        acc_upper,
        acc_forearm,
        dof=1,
    )
    ha = hinge.axes
    assert isinstance(ha, HingeAxes)
    q_u = np.asarray(q_world_from_upper, dtype=float)
    w_u, w_f = np.asarray(gyr_upper, dtype=float), np.asarray(gyr_forearm, dtype=float)
    r_elbow = unexplained_rate_rms(
        q_u, elbow.q_world_from_forearm, w_u, w_f, elbow.axes.flexion_upper, elbow.axes.pronation_forearm
    )
    r_hinge = unexplained_rate_rms(q_u, hinge.q_world_from_forearm, w_u, w_f, ha.j_upper, None)
    figures = f"unexplained relative rate: hinge {r_hinge:.3f}, 2-DoF {r_elbow:.3f} rad/s rms"
    if r_hinge**2 <= 2.0 * r_elbow**2:
        note = (
            f"elbow axes: {elbow.axes.message}; the motion is a hinge ({figures}): hinge heading"
            " correction used"
        )
        if not ha.excited:
            note += f" (hinge axis: {ha.message})"
        return ElbowOrHingeCorrection(
            hinge.q_world_from_forearm, hinge.delta_rad, "hinge", elbow.axes, ha, note
        )
    note = f"elbow axes: {elbow.axes.message}; 2-DoF result kept ({figures})"
    return ElbowOrHingeCorrection(
        elbow.q_world_from_forearm, elbow.delta_rad, "elbow", elbow.axes, ha, note, elbow.axes_moves
    )


def unexplained_rate_rms(
    q_world_from_upper: FloatArray,
    q_world_from_forearm: FloatArray,
    gyr_upper: FloatArray,
    gyr_forearm: FloatArray,
    axis_upper: ArrayLike,
    axis_forearm: ArrayLike | None,
) -> float:
    """Rms (rad/s) of the relative angular velocity a joint model does not allow, on moving samples.

    ``w_rel = R(q_upper_from_forearm) w_f - w_u`` in the upper frame. Hinge (``axis_forearm`` None):
    the part perpendicular to ``axis_upper``. 2-DoF: the part along the normal of the plane spanned by
    ``axis_upper`` (flexion, upper frame) and ``R axis_forearm`` (pronation, mapped to the upper frame).
    ``nan`` without moving samples.
    """
    q_uf = qmult(qconj(q_world_from_upper), q_world_from_forearm)
    w_rel = qrotate(q_uf, gyr_forearm) - gyr_upper
    moving = (np.linalg.norm(gyr_upper, axis=1) > MOVING_RATE_RAD_S) | (
        np.linalg.norm(gyr_forearm, axis=1) > MOVING_RATE_RAD_S
    )
    if not moving.any():
        return float("nan")
    j1 = np.asarray(axis_upper, dtype=float)
    j1 = j1 / np.linalg.norm(j1)
    if axis_forearm is None:
        e = w_rel - np.outer(w_rel @ j1, j1)
        return float(np.sqrt(np.mean(np.sum(e[moving] ** 2, axis=1))))
    n = np.cross(j1, qrotate(q_uf, np.asarray(axis_forearm, dtype=float)))
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
    e = np.sum(w_rel * n, axis=1)
    return float(np.sqrt(np.mean(e[moving] ** 2)))
