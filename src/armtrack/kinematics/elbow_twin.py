"""The 2-DoF elbow's mirror twin: a heading half a turn off that the gyroscopes cannot tell apart.

Conventions as :mod:`armtrack.kinematics.elbow2dof`: ``q_world_from_*`` (N, 4) scalar first, rates
rad/s and specific forces m/s^2 in each sensor frame, ``delta`` (rad) the heading applied to the
forearm (``heading_quat(delta) * q_world_from_forearm``), ``j1`` the flexion axis (upper frame),
``j2`` the pronation axis (forearm frame), ``c`` the cosine of the angle between their world directions.

When every rotation of both segments is about one horizontal world axis (the arm moving in a
vertical plane: lifted forward with the elbow flexing, the 2017 report's own experiments), turning the
forearm half a turn about the vertical maps that axis to its opposite: the relative angular velocity
still lies along the flexion axis, so the 2-DoF gyroscope residual is the same for ``delta`` and
``delta + pi``, and the constant-angle residual is the same with ``c`` and ``-c``. The search then
picks either (its weak zero-mean heading prior decides), and the twin is the elbow bent the wrong way
round: simulated report motion, 3 of 4 recordings 75-100 deg off.

What tells them apart is where the elbow is: the joint centre is one point of both segments, so its
specific force, seen from each sensor and turned into the world (``b = R (a + Gamma(r))``, see
:mod:`armtrack.kinematics.joint_centre`, positions from the heading-free magnitude fit), must agree
after the heading correction. Only the horizontal part depends on ``delta``, and in a planar swing
the elbow accelerates horizontally in the plane, which the twin reverses. :func:`twin_is_better`
compares the two hypotheses' total robust cost, gyroscope residuals (the smoother's noise model) plus
joint-centre residuals (:data:`armtrack.kinematics.heading_model.JOINT_ACC_NOISE_M_S2`), on the same
moving samples. Outside planar motion the gyroscope cost of the twin is far the larger and the test
keeps the estimate; in planar motion the accelerations decide (simulated report motion: the right
hypothesis 2-5x cheaper on every seed).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from armtrack.core.quat import qrotate
from armtrack.kinematics import elbow2dof_model as em
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.joint_centre import estimate_joint_centre

FloatArray = NDArray[np.float64]

#: Samples with either rate above this (rad/s) enter the comparison (the elbow fit's moving threshold).
MOVING_RATE_RAD_S = 0.1
#: At most this many samples are compared (evenly spread over the moving ones).
MAX_SAMPLES = 6000


def hypothesis_costs(
    t: FloatArray,
    q_u: FloatArray,
    q_f: FloatArray,
    gyr_u: FloatArray,
    gyr_f: FloatArray,
    acc_u: FloatArray,
    acc_f: FloatArray,
    delta: FloatArray,
    j1: FloatArray,
    j2: FloatArray,
    c: float,
) -> tuple[float, float]:
    """Robust costs (sums of Huber-capped squared normalised residuals) of ``(delta, c)`` and of its
    twin ``(delta + pi, -c)``; ``(nan, nan)`` without enough moving samples or joint-centre fit.

    ``t`` (N,) s; the arrays are one recording's (or window's) consecutive samples.
    """
    n = len(t)
    moving = (np.linalg.norm(gyr_u, axis=1) > MOVING_RATE_RAD_S) | (
        np.linalg.norm(gyr_f, axis=1) > MOVING_RATE_RAD_S
    )
    sel = np.flatnonzero(moving)
    if n < 3 or len(sel) < 50:
        return float("nan"), float("nan")
    dt = float(np.median(np.diff(t)))
    jc = estimate_joint_centre(acc_u, gyr_u, acc_f, gyr_f, dt)
    if not np.isfinite(jc.residual_rms_m_s2):
        return float("nan"), float("nan")
    if len(sel) > MAX_SAMPLES:
        sel = sel[np.linspace(0, len(sel) - 1, MAX_SAMPLES).astype(int)]
    b_u = qrotate(q_u[sel], _joint_acc(acc_u, gyr_u, t, jc.r_upper, sel))
    b_f = qrotate(q_f[sel], _joint_acc(acc_f, gyr_f, t, jc.r_forearm, sel))
    w_u, w_f, d = gyr_u[sel], gyr_f[sel], delta[sel]
    sig = em.sigmas(w_u, w_f)
    k2 = hm.HUBER_K**2

    def cost(dd: FloatArray, cc: float) -> float:
        coef = em.coefficients(*em.world_vectors(q_u[sel], q_f[sel], w_u, w_f, j1, j2), cc)
        r, _ = em.evaluate(coef, dd)
        gyro = np.minimum((r / sig) ** 2, k2).sum()
        co, si = np.cos(dd), np.sin(dd)
        ex = b_u[:, 0] - (co * b_f[:, 0] - si * b_f[:, 1])
        ey = b_u[:, 1] - (si * b_f[:, 0] + co * b_f[:, 1])
        acc = np.minimum((ex * ex + ey * ey) / hm.JOINT_ACC_NOISE_M_S2**2, k2).sum()
        return float(gyro + acc)

    return cost(d, c), cost(d + np.pi, -c)


def twin_is_better(
    t: FloatArray,
    q_u: FloatArray,
    q_f: FloatArray,
    gyr_u: FloatArray,
    gyr_f: FloatArray,
    acc_u: FloatArray,
    acc_f: FloatArray,
    delta: FloatArray,
    j1: FloatArray,
    j2: FloatArray,
    c: float,
) -> bool:
    """Whether the twin ``(delta + pi, -c)`` costs less (arguments as :func:`hypothesis_costs`)."""
    keep, twin = hypothesis_costs(t, q_u, q_f, gyr_u, gyr_f, acc_u, acc_f, delta, j1, j2, c)
    return bool(np.isfinite(keep) and np.isfinite(twin) and twin < keep)


def _joint_acc(
    acc: FloatArray, gyr: FloatArray, t: FloatArray, r: FloatArray, sel: NDArray[np.intp]
) -> FloatArray:
    """``a + w x (w x r) + w_dot x r`` at the samples ``sel`` (central difference of the full series)."""
    lo, hi = np.maximum(sel - 1, 0), np.minimum(sel + 1, len(t) - 1)
    w_dot = (gyr[hi] - gyr[lo]) / np.maximum(t[hi] - t[lo], 1e-9)[:, None]
    w = gyr[sel]
    return acc[sel] + np.cross(w, np.cross(w, r)) + np.cross(w_dot, r)
