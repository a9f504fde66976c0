"""The methods armtrack is measured against, and armtrack itself, each as ``(q_upper, q_forearm)`` estimates.

Every function takes a :class:`bench.accuracy.data.PairTrial` and returns the two orientation series
``q_world_from_sensor`` (N, 4) scalar first; the relative orientation ``conj(q_u) q_f`` is what is scored.

* ``vqf``: VQF 6D per sensor (causal), no correction.
* ``vqf_1d_corr``: VQF 6D + ``qmt.headingCorrection(..., constraint='1d_corr')`` (Laidig et al. 2017)
  with the axis from ``qmt.jointAxisEstHingeOlsson`` (Olsson et al. 2020). qmt defaults otherwise.
* ``report``: armtrack's ReportEstimator (Euler complementary filter), yaw from a 6D VQF standing in
  for the onboard quaternion these IMUs lack, scored by the arm-vector angle (see run.py).
* ``ring``: RING (Bachhuber et al.), ``imt-ring``'s shipped parameters, no axis given (two-body chain).
* ``armtrack_offline``: offline VQF per sensor + :func:`correct_heading_offline` (dof=1 on these hinges)
  + :func:`project_hinge` of the corrected relative orientation (gated: only where it fits a hinge).
* ``armtrack_online``: causal VQF per sensor + :class:`OnlineHeadingCorrector` (dof=1), axes
  estimated online from the motion so far, + causal :func:`project_hinge` with the corrector's
  current axes.
* ``armtrack_online_known_axes``: as ``armtrack_online`` but with the hinge axes known from the start
  (fitted on the whole recording by the offline correction, as axes fitted on an earlier recording of
  the same mounting would be; the library takes them, the CLI does not);
  the heading is still corrected causally. This is the information ``vqf_1d_corr`` has: its Olsson
  axis is fitted on the whole recording, only its heading estimate is causal ('backward' windows).
* every ``armtrack_*`` method first pairs the two streams at the lag between them that the joint
  centre's acceleration finds (:mod:`armtrack.kinematics.stream_lag`: offline on the whole
  recording, online causally from 20 s on), where it applies, as ``armtrack process`` does.
* ``armtrack_*_heading``: the same without the projection (heading correction only), for comparison.
* ``armtrack_process_default``: what ``armtrack process`` does by default (``--joint elbow``): offline
  VQF + :func:`correct_heading_elbow_or_hinge` (the 2-DoF elbow, or the hinge when the motion does not
  identify the 2-DoF axes but fits a hinge), no projection. For users: these joints are hinges, the
  1-DoF columns above are the method for them; this column shows the default does not break on them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from bench.accuracy.data import Imu, PairTrial

from armtrack.core.quat import qconj, qmult
from armtrack.estimation.vqf_estimator import VqfEstimator, offline_orientation
from armtrack.kinematics.constraint_projection import project_hinge
from armtrack.kinematics.heading import OnlineHeadingCorrector, correct_heading_offline
from armtrack.kinematics.stream_lag import (
    causal_lag_schedule,
    estimate_forearm_lag,
    shifted_quats,
    shifted_rows,
)

#: Pair the streams at the lag the joint centre finds (armtrack's methods only; off for an A/B).
ALIGN_LAG = True


def _aligned(tr: PairTrial) -> PairTrial:
    """``tr`` with the forearm's stream read at the lag the whole recording's joint centre finds,
    where it applies (:func:`estimate_forearm_lag`), else ``tr``."""
    if not ALIGN_LAG:
        return tr
    cached = getattr(tr, "_aligned", None)
    if cached is not None:
        return cached
    lag = estimate_forearm_lag(tr.t, tr.upper.acc, tr.upper.gyr, tr.forearm.acc, tr.forearm.gyr)
    out = tr
    if lag.applied:
        fa = Imu(*(shifted_rows(tr.t, x, lag.lag_s) for x in (tr.forearm.acc, tr.forearm.gyr)))
        out = replace(tr, forearm=fa)
        tr.meta["offline_lag_ms"] = f"{lag.lag_s * 1e3:.1f}"
    object.__setattr__(tr, "_aligned", out)
    return out


def _online_inputs(tr: PairTrial) -> tuple[np.ndarray, ...]:
    """Causal VQF of both streams as stamped, and the forearm's quaternion, rate and specific force
    read at the lag in use per row (:func:`causal_lag_schedule`): ``(q_u, q_f, gyr_f, acc_f)``."""
    q_u, q_f = vqf_pair(tr)
    if not ALIGN_LAG:
        return q_u, q_f, tr.forearm.gyr, tr.forearm.acc
    sched = getattr(tr, "_lag_schedule", None)
    if sched is None:
        sched = causal_lag_schedule(tr.t, tr.upper.acc, tr.upper.gyr, tr.forearm.acc, tr.forearm.gyr)
        object.__setattr__(tr, "_lag_schedule", sched)
    if not sched.rows:
        return q_u, q_f, tr.forearm.gyr, tr.forearm.acc
    tr.meta["online_lags_ms"] = ", ".join(
        f"{lag * 1e3:.1f} from row {r}" for r, lag in zip(sched.rows, sched.lags_s, strict=True)
    )
    lag = sched.lag_at(len(tr.t))
    return (
        q_u,
        shifted_quats(tr.t, q_f, lag),
        shifted_rows(tr.t, tr.forearm.gyr, lag),
        shifted_rows(tr.t, tr.forearm.acc, lag),
    )


def vqf_pair(tr: PairTrial) -> tuple[np.ndarray, np.ndarray]:
    return (
        VqfEstimator(tr.dt).process(tr.upper.acc, tr.upper.gyr, None, tr.t),
        VqfEstimator(tr.dt).process(tr.forearm.acc, tr.forearm.gyr, None, tr.t),
    )


def vqf_1d_corr(tr: PairTrial) -> tuple[np.ndarray, np.ndarray]:
    import contextlib
    import io

    import qmt

    from armtrack.core.quat import qmult, quat_from_axis_angle

    q_u, q_f = vqf_pair(tr)
    with contextlib.redirect_stdout(io.StringIO()):  # qmt prints its Gauss-Newton steps
        j1, j2 = qmt.jointAxisEstHingeOlsson(tr.upper.acc, tr.forearm.acc, tr.upper.gyr, tr.forearm.gyr)
    j1, j2 = np.ravel(j1), np.ravel(j2)
    # Olsson's axes have an arbitrary relative sign: pick the one whose world directions agree in inclination
    zz = np.sum(qmt.rotate(q_u, j1)[:, 2] * qmt.rotate(q_f, j2)[:, 2])
    if zz < 0:
        j2 = -j2
    # qmt's 1D constraint takes one axis for both sensors: express the forearm in a virtual frame f'
    # whose axis is j1 (q_f_from_fv rotates j1 onto j2), correct, and rotate back.
    c = np.cross(j1, j2)
    ang = np.arctan2(np.linalg.norm(c), float(j1 @ j2))
    q_f_from_fv = quat_from_axis_angle(c if np.linalg.norm(c) > 1e-9 else np.array([1.0, 0, 0]), ang)
    q_fv = qmult(q_f, q_f_from_fv)
    t = np.arange(len(tr.t)) * tr.dt  # qmt takes a fixed period (it asserts a uniform t)
    with contextlib.redirect_stdout(io.StringIO()):
        q_fv_corr, *_ = qmt.headingCorrection(
            tr.upper.gyr,
            qmt.rotate(qmt.qinv(q_f_from_fv), tr.forearm.gyr),
            q_u,
            q_fv,
            t,
            j1,
            None,
            estSettings={"constraint": "1d_corr"},
        )
    return q_u, qmult(np.asarray(q_fv_corr), q_f_from_fv * np.array([1, -1, -1, -1]))


def report(tr: PairTrial) -> tuple[np.ndarray, np.ndarray]:
    """The report's method; its yaw comes from the sensor's onboard quaternion, which these IMUs do not
    have: a causal 6D VQF per sensor stands in for it (the Myo's onboard fusion is a 6D fusion too)."""
    from armtrack.estimation.report import ReportEstimator
    from armtrack.estimation.vqf_estimator import VqfEstimator

    out = []
    for s in (tr.upper, tr.forearm):
        onboard = VqfEstimator(tr.dt).process(s.acc, s.gyr, None, tr.t)
        out.append(ReportEstimator(tr.dt).process(s.acc, s.gyr, onboard, tr.t))
    return out[0], out[1]


def ring_available() -> bool:
    try:
        import ring  # noqa: F401
    except Exception:
        return False
    return True


def ring_pair(tr: PairTrial) -> tuple[np.ndarray, np.ndarray]:
    """RING on the two-body chain [-1, 0]; returns (inclination of body 0, body 0 * rel)."""
    import ring

    from armtrack.core.quat import qmult

    X = np.zeros((1, len(tr.t), 2, 9))
    X[0, :, 0, :3] = tr.upper.acc
    X[0, :, 0, 3:6] = tr.upper.gyr
    X[0, :, 1, :3] = tr.forearm.acc
    X[0, :, 1, 3:6] = tr.forearm.gyr
    net = ring.RING([-1, 0], tr.dt)
    yhat, _ = net.apply(X)
    yhat = np.asarray(yhat)[0]
    # RING: yhat[:, i] is "the orientation from body i to its parent lam[i]" (ring.RING's docstring),
    # i.e. q_parent_from_body in our convention: body 0 -> earth, body 1 -> body 0. (An earlier
    # reading took the conjugate; that scored ~50 deg on every pair. Checked: rigid s3-s4 3.3 deg.)
    q_u = yhat[:, 0]
    q_rel = yhat[:, 1]
    return q_u, qmult(q_u, q_rel)


def offline_pair(tr: PairTrial) -> tuple[np.ndarray, np.ndarray]:
    """Offline VQF 6D orientations of both sensors (armtrack's estimator path)."""
    return (
        offline_orientation(tr.upper.acc, tr.upper.gyr, tr.dt, tr.t),
        offline_orientation(tr.forearm.acc, tr.forearm.gyr, tr.dt, tr.t),
    )


def armtrack_offline(tr: PairTrial, dof: int = 1, project: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Offline VQF -> heading correction -> hinge projection (upper arm kept as is, forearm corrected)."""
    tr = _aligned(tr)
    q_u, q_f = offline_pair(tr)
    hc = correct_heading_offline(
        tr.t, q_u, q_f, tr.upper.gyr, tr.forearm.gyr, tr.upper.acc, tr.forearm.acc, dof=dof
    )
    if not project or dof != 1:
        return q_u, hc.q_world_from_forearm
    q_rel = qmult(qconj(q_u), hc.q_world_from_forearm)
    p = project_hinge(q_rel, hc.axes.j_upper, hc.axes.j_forearm)
    return q_u, qmult(q_u, p.q_rel)


def armtrack_online(tr: PairTrial, dof: int = 1, project: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Causal VQF -> online heading correction -> causal hinge projection with the current axes."""
    q_u, q_f, gyr_f, acc_f = _online_inputs(tr)
    corr = OnlineHeadingCorrector(tr.dt, dof=dof)
    if not project or dof != 1:
        return q_u, corr.process(q_u, q_f, tr.upper.gyr, gyr_f, tr.upper.acc, acc_f, t=tr.t)
    n = len(q_u)
    q_c = np.empty((n, 4))
    j_u = np.full((n, 3), np.nan)  # NaN = no axes yet: passed through unprojected
    j_f = np.full((n, 3), np.nan)
    steps = [None, *np.diff(tr.t).tolist()]  # the recording's own steps (gaps where samples were lost)
    for i in range(n):
        q_c[i] = corr.update(q_u[i], q_f[i], tr.upper.gyr[i], gyr_f[i], tr.upper.acc[i], acc_f[i], steps[i])
        if corr.initialized and corr.axes is not None:
            j_u[i], j_f[i] = corr.axes.j_upper, corr.axes.j_forearm
    p = project_hinge(qmult(qconj(q_u), q_c), j_u, j_f, online=True, dt_s=tr.dt)
    return q_u, qmult(q_u, p.q_rel)


def armtrack_online_known_axes(tr: PairTrial) -> tuple[np.ndarray, np.ndarray]:
    """Causal VQF -> online heading correction with axes known beforehand -> causal hinge projection."""
    ta = _aligned(tr)
    q_uo, q_fo = offline_pair(ta)
    axes = correct_heading_offline(
        ta.t, q_uo, q_fo, ta.upper.gyr, ta.forearm.gyr, ta.upper.acc, ta.forearm.acc, dof=1
    ).axes
    q_u, q_f, gyr_f, acc_f = _online_inputs(tr)
    corr = OnlineHeadingCorrector(tr.dt, dof=1, axes=axes)
    q_c = corr.process(q_u, q_f, tr.upper.gyr, gyr_f, tr.upper.acc, acc_f, t=tr.t)
    n = len(q_u)
    j_u = np.broadcast_to(axes.j_upper, (n, 3))
    j_f = np.broadcast_to(axes.j_forearm, (n, 3))
    p = project_hinge(qmult(qconj(q_u), q_c), j_u, j_f, online=True, dt_s=tr.dt)
    return q_u, qmult(q_u, p.q_rel)


def armtrack_process_default(tr: PairTrial) -> tuple[np.ndarray, np.ndarray]:
    """``armtrack process``'s default heading path: 2-DoF elbow, hinge where the data say hinge."""
    from armtrack.kinematics.joint_model import correct_heading_elbow_or_hinge

    tr = _aligned(tr)
    q_u, q_f = offline_pair(tr)
    r = correct_heading_elbow_or_hinge(
        tr.t, q_u, q_f, tr.upper.gyr, tr.forearm.gyr, tr.upper.acc, tr.forearm.acc
    )
    tr.meta["process_default_model"] = r.model
    return q_u, r.q_world_from_forearm


def armtrack_online_default(tr: PairTrial) -> tuple[np.ndarray, np.ndarray]:
    """``armtrack process --online``'s default heading path: causal VQF -> the online elbow-or-hinge
    choice (:class:`OnlineElbowOrHingeCorrector`: the 2-DoF elbow filter, or the hinge filter where the
    last minute of motion is a hinge), no projection."""
    from armtrack.kinematics.joint_model import OnlineElbowOrHingeCorrector

    q_u, q_f, gyr_f, acc_f = _online_inputs(tr)
    corr = OnlineElbowOrHingeCorrector(tr.dt)
    q_c = corr.process(q_u, q_f, tr.upper.gyr, gyr_f, tr.upper.acc, acc_f, t=tr.t)
    tr.meta["online_default_models"] = {k: round(v, 1) for k, v in corr.model_s.items()}
    return q_u, q_c


def armtrack_offline_heading(tr: PairTrial) -> tuple[np.ndarray, np.ndarray]:
    return armtrack_offline(tr, project=False)


def armtrack_online_heading(tr: PairTrial) -> tuple[np.ndarray, np.ndarray]:
    return armtrack_online(tr, project=False)


def madgwick_6d(acc: np.ndarray, gyr: np.ndarray, dt: float, beta: float = 0.1) -> np.ndarray:
    """Madgwick's 6D gradient-descent filter (Madgwick 2010, IMU variant), ``q_world_from_sensor`` (N, 4).

    Written here because qmt's compiled Madgwick fails to import with numpy 2 and ``ahrs`` is not
    installed; ``beta`` = 0.1 is the usual default.
    """
    q = np.array([1.0, 0.0, 0.0, 0.0])
    a0 = acc[0] / np.linalg.norm(acc[0])  # start from the first accelerometer tilt
    v = np.cross(a0, [0.0, 0.0, 1.0])
    ang = np.arccos(np.clip(a0[2], -1, 1))
    if np.linalg.norm(v) > 1e-9:
        q = np.concatenate([[np.cos(ang / 2)], np.sin(ang / 2) * v / np.linalg.norm(v)])
    out = np.empty((len(acc), 4))
    for i in range(len(acc)):
        w, x, y, z = q
        gx, gy, gz = gyr[i]
        qdot = 0.5 * np.array(
            [
                -x * gx - y * gy - z * gz,
                w * gx + y * gz - z * gy,
                w * gy - x * gz + z * gx,
                w * gz + x * gy - y * gx,
            ]
        )
        an = np.linalg.norm(acc[i])
        if an > 0:
            ax, ay, az = acc[i] / an
            f = np.array([2 * (x * z - w * y) - ax, 2 * (w * x + y * z) - ay, 2 * (0.5 - x * x - y * y) - az])
            J = np.array(
                [[-2 * y, 2 * z, -2 * w, 2 * x], [2 * x, 2 * w, 2 * z, 2 * y], [0, -4 * x, -4 * y, 0]]
            )
            grad = J.T @ f
            gn = np.linalg.norm(grad)
            if gn > 0:
                qdot = qdot - beta * grad / gn
        q = q + qdot * dt
        q = q / np.linalg.norm(q)
        out[i] = q
    return out
