"""A fit or its mirror twin (``delta + pi``, the carrying cosine negated), offline and online.

The twin fits the gyroscopes as well in planar motion. Here: the twin itself (:func:`_mirror`), the
tests of :mod:`armtrack.kinematics.elbow_twin` on a fit (:func:`_twin_costs`; for an online re-fit on
the buffered past with each sensor's inclination from VQF's offline variant, :func:`_twin_costs_causal`),
the smaller-flexion tie-break where they decide neither way (:func:`_flexion_prior`), and the offline
decision (:func:`_resolve_twin`). The online decision, which also weighs the running heading, is
:meth:`armtrack.kinematics.elbow2dof.online.OnlineElbowHeadingCorrector._resolve_twin`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from armtrack.core.arrays import median_step
from armtrack.core.quat import qconj, qmult
from armtrack.estimation.vqf_estimator import offline_orientation
from armtrack.kinematics.elbow2dof.result import (
    PRIOR_SAMPLES,
    Accelerations,
    Elbow2DofAxes,
    FloatArray,
    _unit,
)
from armtrack.kinematics.elbow_range import bands_along_limb, flexion_prior
from armtrack.kinematics.elbow_twin import hypothesis_costs


def _resolve_twin(t, q_u, q_f, gyr_u, gyr_f, acc: Accelerations, delta: FloatArray, axes: Elbow2DofAxes):
    """``(delta, axes)``, or their mirror twin (:func:`_mirror`) when the tests say so
    (:func:`_twin_costs`), or, where they decide neither way, when it bends the elbow less
    (:func:`_flexion_prior`)."""
    costs = _twin_costs(t, q_u, q_f, gyr_u, gyr_f, acc, delta, axes)
    if costs.twin_wins or (not costs.keep_wins and _flexion_prior(q_u, q_f, delta, axes) < 0):
        return _mirror(delta, axes)
    return delta, axes


def _flexion_prior(q_u: FloatArray, q_f: FloatArray, delta: FloatArray, axes: Elbow2DofAxes) -> int:
    """:func:`armtrack.kinematics.elbow_range.flexion_prior` on at most :data:`PRIOR_SAMPLES` samples
    spread over ``q_*`` (N, 4); 0 where the axes do not show the bands along the limb. The
    smaller-flexion tie-break replaces the heading prior's side, a guess where the bands sit at any
    twist."""
    j1, j2 = _unit(axes.flexion_upper), _unit(axes.pronation_forearm)
    if len(delta) == 0 or not bands_along_limb(j1, j2):
        return 0
    idx = np.linspace(0, len(delta) - 1, min(len(delta), PRIOR_SAMPLES)).astype(int)
    return flexion_prior(q_u[idx], q_f[idx], delta[idx], j1)


def _mirror(delta: FloatArray, axes: Elbow2DofAxes) -> tuple[FloatArray, Elbow2DofAxes]:
    """The mirror twin of a fit: ``delta + pi`` with the carrying cosine negated."""
    return delta + np.pi, replace(axes, carrying_cos=-float(axes.carrying_cos))


def _twin_costs(t, q_u, q_f, gyr_u, gyr_f, acc: Accelerations, delta: FloatArray, axes: Elbow2DofAxes):
    """:func:`armtrack.kinematics.elbow_twin.hypothesis_costs` of a fit (``acc``: upper, forearm)."""
    j1, j2, c = _unit(axes.flexion_upper), _unit(axes.pronation_forearm), float(axes.carrying_cos)
    return hypothesis_costs(t, q_u, q_f, gyr_u, gyr_f, acc[0], acc[1], delta, j1, j2, c)


def _twin_costs_causal(t, q_u, q_f, gyr_u, gyr_f, acc: FloatArray, delta: FloatArray, axes: Elbow2DofAxes):
    """:func:`_twin_costs` of an online re-fit: on the buffered past only, but with each sensor's
    inclination from VQF's offline variant over that buffer (the causal filters' inclination error in
    repeated planar swings, ~2 deg, biases the joint-centre test: one wrong flip in five re-fits on
    simulated report motion). The re-fit's heading is carried over to those orientations through each
    sensor's heading difference: with ``q_o = Rz(h) q`` per sensor, ``delta`` becomes
    ``delta + h_u - h_f``."""
    dt = median_step(t)
    q_uo = offline_orientation(acc[:, :3], gyr_u, dt, t=t)
    q_fo = offline_orientation(acc[:, 3:], gyr_f, dt, t=t)
    d_off = delta + _z_twist(qmult(q_uo, qconj(q_u))) - _z_twist(qmult(q_fo, qconj(q_f)))
    return _twin_costs(t, q_uo, q_fo, gyr_u, gyr_f, (acc[:, :3], acc[:, 3:]), d_off, axes)


def _z_twist(q: FloatArray) -> FloatArray:
    """Angle (rad) of the rotation about world z in each ``q`` (its twist about z)."""
    return 2.0 * np.arctan2(q[:, 3], q[:, 0])
