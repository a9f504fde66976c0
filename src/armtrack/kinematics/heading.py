"""Magnetometer-free heading-drift correction of the forearm relative to the upper arm.

Each 6D orientation (``q_world_from_upper``, ``q_world_from_forearm``: scalar first, world z up) has
its own, drifting heading; the elbow's kinematics tie them together. We estimate the relative heading
offset ``delta(t)`` (rad) and return

    ``q_world_from_forearm_corr = heading_quat(delta) * q_world_from_forearm``

so that ``conj(q_world_from_upper) * q_world_from_forearm_corr`` is the drift-free relative orientation.
The constraints, noise model and parameters are in :mod:`armtrack.kinematics.heading_model`:

* ``dof=1`` hinge (Laidig, Müller, Seel 2017): the hinge axis ``j_upper``/``j_forearm`` seen from both
  sensors is one world direction.
* ``dof=1`` with accelerometers: also the joint centre's specific force (Seel, Schauer, Raisch 2012;
  :mod:`armtrack.kinematics.joint_centre`) is one world vector seen from both sensors; its horizontal
  parts add residual rows (scaled by ``AXIS_NOISE_RAD / JOINT_ACC_NOISE_M_S2``) that tell the heading
  even for a vertical hinge axis (:data:`USE_JOINT_ACCELERATION`).
* ``dof=2`` elbow (Laidig, Lehmann, Bégin, Seel, EMBC 2019): the flexion axis (upper frame) and the
  pronation axis (forearm frame) keep a constant angle in the world.

**Offline** (:func:`correct_heading_offline`, whole recording, non-causal): a global grid search
(Viterbi over 5 s windows x 4 deg bins, with the drift model as transition cost) gives a robust start
free of the 2-DoF ambiguity; then robust Gauss-Newton (Huber IRLS) over a piecewise-linear
``delta`` with knots every 0.1 s and a smoothness prior equal to the drift model (first and second
differences: random walk on the angle and on its rate), solved as a banded system; for the hinge the
axes are re-estimated from the corrected relative orientations and the loop repeats.

**Online** (:class:`OnlineHeadingCorrector`, causal): an extended Kalman filter on ``[delta, rate]``
with the same drift model and the same constraint, innovations Huber-gated. With given axes it may
start early, once a grid of costs over ``delta`` (accumulated with a 20 s memory) has a unique minimum.
At the motion times of :data:`ONLINE_AXIS_SCHEDULE_S` (every 0.5-1 s from 5 to 10 s of motion, then
12.5, 15, 20, 30, 40, 60 and 80 s) it *re-solves*: the offline correction above is run on everything
seen so far (past samples only, so still causal), giving axes estimated from all motion so far and
refined on the corrected relative orientation (unless axes were given), and a globally searched
heading; the filter restarts at the smoother's last value and recent drift rate. After the schedule
it re-solves every :data:`ONLINE_REPEAT_S` of motion on the last :data:`ONLINE_WINDOW_S` only, so the
axes follow a band that slid (a window that does not excite the axes changes nothing). Estimated axes are
*confirmed* once two successive fits agree within :data:`ONLINE_AXIS_CONSISTENCY_RAD` (an axis that
still moves when more motion is added is not determined by the data yet); before, the correction
runs *provisionally* on the newest excited fit, each re-solve replacing it: the two 6D filters'
relative heading starts wherever the sensors happen to point, so leaving it uncorrected is no better a
guess than an unconfirmed fit (DIODEM with its IMUs turned on their segments: 140-150 deg off
uncorrected, the first fits' headings within 13 deg). Once confirmed, during the schedule a fit that
does not agree with the one before it does not replace the axes in use (the heading is re-solved
with those): the gyroscope fit on a few seconds of soft-mounted motion has near-equal-cost minima far
from the joint's axes. Once started (confirmed or not), at any re-solve a fit whose corrected hinge
leaves the two world axes further apart (median, :func:`hinge_misfit_rad`) than
:data:`ONLINE_HINGE_MISFIT_RAD` is compared with the axes in use re-solved on the same data, and the
pair that leaves them closer is kept (a slid band's new axes fit the new data better, so they win;
and an unconfirmed first fit stays against later ones that misfit: DIODEM foam s3-s4 started 30 s
late, whose second and third fits, 25 deg from the first and agreeing with each other, left the
hinge's world axes 9.6-9.7 deg apart against the first's 1.8: 8.54 -> 6.45 deg).
A wrong early lock (poor first axes, an axis near vertical where the heading is unobservable) is so
replaced within one schedule step. The re-solves cost O(history) at those instants only (the
history is capped at the window once the schedule is done); every other sample is O(1). Before the
first excited fit the correction may start from the joint centre alone
(:meth:`OnlineHeadingCorrector._joint_centre_start`, accelerometers needed): the joint centre's specific
force seen from both sensors must agree in the world, which needs no axis, and where the motion
accelerates the elbow enough to make that heading unique it is used, provisionally, until the first
excited fit re-solves (DIODEM rigid s2-s3 with its IMUs turned on their segments: 140 deg off
uncorrected until 6.3 s, now right from 5.8 s; the simulator's reaching motions 2-4 s before the first
fit, within 0.2-3.5 deg). Where it does not, an *early* axis fit on 2-4.5 s of motion may start the
correction (:meth:`OnlineHeadingCorrector._early_start`), provisionally, if two successive early fits
agree, the heading they give lies more than 30 deg from the uncorrected one and the joint centre's
costs prefer it to the uncorrected one (DIODEM with its IMUs turned on their segments: rigid s3-s4
149 deg off until 6.3 s, now within 1 deg from 3.8 s; as recorded, whose 6D headings start within
15 deg, no early start). Otherwise the output is uncorrected until the first scheduled fit. A re-fit
whose hinge misfits (:data:`ONLINE_HINGE_MISFIT_RAD`) where the joint centre determines the heading gives way
to the joint centre alone (:data:`JOINT_CENTRE_CHECK`), re-run every :data:`JC_START_EVERY_S` of
motion with a drift rate over its window (:func:`_drifting_heading`), until a re-fit fits: a joint
that is no hinge and no elbow, a ball joint, has no axes to fit (DIODEM seg1-seg2 online 36.0 ->
1.68 deg rigid, 99.9 -> 10.3 foam; uncorrected 26.9 / 15.5). During rests the
constraint brings nothing new, so ``delta`` follows the drift model (its rate a rest's,
:func:`armtrack.kinematics.heading_model.rest_transition`).
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solveh_banded

from armtrack.core.arrays import check_series as _check
from armtrack.core.arrays import median_step
from armtrack.core.quat import heading_quat, matrix_from_quat, qmult, qrotate
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.axis import (
    MIN_INFORMATION_RAD_S,
    MOVING_RATE_RAD_S,
    ElbowAxes,
    HingeAxes,
    estimate_elbow_axes,
    estimate_hinge_axes,
    horizontal_sign_undecided,
    moving_mask,
)
from armtrack.kinematics.joint_centre import estimate_joint_centre, world_joint_forces
from armtrack.kinematics.online_stage import OnlineStage, check_sample

FloatArray = NDArray[np.float64]

KNOT_S = 0.1
WINDOW_S = 5.0
GRID_BINS = 90
GN_ITERATIONS = 8
OUTER_ROUNDS = 6
#: Add the joint-centre acceleration constraint to the 1-DoF heading estimate when accelerometers are given.
USE_JOINT_ACCELERATION = True
ONLINE_GRID_MEMORY_S = 20.0
#: chi-square gap between the best heading and any heading >30 deg away before the online filter starts.
ONLINE_INIT_GAP = 9.0
ONLINE_AXIS_SCHEDULE_S = (
    5.0,
    5.5,
    6.0,
    6.5,
    7.0,
    7.5,
    8.0,
    9.0,
    10.0,
    12.5,
    15.0,
    20.0,
    30.0,
    40.0,
    60.0,
    80.0,
)
#: After the schedule, seconds of motion between re-solves on the last :data:`ONLINE_WINDOW_S`, so the
#: axes follow a band that slides round the arm in a long session (one re-solve costs ~0.4 s on a
#: 60 s window at 50 Hz, in the live worker thread: about 1 % of the time, hence 30 s and not less).
ONLINE_REPEAT_S = 30.0
#: Seconds of the most recent samples a re-solve after the schedule sees (as the 2-DoF filter's window).
ONLINE_WINDOW_S = 60.0
#: Span (s) over which the re-solve's drift rate is measured (a few movements).
ONLINE_RATE_WINDOW_S = 5.0
#: Heading standard deviation (rad) given to the filter after a re-solve.
ONLINE_RESTART_STD_RAD = np.deg2rad(2.0)
#: Online axes are confirmed once two successive re-solves agree to within this angle (rad): twice
#: the 3 deg axis noise of the heading model. An axis fit that still moves by more when 50 % more
#: motion is added is not yet determined by the data, whatever its information figure says; until
#: then each re-solve takes the newest fit (a provisional correction) unless the newest misfits the
#: hinge (:data:`ONLINE_HINGE_MISFIT_RAD`), and the rules that prefer the axes in use to a re-fit
#: apply only to confirmed ones.
ONLINE_AXIS_CONSISTENCY_RAD = 2 * hm.AXIS_NOISE_RAD

#: At a re-solve whose hinge misfits (:data:`ONLINE_HINGE_MISFIT_RAD`), correct from the joint centre
#: alone where it determines the heading (:meth:`OnlineHeadingCorrector._joint_centre_instead`), until a
#: re-fit that fits the hinge.
JOINT_CENTRE_CHECK = True
#: Judge a re-fit's hinge misfit (:func:`hinge_misfit_rad`) on the moving samples of the history only.
MISFIT_MOVING_ONLY = True
#: Started from the joint centre (:data:`JC_START_EVERY_S`), an axis fit that no second fit has
#: confirmed yet and whose heading lies more than :data:`ONLINE_AXIS_CONSISTENCY_RAD` from the joint
#: centre's (still unique on the latest samples) does not replace it: the joint centre's heading is
#: kept, re-estimated, until a fit agrees with it or is confirmed. The joint centre needs no axes; an
#: unconfirmed fit is one the data have not yet determined (DIODEM rigid s2-s3: the first fit, at 5 s
#: of motion, 16.5 deg off the forearm's axis and its heading 14.6 deg from the joint centre's, which
#: was 1.3 deg from the truth's). Where the two agree the fit is taken, as before (rigid s4-s5: 1.7 deg
#: apart, the fit 0.5 deg from the truth's heading, the joint centre 2.2).
JC_UNTIL_CONFIRMED = True

#: Before the first excited axis fit, every this many seconds of motion the filter tries to start from
#: the joint centre alone (:meth:`OnlineHeadingCorrector._joint_centre_start`): the schedule's spacing.
JC_START_EVERY_S = 0.5
#: ... on at most this many seconds of the latest samples (the grid start's memory).
JC_START_WINDOW_S = ONLINE_GRID_MEMORY_S
#: After a misfitting hinge re-fit gave way to the joint centre (:data:`JOINT_CENTRE_CHECK`), its heading
#: is fitted with a drift rate over its window once the window's samples span this many seconds (half
#: the window), else as one constant (:func:`_drifting_heading`): the joint centre is then the heading's
#: only source for as long as no hinge fits, and a constant lags the newest sample by half the window's
#: drift (DIODEM seg1-seg2: 4.96 deg with a constant, 1.68 with the rate). The start before a first
#: axis fit keeps the constant: fitted there too, the rate cost rigid s4-s5 0.98 -> 1.02 deg, OpenAXES
#: circle-100 1.11 -> 1.16 and, played backwards (its hinge never starts), 1.20 -> 1.34.
JC_RATE_MIN_SPAN_S = 0.5 * JC_START_WINDOW_S

#: Seconds of motion at which, before the schedule's first fit (:data:`ONLINE_AXIS_SCHEDULE_S`) and
#: while the filter has not started, the hinge filter tries to start *early* from an axis fit on the
#: motion so far (:meth:`OnlineHeadingCorrector._early_start`), provisionally: the schedule's spacing
#: from 2 s. The 6D filters' relative heading starts wherever the sensors happen to point (DIODEM with
#: its IMUs turned on their segments: 140-150 deg off), and where the joint centre does not single out
#: a heading the first scheduled fit came only at 5 s of motion (6.3 s on rigid s3-s4 turned: its
#: fit at 2.5 s is 1 deg from the truth's heading).
EARLY_START_S = (2.0, 2.5, 3.0, 3.5, 4.0, 4.5)
#: An early fit is taken only where its heading lies this far (rad) from the 6D filters' own: the grid
#: start's "far" (30 deg), twice what a fit on a few seconds of motion errs (10-15 deg on DIODEM).
#: Nearer, the uncorrected heading is as good a guess as an undetermined fit (DIODEM as recorded,
#: whose 6D headings start within 15 deg: no early start, every figure as before).
EARLY_MIN_HEADING_RAD = np.deg2rad(30.0)

#: Once started (1 DoF), a re-fit whose median angle between the corrected world directions of its two
#: axes exceeds this (rad) is compared with the axes in use on the same data (the closer pair is kept):
#: ``HUBER_K`` x the heading model's 3 deg axis noise, i.e. more than half the samples would be
#: outliers of the hinge model. Measured on DIODEM pairs started 30 s late: fits 23-27 deg off the
#: joint's axes leave 8-10 deg; fits within 10 deg leave 0.2-4 deg on every recording. Below it no
#: second solve is paid. Not a gate on the first start: a joint that is no hinge (an elbow with
#: pronation on ``--joint hinge``) misfits with any axes, and a correction from them beats none;
#: but where the joint centre determines the heading it is taken instead (:data:`JOINT_CENTRE_CHECK`).
ONLINE_HINGE_MISFIT_RAD = hm.HUBER_K * hm.AXIS_NOISE_RAD

Axes = HingeAxes | ElbowAxes


@dataclass
class HeadingCorrection:
    """Result of :func:`correct_heading_offline`.

    ``q_world_from_forearm`` (N, 4) is the corrected forearm orientation, ``delta_rad`` (N,) the heading
    applied to it in the world frame, ``axes`` the axes used (refined), ``dof`` 1 or 2,
    ``carrying_cos`` the constant cosine of the 2-DoF axes' angle (0 for ``dof=1``), ``weight`` (N,)
    the final robust weight of each sample's constraint (0 = rejected, 1 = fully trusted).
    """

    q_world_from_forearm: FloatArray
    delta_rad: FloatArray
    axes: Axes
    dof: int
    carrying_cos: float
    weight: FloatArray


def _axes_vectors(axes: Axes) -> tuple[FloatArray, FloatArray]:
    if isinstance(axes, HingeAxes):
        return np.asarray(axes.j_upper, float), np.asarray(axes.j_forearm, float)
    return np.asarray(axes.flexion_upper, float), np.asarray(axes.pronation_forearm, float)


def _residuals(dof: int, a_u: FloatArray, a_f: FloatArray, delta: FloatArray, c_axes: float):
    if dof == 1:
        return hm.residual_1dof(a_u, a_f, delta)
    return hm.residual_2dof(a_u, a_f, delta, c_axes)


def _estimate_axes(dof, gyr_u, gyr_f, q_u, q_f, acc_u, acc_f, dt):
    if dof == 1:
        return estimate_hinge_axes(gyr_u, gyr_f, q_u, q_f, acc_u, acc_f, dt_s=dt)
    return estimate_elbow_axes(gyr_u, gyr_f, q_u, q_f, acc_u, acc_f, dt_s=dt)


def hinge_misfit_rad(
    q_world_from_upper: FloatArray, hc: HeadingCorrection, moving: NDArray[np.bool_] | None = None
) -> float:
    """Median angle (rad) between ``q_u j_u`` and the corrected ``q_f j_f`` (0 for ``dof=2``), over
    the ``moving`` samples where given (at least 10), else all.

    For a hinge both are one physical axis; what is left after the heading correction is the axes'
    and the inclinations' error (a few degrees). Much more says the axes are not the joint's. Only
    motion tests that: the axes refined on a history with a long rest fit the rest's one relative
    orientation whatever the joint (DIODEM's ball joint with a 30 s rest: a re-fit 166 deg off passed
    with the median over every sample).
    """
    if hc.dof != 1:
        return 0.0
    j_u, j_f = _axes_vectors(hc.axes)
    a_u = qrotate(q_world_from_upper, j_u)
    a_f = qrotate(hc.q_world_from_forearm, j_f)
    ang = np.arccos(np.clip(np.sum(a_u * a_f, axis=1), -1.0, 1.0))
    if moving is not None and int(np.count_nonzero(moving)) >= 10:
        ang = ang[moving]
    return float(np.median(ang))


def _cross_dot(b_u: FloatArray, b_f: FloatArray) -> tuple[float, float]:
    """``(sum of z of b_f x b_u, sum of b_f . b_u)`` over the horizontal parts of ``(N, 3)`` world
    vectors: ``arctan2`` of them is the heading turning ``b_f`` onto ``b_u`` in least squares."""
    cross = float(np.sum(b_f[:, 0] * b_u[:, 1] - b_f[:, 1] * b_u[:, 0]))
    dot = float(np.sum(b_f[:, 0] * b_u[:, 0] + b_f[:, 1] * b_u[:, 1]))
    return cross, dot


def _drifting_heading(tau_s: FloatArray, b_u: FloatArray, b_f: FloatArray, delta0: float) -> float:
    """The heading (rad) at ``tau_s = 0`` of a line ``delta0 + d + rate * tau_s`` fitted to the
    horizontal parts of ``(N, 3)`` world vectors ``b_u`` and ``b_f`` (``b_f`` turned by the heading
    should be ``b_u``), ``tau_s`` (N,) seconds before the newest sample (<= 0).

    The 6D headings drift over a window of seconds (0.1-1 deg/s), so one constant heading over it
    lags the newest sample by half the window's drift. Each sample's angle from ``b_f`` to ``b_u``
    (about ``delta0``, wrapped) is weighted by the product of the two horizontal lengths (the
    least-squares weight of a small rotation between them), Huber-reweighted at
    :data:`armtrack.kinematics.heading_model.HUBER_K` x the residuals' robust spread (the median
    absolute deviation of the weighted residuals). Returns ``delta0`` where the window spans under
    :data:`JC_RATE_MIN_SPAN_S`.
    """
    if len(tau_s) < 10 or float(np.ptp(tau_s)) < JC_RATE_MIN_SPAN_S:
        return delta0
    bu, bf = b_u[:, :2], b_f[:, :2]
    cross = bf[:, 0] * bu[:, 1] - bf[:, 1] * bu[:, 0]
    dot = np.sum(bf * bu, axis=1)
    phi = hm.wrap(np.arctan2(cross, dot) - delta0)
    w = np.linalg.norm(bu, axis=1) * np.linalg.norm(bf, axis=1)
    A = np.stack([np.ones_like(tau_s), tau_s], axis=1)
    wt = w.copy()
    for _ in range(5):
        x = np.linalg.solve((A * wt[:, None]).T @ A, (A * wt[:, None]).T @ phi)
        z = np.abs(phi - A @ x) * np.sqrt(w)  # residuals in units of their own spread
        s = 1.4826 * float(np.median(z))  # robust to the outliers the Huber weights are for
        wt = w * np.minimum(1.0, hm.HUBER_K * s / np.maximum(z, 1e-12))
    return float(delta0 + x[0])


def _axes_angle(a: Axes, b: Axes) -> float:
    """Largest angle (rad) between corresponding axes of two fits, sign-blind (a hinge axis has no sign)."""
    (au, af), (bu, bf) = _axes_vectors(a), _axes_vectors(b)
    return max(hm.axis_angle_signless(au, bu), hm.axis_angle_signless(af, bf))


# ----------------------------------------------------------------------------------------------- offline


def _joint_acc_rows(dof, t, q_u, q_f, gyr_u, gyr_f, acc_u, acc_f, dt, j_u, j_f, causal: bool = False):
    """World joint-centre specific forces of both sensors, scaled by ``AXIS_NOISE / ACC_NOISE`` (or None).

    Used only for ``dof=1`` with accelerometers given and :data:`USE_JOINT_ACCELERATION`.
    """
    if dof != 1 or acc_u is None or acc_f is None or not USE_JOINT_ACCELERATION:
        return None, None
    n = len(t)
    acc_u = _check("acc_upper", acc_u, n, 3)
    acc_f = _check("acc_forearm", acc_f, n, 3)
    jc = estimate_joint_centre(acc_u, gyr_u, acc_f, gyr_f, dt, j_u, j_f, t_s=t)
    scale = hm.AXIS_NOISE_RAD / hm.JOINT_ACC_NOISE_M_S2
    b_u, b_f = world_joint_forces(q_u, q_f, acc_u, gyr_u, acc_f, gyr_f, jc, dt, causal=causal, t_s=t)
    return b_u * scale, b_f * scale


def _viterbi_init(dof, a_u, a_f, c_axes, n_win, win_idx, var_meas, win_s) -> FloatArray:
    """Global grid search for a start: best smooth path of ``delta`` over windows (rad, per window)."""
    grid = np.linspace(-np.pi, np.pi, GRID_BINS, endpoint=False)
    cost = np.zeros((n_win, GRID_BINS))
    cap = hm.HUBER_K**2 * 4
    for g, d in enumerate(grid):
        r, _ = _residuals(dof, a_u, a_f, np.full(len(a_u), d), c_axes)
        c = np.minimum(np.sum(r * r, axis=1) / var_meas, cap)
        cost[:, g] = np.bincount(win_idx, weights=c, minlength=n_win)
    sig = math.sqrt(
        hm.ANGLE_RW_RAD_SQRT_S**2 * win_s + (hm.INITIAL_RATE_STD_RAD_S * win_s) ** 2 + np.deg2rad(4.0) ** 2
    )
    diff = hm.wrap(grid[:, None] - grid[None, :])
    trans = 0.5 * (diff / sig) ** 2
    acc = cost[0].copy()
    back = np.zeros((n_win, GRID_BINS), dtype=int)
    for k in range(1, n_win):
        tot = acc[None, :] + trans  # [to, from]
        back[k] = np.argmin(tot, axis=1)
        acc = tot[np.arange(GRID_BINS), back[k]] + cost[k]
    path = np.empty(n_win, dtype=int)
    path[-1] = int(np.argmin(acc))
    for k in range(n_win - 1, 0, -1):
        path[k - 1] = back[k, path[k]]
    return np.unwrap(grid[path])


def _gauss_newton(dof, a_u, a_f, c_axes, t, delta_knots, knot_s, var_meas, iterations, P):
    """Robust Gauss-Newton on the knot values; returns (knots, per-sample delta, weights).

    ``P`` the smoothness prior of the knots (:func:`heading_model.smoothness_prior`).
    """
    K = len(delta_knots)
    u = (t - t[0]) / knot_s
    k0 = np.minimum(np.floor(u).astype(int), K - 2)
    al = u - k0
    sigma = math.sqrt(var_meas)
    x = delta_knots.copy()
    wts = np.ones(len(t))
    for _ in range(iterations):
        delta = (1 - al) * x[k0] + al * x[k0 + 1]
        r, d = _residuals(dof, a_u, a_f, delta, c_axes)
        wts = hm.huber_weights(r, sigma)
        h = wts * np.sum(d * d, axis=1) / var_meas
        gr = wts * np.sum(d * r, axis=1) / var_meas
        A = P.copy()
        A[2] += np.bincount(k0, h * (1 - al) ** 2, K) + np.bincount(k0 + 1, h * al**2, K)
        A[1, 1:] += np.bincount(k0, h * al * (1 - al), K)[:-1]
        g = np.bincount(k0, gr * (1 - al), K) + np.bincount(k0 + 1, gr * al, K) + hm.banded_sym_times(P, x)
        A[2] += 1e-9 * max(float(np.max(A[2])), 1.0)  # no data at all (vertical axis): keep the start
        step = solveh_banded(A, -g, lower=False)
        x = x + step
        if np.max(np.abs(step)) < 1e-6:
            break
    delta = (1 - al) * x[k0] + al * x[k0 + 1]
    return x, delta, wts


def _refine_hinge_axes(q_u, q_f, delta, j_u, j_f, wts):
    """Re-estimate the hinge axes from the corrected relative orientation: ``R_uf(t) j_f = j_u``."""
    q_uf = qmult(np.asarray(q_u) * np.array([1, -1, -1, -1]), qmult(heading_quat(delta), q_f))
    M = matrix_from_quat(q_uf)
    w = wts / np.sum(wts)
    for _ in range(10):
        j_u = np.einsum("n,nij,j->i", w, M, j_f)
        j_u /= np.linalg.norm(j_u)
        j_f = np.einsum("n,nji,j->i", w, M, j_u)
        j_f /= np.linalg.norm(j_f)
    return j_u, j_f


def correct_heading_offline(
    t: ArrayLike,
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    gyr_upper: ArrayLike,
    gyr_forearm: ArrayLike,
    acc_upper: ArrayLike | None = None,
    acc_forearm: ArrayLike | None = None,
    axes: Axes | None = None,
    dof: int = 2,
    refine_axes: bool = True,
) -> HeadingCorrection:
    """Correct the forearm's heading over a whole recording (non-causal; see module docstring).

    ``t`` (N,) s; ``q_*`` (N, 4) 6D orientations; ``gyr_*`` (N, 3) rad/s; ``acc_*`` (N, 3) m/s^2
    (optional, passed to the axis estimation). ``axes``: :class:`HingeAxes` for ``dof=1``,
    :class:`ElbowAxes` for ``dof=2`` (estimated from the motion when None). ``refine_axes`` re-fits the
    hinge axes to the corrected orientations (``dof=1``).
    """
    if dof not in (1, 2):
        raise ValueError(f"dof must be 1 (hinge) or 2 (flexion + pronation), got {dof}")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise ValueError(f"t must be 1-D with at least 2 samples, got shape {t.shape}")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"t must increase strictly (sample {int(np.argmax(np.diff(t) <= 0)) + 1})")
    n = len(t)
    q_u = _check("q_world_from_upper", q_world_from_upper, n, 4)
    q_f = _check("q_world_from_forearm", q_world_from_forearm, n, 4)
    gyr_u = _check("gyr_upper", gyr_upper, n, 3)
    gyr_f = _check("gyr_forearm", gyr_forearm, n, 3)
    dt = median_step(t)
    if axes is None:
        axes = _estimate_axes(dof, gyr_u, gyr_f, q_u, q_f, acc_upper, acc_forearm, dt)
    if dof == 1 and not isinstance(axes, HingeAxes):
        raise ValueError("dof=1 needs HingeAxes")
    if dof == 2 and not isinstance(axes, ElbowAxes):
        raise ValueError("dof=2 needs ElbowAxes")
    j_u, j_f = _axes_vectors(axes)
    c_axes = float(getattr(axes, "carrying_cos", 0.0))
    var_meas = hm.measurement_variance(dt)

    win_s = WINDOW_S
    n_win = int((t[-1] - t[0]) // win_s) + 1
    win_idx = np.minimum(((t - t[0]) // win_s).astype(int), n_win - 1)
    knot_s = KNOT_S
    K = math.ceil((t[-1] - t[0]) / knot_s) + 2
    t_knots = t[0] + knot_s * np.arange(K)
    prior = hm.smoothness_prior(t, knot_s, K, hm.rest_mask(t, gyr_u, gyr_f))

    # joint-centre accelerations (world, scaled to the axis-noise units): extra rows of the 1-DoF residual
    b_u, b_f = _joint_acc_rows(dof, t, q_u, q_f, gyr_u, gyr_f, acc_upper, acc_forearm, dt, j_u, j_f)
    t_all = t if b_u is None else np.concatenate([t, t])
    win_all = win_idx if b_u is None else np.concatenate([win_idx, win_idx])

    def stacked(j_u: FloatArray, j_f: FloatArray) -> tuple[FloatArray, FloatArray]:
        a_u, a_f = qrotate(q_u, j_u), qrotate(q_f, j_f)
        if b_u is None:
            return a_u, a_f
        return np.vstack([a_u, b_u]), np.vstack([a_f, b_f])

    a_u, a_f = stacked(j_u, j_f)
    d_win = _viterbi_init(dof, a_u, a_f, c_axes, n_win, win_all, var_meas, win_s)
    t_win = t[0] + win_s * (np.arange(n_win) + 0.5)
    x = np.interp(t_knots, t_win, d_win)
    delta = np.interp(t, t_knots, x)
    wts = np.ones(n)
    for rnd in range(OUTER_ROUNDS):
        a_u, a_f = stacked(j_u, j_f)
        x, delta, wts = _gauss_newton(dof, a_u, a_f, c_axes, t_all, x, knot_s, var_meas, GN_ITERATIONS, prior)
        delta, wts = delta[:n], wts[:n]
        a_u, a_f = a_u[:n], a_f[:n]
        if rnd == OUTER_ROUNDS - 1:
            break
        if dof == 1 and refine_axes:
            j_u, j_f = _refine_hinge_axes(q_u, q_f, delta, j_u, j_f, wts)
        elif dof == 2:
            v = np.sum(a_u * hm.rotate_heading(a_f, delta), axis=1)
            c_axes = float(np.clip(np.sum(wts * v) / np.sum(wts), -0.9, 0.9))
    if isinstance(axes, HingeAxes):
        axes = HingeAxes(
            j_upper=j_u,
            j_forearm=j_f,
            quality=axes.quality,
            excited=axes.excited,
            message=axes.message,
            residual_rms_rad_s=axes.residual_rms_rad_s,
            information_rad_s=axes.information_rad_s,
        )
    else:
        axes = ElbowAxes(j_u, j_f, axes.quality, axes.excited, axes.message, c_axes)
    q_corr = qmult(heading_quat(delta), q_f)
    return HeadingCorrection(q_corr, delta, axes, dof, c_axes if dof == 2 else 0.0, wts)


# ------------------------------------------------------------------------------------------------ online


class OnlineHeadingCorrector(OnlineStage):
    """Causal heading correction, a streaming stage (see module docstring).

    ``update(q_u, q_f, gyr_u, gyr_f, acc_u, acc_f)`` takes one sample of both sensors
    (``q_world_from_*`` (4,), rad/s, m/s^2) and returns the corrected ``q_world_from_forearm`` (4,);
    :meth:`process` does the same for ``(N, ·)`` arrays and returns ``(N, 4)``; :attr:`delta_rad` is
    the current heading offset (rad), :attr:`initialized` whether the filter has started,
    :attr:`axes_confirmed` whether two successive axis fits have agreed (before, the correction is
    provisional).
    """

    def __init__(self, dt_s: float, dof: int = 2, axes: Axes | None = None) -> None:
        if dof not in (1, 2):
            raise ValueError(f"dof must be 1 or 2, got {dof}")
        if not dt_s > 0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        self.dt_s = float(dt_s)
        self.dof = dof
        self._given_axes = axes
        self._grid = np.linspace(-np.pi, np.pi, GRID_BINS, endpoint=False)
        self._cg = np.cos(self._grid)
        self._sg = np.sin(self._grid)
        self._far = np.abs(hm.wrap(self._grid[:, None] - self._grid[None, :])) > np.deg2rad(30.0)
        self.reset()

    @property
    def started_at_s(self) -> float | None:
        """Time (s since the first sample) at which the correction started; None while it has not."""
        return self._clock.started_at_s

    def reset(self) -> None:
        """Forget all state (axes given to the constructor are kept)."""
        self.axes: Axes | None = self._given_axes
        self.carrying_cos = float(getattr(self.axes, "carrying_cos", 0.0)) if self.axes is not None else 0.0
        self.initialized = False
        self._clock = hm.StartClock()
        self.delta_rad = 0.0
        self._rate = 0.0
        self._P = (0.0, 0.0, 0.0)  # covariance of [delta, rate]: (var, cov, var)
        self._cost = np.zeros(GRID_BINS)
        self._hist: (
            list[tuple[float, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]] | deque
        ) = []
        self._t = 0.0
        self._moving = 0
        self._early = 0  # the next of EARLY_START_S
        self._early_prev: Axes | None = None  # the latest early fit (the agreement test)
        #: the axes an early start took (:meth:`_early_start`): in use while ``self.axes`` is them
        self._early_axes: Axes | None = None
        #: ``(s of motion, deg)`` where the correction started early from an axis fit (always its
        #: first start: :meth:`_early_start` runs only before any), else None
        self.early_start: tuple[float, float] | None = None
        self._next_axis = 0
        self._due_s = ONLINE_AXIS_SCHEDULE_S[0]  # seconds of motion at which the next re-solve is due
        self._prev_fit: Axes | None = None
        #: whether two successive axis fits have agreed (always, with given axes); before, the
        #: correction runs on the newest fit (provisional)
        self.axes_confirmed = self._given_axes is not None
        #: whether the correction started from the joint centre's acceleration, before any axis fit
        self.started_from_joint_centre = False
        self._jc_due_s = JC_START_EVERY_S
        #: re-solves whose misfitting hinge gave way to the joint centre (:meth:`_joint_centre_instead`):
        #: ``(s since the first sample, deg between the hinge's heading and the joint centre's)``
        self.hinge_rejections: list[tuple[float, float]] = []
        #: seconds of output with the joint centre's heading alone after such a rejection
        self.joint_centre_s = 0.0
        self._rest = hm.RestTracker()
        self._axes_watch = hm.AxesMoveWatch()

    @property
    def axes_moves(self) -> list[tuple[float, float]]:
        """Re-fits that moved the axes (a band moved on the limb): ``(s since the first sample, deg)``."""
        return self._axes_watch.moves

    @property
    def provisional(self) -> bool:
        """Whether the output is corrected with axes no second fit has confirmed yet (or, from the
        joint centre, with none yet: :attr:`from_joint_centre`)."""
        return self.initialized and not self.axes_confirmed

    @property
    def from_early_fit(self) -> bool:
        """Whether the axes in use are an early fit's (:meth:`_early_start`), not yet replaced by a
        scheduled fit or the joint centre."""
        return self.initialized and self.axes is not None and self.axes is self._early_axes

    @property
    def from_joint_centre(self) -> bool:
        """Whether the heading in use is the joint centre's alone (no axis fit excited yet)."""
        return self.initialized and self.started_from_joint_centre and self.axes is None

    @property
    def hinge_rejected(self) -> bool:
        """Whether the heading in use is the joint centre's alone because the hinge's re-fits misfit
        (:meth:`_joint_centre_instead`: the motion fits no hinge)."""
        return self.from_joint_centre and bool(self.hinge_rejections)

    # -- causal re-solve over the history: axes (if not given), global heading start, refined axes
    def _collect(self, q_u, q_f, gyr_u, gyr_f, acc_u, acc_f, dt: float) -> None:
        self._t += dt
        gu, gf = np.array(gyr_u, float), np.array(gyr_f, float)
        acc = np.full(6, np.nan) if acc_u is None or acc_f is None else np.concatenate([acc_u, acc_f])
        self._hist.append((self._t, np.array(q_u, float), np.array(q_f, float), gu, gf, acc))
        if max(np.linalg.norm(gu), np.linalg.norm(gf)) > MOVING_RATE_RAD_S:
            self._moving += 1
        if (
            USE_JOINT_ACCELERATION
            and self._given_axes is None
            and (self.axes is None or self.from_early_fit)
            and self._due_s > self._moving * self.dt_s >= self._jc_due_s  # no re-solve due now
            and np.isfinite(acc).all()
        ):
            self._jc_due_s += JC_START_EVERY_S
            self._joint_centre_start()
        if (
            self.dof == 1
            and self._given_axes is None
            and not self.initialized
            and self._early < len(EARLY_START_S)
            and self._moving * self.dt_s >= EARLY_START_S[self._early]
        ):
            self._early = bisect.bisect_right(EARLY_START_S, self._moving * self.dt_s)
            self._early_start()
        if self._moving * self.dt_s >= self._due_s:
            self._next_axis += 1
            self._due_s = hm.refit_due_s(ONLINE_AXIS_SCHEDULE_S, ONLINE_REPEAT_S, self._next_axis)
            self._resolve()
            if self._next_axis == len(ONLINE_AXIS_SCHEDULE_S):
                # schedule done: from now on the re-solves see the last ONLINE_WINDOW_S only
                self._hist = deque(self._hist, maxlen=max(10, round(ONLINE_WINDOW_S / self.dt_s)))

    def _history_arrays(self, last: int | None = None) -> tuple[FloatArray, ...]:
        """The history (the last ``last`` samples, or all) as arrays: ``t`` (N,), ``q_u``, ``q_f``
        (N, 4), ``g_u``, ``g_f`` (N, 3), ``acc`` (N, 6; NaN where a sample had none)."""
        hist = list(self._hist)
        if last is not None:
            hist = hist[-max(10, last) :]
        return tuple(np.array([h[k] for h in hist]) for k in range(6))

    def _joint_centre_grid(self, drift: bool = False) -> tuple[FloatArray, int, float] | None:
        """The joint centre's heading costs on the last :data:`JC_START_WINDOW_S` of samples.

        The joint centre is one point of both segments, so its specific force seen from either sensor
        (``a + Gamma(r)``, positions from the heading-free fit :func:`estimate_joint_centre`) must agree
        in the world once the forearm's heading is right; only the horizontal part depends on it, and
        no axis is needed (any joint with a fixed centre: hinge, elbow or ball). Returns ``(cost, best,
        delta)``: Huber-capped costs over the heading grid at
        :data:`armtrack.kinematics.heading_model.JOINT_ACC_NOISE_M_S2`, its variance inflated for
        :data:`armtrack.kinematics.heading_model.CORRELATION_TIME_S` as the constraint's, the best
        bin, and the heading (rad): the least-squares one where it lies within 2 bins of the best
        (the grid's Huber cap can move the minimum off it where a few samples are outliers), else
        the best bin's; with ``drift``, at the newest sample of a line with the heading's drift rate
        (:func:`_drifting_heading`). None without accelerometers or motion.
        """
        t, q_u, q_f, g_u, g_f, acc = self._history_arrays(round(JC_START_WINDOW_S / self.dt_s))
        if not np.isfinite(acc).all():
            return None
        moving = moving_mask(g_u, g_f)
        if moving.sum() < 10:
            return None
        jc = estimate_joint_centre(acc[:, :3], g_u, acc[:, 3:], g_f, self.dt_s, t_s=t)
        if not np.isfinite(jc.residual_rms_m_s2):
            return None
        b_u, b_f = world_joint_forces(
            q_u, q_f, acc[:, :3], g_u, acc[:, 3:], g_f, jc, self.dt_s, causal=True, t_s=t
        )
        b_u, b_f = b_u[moving], b_f[moving]
        var = hm.JOINT_ACC_NOISE_M_S2**2 * max(hm.CORRELATION_TIME_S / self.dt_s, 1.0)
        ex = b_u[:, 0:1] - (self._cg * b_f[:, 0:1] - self._sg * b_f[:, 1:2])
        ey = b_u[:, 1:2] - (self._sg * b_f[:, 0:1] + self._cg * b_f[:, 1:2])
        cost = np.minimum((ex * ex + ey * ey) / var, hm.HUBER_K**2 * 4).sum(axis=0)
        best = int(np.argmin(cost))
        ls = float(np.arctan2(*_cross_dot(b_u, b_f)))
        near = abs(float(hm.wrap(self._grid[best] - ls))) < 2 * (2 * np.pi / GRID_BINS)
        delta = ls if near else float(self._grid[best])
        if drift:
            delta = _drifting_heading(t[moving] - t[-1], b_u, b_f, delta)
        return cost, best, delta

    def _unique(self, cost: FloatArray, best: int) -> bool:
        """The grid start's rule: ``best`` beats every heading over 30 deg away by :data:`ONLINE_INIT_GAP`."""
        return float(np.min(cost[self._far[best]]) - cost[best]) > ONLINE_INIT_GAP

    def _bin(self, delta_rad: float) -> int:
        """The heading grid's bin nearest ``delta_rad``."""
        return int(np.argmin(np.abs(hm.wrap(self._grid - delta_rad))))

    def _early_start(self) -> None:
        """Before the schedule's first fit and any start (:data:`EARLY_START_S`): start provisionally
        from an axis fit on the motion so far, where that fit says the 6D filters' relative heading is
        far off and the joint centre agrees. The fit is taken when

        1. its information reaches :data:`~armtrack.kinematics.axis.MIN_INFORMATION_RAD_S` (the
           upper arm turned about two directions besides the axis), the excitation test but for the
           5 s of motion;
        2. it agrees with the early fit before it within :data:`ONLINE_AXIS_CONSISTENCY_RAD` (the
           confirmation rule: axes that move when more motion is added are not determined; DIODEM
           foam s4-s5's fit at 3.5 s, 94 deg from its heading, jumped so);
        3. its heading, solved on the motion so far, lies more than :data:`EARLY_MIN_HEADING_RAD` from
           the uncorrected one;
        4. the joint centre's heading costs (:meth:`_joint_centre_grid`), which do not single out a
           heading yet, prefer the fit's to the uncorrected one by :data:`ONLINE_INIT_GAP`, the grid
           start's gap (DIODEM foam s3-s4: a fit 57 deg from the truth's heading, which the joint
           centre put 8.9 behind the uncorrected one, the truth's).

        Accelerometers are needed (test 4). A start from the joint centre still replaces it
        (:meth:`_joint_centre_start`: its heading is determined), and so does the first scheduled fit.
        """
        t, q_u, q_f, g_u, g_f, acc = self._history_arrays()
        if len(t) < 10 or not np.isfinite(acc).all():
            return
        a_u, a_f = acc[:, :3], acc[:, 3:]
        axes = _estimate_axes(1, g_u, g_f, q_u, q_f, a_u, a_f, self.dt_s)
        if not axes.information_rad_s >= MIN_INFORMATION_RAD_S:
            return
        prev, self._early_prev = self._early_prev, axes
        if prev is None or _axes_angle(prev, axes) > ONLINE_AXIS_CONSISTENCY_RAD:
            return
        hc = correct_heading_offline(t, q_u, q_f, g_u, g_f, a_u, a_f, axes=axes, dof=1, refine_axes=True)
        delta = float(hm.wrap(hc.delta_rad[-1]))
        if abs(delta) <= EARLY_MIN_HEADING_RAD:
            return
        grid = self._joint_centre_grid()
        if grid is None:
            return
        cost = grid[0]
        if not cost[self._bin(0.0)] - cost[self._bin(delta)] > ONLINE_INIT_GAP:
            return
        self.axes = self._early_axes = hc.axes
        self.early_start = (self._moving * self.dt_s, float(np.rad2deg(delta)))
        self._start_at(delta)

    def _joint_centre_start(self) -> None:
        """Before any axis fit (or after a re-fit whose hinge misfit, :meth:`_joint_centre_instead`):
        the heading from the joint centre alone (:meth:`_joint_centre_heading`), if the motion
        determines it; provisionally, until an excited axis fit re-solves. Re-run every
        :data:`JC_START_EVERY_S` of motion until that fit.
        """
        delta = self._joint_centre_heading(drift=bool(self.hinge_rejections))
        if delta is not None:
            if self.from_early_fit:
                self.axes = None
            self._start_from_joint_centre(delta)

    def _joint_centre_heading(self, drift: bool) -> float | None:
        """The joint centre's heading (rad, :meth:`_joint_centre_grid`) where its grid minimum is
        unique (:meth:`_unique`), else None."""
        grid = self._joint_centre_grid(drift)
        if grid is None or not self._unique(grid[0], grid[1]):
            return None
        return grid[2]

    def _joint_centre_instead(self) -> float | None:
        """The joint centre's heading (rad) where it determines the heading, else None, with the drift
        rate (:meth:`_joint_centre_heading`).

        Asked only of a re-fit whose hinge misfits (:data:`ONLINE_HINGE_MISFIT_RAD`: more than half
        the samples would be outliers of the hinge model), whose axes are then not the joint's: the
        joint centre needs none and holds for any joint with a fixed centre. A joint that is no hinge
        and no elbow (a ball joint: DIODEM's seg1-seg2, whose hinge re-fits leave their world axes
        17-26 deg apart and put the heading 80-150 deg off in the first 10-20 s, the joint centre's
        2.5-11) is so corrected from the joint centre alone.
        """
        return self._joint_centre_heading(drift=True)

    def _start_from_joint_centre(self, delta_rad: float) -> None:
        """(Re)start at the joint centre's heading ``delta_rad``, on the turn nearest the running one."""
        self._start_at(delta_rad + 2 * np.pi * round((self.delta_rad - delta_rad) / (2 * np.pi)))
        self.started_from_joint_centre = True

    def _start_at(self, delta_rad: float) -> None:
        """Start (or restart) the filter at heading ``delta_rad`` from a grid: 4 deg, rate unknown."""
        self.delta_rad = float(delta_rad)
        self._rate = 0.0
        self._P = (float(np.deg2rad(4.0)) ** 2, 0.0, hm.INITIAL_RATE_STD_RAD_S**2)
        self.initialized = True

    def _resolve(self) -> None:
        """Run the offline correction on everything seen so far (causal: past samples only).

        Gives axes (estimated from all motion so far, then refined on the corrected relative
        orientation), and a heading start from the global Viterbi search: the filter is re-initialised
        at the smoother's last value (at the end of the data the smoother is a filter) with the drift
        rate of its last :data:`ONLINE_RATE_WINDOW_S`. Skipped while the axes are not excited.
        """
        t, q_u, q_f, g_u, g_f, acc = self._history_arrays()
        if len(t) < 10:
            return
        a_u, a_f = (acc[:, :3], acc[:, 3:]) if np.isfinite(acc).all() else (None, None)
        axes = self._given_axes
        # whether the axes in use were confirmed before this re-solve (the keep-the-axes rules below)
        confirmed = self.initialized and self.axes_confirmed
        jc_kept: float | None = None  # the joint centre's heading, kept over an unconfirmed fit
        if axes is None:
            axes = _estimate_axes(self.dof, g_u, g_f, q_u, q_f, a_u, a_f, self.dt_s)
            if not axes.excited:
                return
            prev, self._prev_fit = self._prev_fit, axes
            in_schedule = self._next_axis <= len(ONLINE_AXIS_SCHEDULE_S)
            agrees = prev is not None and _axes_angle(prev, axes) <= ONLINE_AXIS_CONSISTENCY_RAD
            if not self.axes_confirmed:
                # until two successive fits agree, each re-solve takes the newest fit: a provisional
                # correction (the 6D filters' relative heading starts anywhere: uncorrected is no guess)
                self.axes_confirmed = agrees
                if JC_UNTIL_CONFIRMED and not agrees and self.from_joint_centre and not self.hinge_rejections:
                    jc_kept = self._joint_centre_heading(drift=False)
            elif in_schedule and not agrees:
                axes = self.axes  # this fit disagrees with the one before: re-solve with the axes in use
        refine = self._given_axes is None
        moving = moving_mask(g_u, g_f) if MISFIT_MOVING_ONLY else None
        hc = correct_heading_offline(
            t, q_u, q_f, g_u, g_f, a_u, a_f, axes=axes, dof=self.dof, refine_axes=refine
        )
        if jc_kept is not None and (
            hm.heading_gap_rad(float(hc.delta_rad[-1]), jc_kept) > ONLINE_AXIS_CONSISTENCY_RAD
        ):
            # an undetermined fit against the joint centre's heading: the joint centre stays
            self._start_from_joint_centre(jc_kept)
            return
        if (
            refine
            and self.initialized
            and self.axes is not None
            and axes is not self.axes
            and (misfit := hinge_misfit_rad(q_u, hc, moving)) > ONLINE_HINGE_MISFIT_RAD
        ):
            # the new fit leaves the hinge's two world axes far apart: keep the axes in use if they,
            # re-solved on the same data, leave them closer (provisional ones too: a comparison on
            # the same data, not a preference for the axes in use)
            hc_in_use = correct_heading_offline(
                t, q_u, q_f, g_u, g_f, a_u, a_f, axes=self.axes, dof=self.dof, refine_axes=True
            )
            if hinge_misfit_rad(q_u, hc_in_use, moving) < misfit:
                hc = hc_in_use
        if (
            refine
            and self.dof == 1
            and confirmed
            and isinstance(hc.axes, HingeAxes)
            and hm.heading_gap_rad(float(hc.delta_rad[-1]), self.delta_rad) > 0.5 * np.pi
            and horizontal_sign_undecided(
                hc.axes.j_upper, hc.axes.j_forearm, q_u, q_f, g_u, g_f, a_u, a_f, self.dt_s
            )
        ):
            # the re-solve landed half a turn from the running heading on a horizontal axis's sign
            # that no test decided: keep the running side (the 2-DoF filter's rule, elbow2dof)
            flipped = replace(hc.axes, j_forearm=-hc.axes.j_forearm)
            hc = correct_heading_offline(
                t, q_u, q_f, g_u, g_f, a_u, a_f, axes=flipped, dof=self.dof, refine_axes=False
            )
        if (
            JOINT_CENTRE_CHECK
            and refine
            and self.dof == 1
            and a_u is not None
            and hinge_misfit_rad(q_u, hc, moving) > ONLINE_HINGE_MISFIT_RAD
            and (jc_delta := self._joint_centre_instead()) is not None
        ):
            # the hinge misfits and the joint centre determines the heading: the joint is no hinge (a
            # ball joint); the heading is the joint centre's alone until a re-fit that fits (_collect)
            gap = hm.heading_gap_rad(float(hc.delta_rad[-1]), jc_delta)
            self.hinge_rejections.append((self._clock.elapsed_s or 0.0, float(np.rad2deg(gap))))
            self.axes = None
            self._start_from_joint_centre(jc_delta)
            self._jc_due_s = self._moving * self.dt_s + JC_START_EVERY_S
            self._cost[:] = 0.0
            return
        self.axes = hc.axes
        self.carrying_cos = hc.carrying_cos
        if self._given_axes is None and self._next_axis >= len(ONLINE_AXIS_SCHEDULE_S):
            # the schedule is done and the axes have settled: watch for a band move
            self._axes_watch.observe(self._clock.elapsed_s or 0.0, *_axes_vectors(hc.axes))
        d = hc.delta_rad
        k = int(np.searchsorted(t, t[-1] - ONLINE_RATE_WINDOW_S))
        rate = float((d[-1] - d[k]) / (t[-1] - t[k])) if t[-1] > t[k] else 0.0
        self.delta_rad = float(d[-1])
        self._rate = rate
        self._P = (ONLINE_RESTART_STD_RAD**2, 0.0, hm.INITIAL_RATE_STD_RAD_S**2 / 4)
        self.initialized = True
        self._cost[:] = 0.0

    def update(
        self,
        q_world_from_upper: ArrayLike,
        q_world_from_forearm: ArrayLike,
        gyr_upper: ArrayLike,
        gyr_forearm: ArrayLike,
        acc_upper: ArrayLike | None = None,
        acc_forearm: ArrayLike | None = None,
        dt_s: float | None = None,
    ) -> FloatArray:
        """One sample in, corrected ``q_world_from_forearm`` (4,) out."""
        dt = self.dt_s if dt_s is None else float(dt_s)
        q_u = np.asarray(q_world_from_upper, dtype=float)
        q_f = np.asarray(q_world_from_forearm, dtype=float)
        check_sample(self._clock.samples, q_u, q_f, gyr_upper, gyr_forearm, acc_upper, acc_forearm, dt)
        self._clock.tick(dt)
        self._collect(q_u, q_f, gyr_upper, gyr_forearm, acc_upper, acc_forearm, dt)
        event = self._rest.update(gyr_upper, gyr_forearm, dt)
        if event and self.initialized:
            self._P, self._rate = hm.rest_transition(self._P, self._rate, event)
        if self.axes is not None:
            j_u, j_f = _axes_vectors(self.axes)
            self._step(qrotate(q_u, j_u), qrotate(q_f, j_f), dt)
        self._clock.mark(self.initialized)
        if self.hinge_rejected:
            self.joint_centre_s += dt
        h = 0.5 * self.delta_rad
        return qmult(np.array([math.cos(h), 0.0, 0.0, math.sin(h)]), q_f)

    def _step(self, a_u: FloatArray, a_f: FloatArray, dt: float) -> None:
        var_meas = hm.measurement_variance(dt)
        if not self.initialized:
            if self.dof == 1:
                rx = self._cg * a_f[0] - self._sg * a_f[1] - a_u[0]
                ry = self._sg * a_f[0] + self._cg * a_f[1] - a_u[1]
                c = (rx * rx + ry * ry) / var_meas
            else:
                v = a_u[0] * (self._cg * a_f[0] - self._sg * a_f[1]) + a_u[1] * (
                    self._sg * a_f[0] + self._cg * a_f[1]
                )
                r = v + a_u[2] * a_f[2] - self.carrying_cos
                c = r * r / var_meas
            self._cost = self._cost * math.exp(-dt / ONLINE_GRID_MEMORY_S) + np.minimum(c, hm.HUBER_K**2 * 4)
            best = int(np.argmin(self._cost))
            gap = float(np.min(self._cost[self._far[best]]) - self._cost[best])
            if gap > ONLINE_INIT_GAP:
                self._start_at(self._grid[best])
            return
        # predict: delta += rate dt; random walks on angle and rate (none at rest)
        self.delta_rad += self._rate * dt
        p00, p01, p11 = hm.predict_drift(self._P, dt, self._rest.at_rest)
        # update with the constraint residual (Huber-gated)
        d0 = np.array([self.delta_rad])
        if self.dof == 1:
            r, dr = hm.residual_1dof(a_u[None, :], a_f[None, :], d0)
        else:
            r, dr = hm.residual_2dof(a_u[None, :], a_f[None, :], d0, self.carrying_cos)
        r, dr = r[0], dr[0]
        # scalarise: Gauss-Newton projection of the vector residual onto its derivative
        hh = float(dr @ dr)
        if hh > 1e-12:
            z = float(dr @ r) / math.sqrt(hh)  # residual along the derivative direction
            hs = math.sqrt(hh)  # d z / d delta
            s = hs * hs * p00 + var_meas
            nu2 = float(r @ r) / (hs * hs * p00 + var_meas)
            u = math.sqrt(nu2)
            if u > hm.HUBER_K:
                s = hs * hs * p00 + var_meas * u / hm.HUBER_K
            k0 = p00 * hs / s
            k1 = p01 * hs / s
            self.delta_rad -= k0 * z
            self._rate -= k1 * z
            p00, p01, p11 = p00 - k0 * hs * p00, p01 - k0 * hs * p01, p11 - k1 * hs * p01
        self._P = (p00, p01, p11)
        if abs(self.delta_rad) > 4 * np.pi:
            self.delta_rad = float(hm.wrap(self.delta_rad))
