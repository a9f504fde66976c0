"""Constraints of the 2-DoF elbow as closed-form functions of the relative heading, and a banded smoother.

Conventions (as :mod:`armtrack.kinematics.heading_model`): ``delta`` (rad) is the heading (rotation
about world z) applied to the forearm sensor in the world frame,
``q_world_from_forearm_corr = heading_quat(delta) * q_world_from_forearm``. ``j1`` is the flexion
axis in the upper sensor frame, ``j2`` the pronation axis in the forearm sensor frame (unit vectors).
World directions: ``a1 = R_wu j1``, ``a2 = Rz(delta) R_wf j2``; world rates ``w_u = R_wu gyr_u``,
``w_f = Rz(delta) R_wf gyr_f`` (rad/s).

Two residuals per sample (Laidig, Müller, Seel 2017; Laidig, Lehmann, Bégin, Seel, EMBC 2019):

* **gyro** ``r_g = (w_f - w_u) . (a1 x a2)`` (rad/s): for a flexion + pronation joint the relative
  angular velocity ``w_f - w_u = flexion_rate a1 + pronation_rate a2`` lies in the plane of the axes.
* **orientation** ``r_o = a1 . a2 - c`` (dimensionless): the axes keep a constant angle (``c`` is its
  cosine, ``-sin(carrying angle)`` for ISB-signed axes).

Both are of the form ``A cos(delta) + B sin(delta) + C`` with per-sample ``A, B, C`` that depend on the
axes only, so a grid over ``delta`` costs an outer product and the derivative is exact. Both are also
linear in ``j1`` (and in ``j2``): :func:`gyro_design_j1` / :func:`gyro_design_j2` give the vectors
``G`` with ``r_g = j . G``, used to re-fit an axis by a weighted eigen-problem.

The orientation residual's noise (:data:`ORIENT_NOISE`, 3 deg of axis error) holds for axes the motion
identified. The flexion axis is found as a twist about the upper band's x; where the motion leaves that
twist uncertain (an elbow that barely flexes), ``a1 . a2`` moves with the flexion the gyroscopes cannot
see, and the residual's variance gains ``(d r_o / d twist * twist std)^2`` (:func:`twist_std_rad`,
:func:`twist_sensitivity`, :func:`orientation_sigma`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solveh_banded

from armtrack.core.arrays import row_norm
from armtrack.core.quat import qconj, qmult, qrotate
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.axis import moving_mask

FloatArray = NDArray[np.float64]

#: Gyro noise floor of the relative-rate residual, rad/s (~3 deg/s: gyro noise, residual bias, jitter).
GYRO_NOISE_RAD_S = 0.05
#: Axis uncertainty multiplying the rate (rad): soft tissue and axis-estimate error, 3 deg as heading_model.
AXIS_NOISE_RAD = hm.AXIS_NOISE_RAD
#: Standard deviation of the orientation residual ``a1 . a2 - c`` (3 deg of axis disagreement).
ORIENT_NOISE = float(np.sin(hm.AXIS_NOISE_RAD))


def rz_dot(u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Coefficients of ``u . Rz(delta) v = A cos + B sin + C`` for rows of ``u``, ``v`` (N, 3)."""
    a = u[:, 0] * v[:, 0] + u[:, 1] * v[:, 1]
    b = u[:, 1] * v[:, 0] - u[:, 0] * v[:, 1]
    return a, b, u[:, 2] * v[:, 2]


def world_vectors(q_u, q_f, gyr_u, gyr_f, j1, j2):
    """``a1, q = R_wf j2, w_u, p = R_wf gyr_f`` (N, 3) each (uncorrected forearm)."""
    return qrotate(q_u, j1), qrotate(q_f, j2), qrotate(q_u, gyr_u), qrotate(q_f, gyr_f)


def coefficients(a1: FloatArray, q: FloatArray, w_u: FloatArray, p: FloatArray, c_axes: float) -> FloatArray:
    """``(N, 2, 3)`` coefficients ``[A, B, C]`` of ``[r_g, r_o]`` (module docstring)."""
    m = np.cross(q, p)
    g1 = rz_dot(a1, m)
    g2 = rz_dot(np.cross(a1, w_u), q)
    o = rz_dot(a1, q)
    out = np.empty((len(a1), 2, 3))
    out[:, 0, 0] = g1[0] + g2[0]
    out[:, 0, 1] = g1[1] + g2[1]
    out[:, 0, 2] = g1[2] + g2[2]
    out[:, 1, 0], out[:, 1, 1] = o[0], o[1]
    out[:, 1, 2] = o[2] - c_axes
    return out


#: The twist search's chi-square gap compares the best twist with those at least this far from it.
TWIST_SPAN_RAD = float(np.deg2rad(20.0))
#: Standard deviation of a twist the motion says nothing about: uniform over half a turn (axes are signless).
TWIST_UNIFORM_STD_RAD = float(np.pi / np.sqrt(12.0))


def twist_std_rad(gap: float) -> float:
    """Standard deviation (rad) of the flexion axis' twist implied by the twist search's chi-square gap.

    A quadratic cost rising as ``(d_twist / std)^2`` makes twists :data:`TWIST_SPAN_RAD` away cost
    ``gap`` more, so ``std = TWIST_SPAN_RAD / sqrt(gap)``, capped at :data:`TWIST_UNIFORM_STD_RAD` (gap
    9, the search's "identified" limit, gives 6.7 deg; gap 1, 20 deg). A gap that is not finite
    (axes given, not searched) gives 0: the axes are taken as they are.
    """
    if not np.isfinite(gap):
        return 0.0
    if gap <= (TWIST_SPAN_RAD / TWIST_UNIFORM_STD_RAD) ** 2:
        return TWIST_UNIFORM_STD_RAD
    return float(TWIST_SPAN_RAD / np.sqrt(gap))


def twist_sensitivity(a_twist: FloatArray, q: FloatArray, delta: FloatArray | None = None) -> FloatArray:
    """``|d r_o / d twist|`` (N,) of the orientation residual, per radian of the flexion axis' twist.

    The twist turns ``j1`` about the upper band's x: ``d j1 = x_band x j1``, world direction
    ``a_twist = R_wu (x_band x j1)`` (N, 3); ``q = R_wf j2`` (N, 3, uncorrected forearm). At ``delta``
    (N,) the sensitivity is ``|a_twist . Rz(delta) q|``; with ``delta`` None (heading not known yet)
    its largest value over all headings, ``sqrt(A^2 + B^2) + |C|``.
    """
    a, b, c = rz_dot(a_twist, q)
    if delta is None:
        return np.hypot(a, b) + np.abs(c)
    return np.abs(a * np.cos(delta) + b * np.sin(delta) + c)


def orientation_sigma(sensitivity: FloatArray, twist_std: float) -> FloatArray:
    """Standard deviation (N,) of ``r_o``: :data:`ORIENT_NOISE` and an uncertain twist (:func:`twist_std_rad`)
    times its :func:`twist_sensitivity`, added in quadrature."""
    return np.sqrt(ORIENT_NOISE**2 + (sensitivity * twist_std) ** 2)


def sigmas(gyr_u: FloatArray, gyr_f: FloatArray) -> FloatArray:
    """``(N, 2)`` standard deviations of ``[r_g, r_o]``: noise floor plus axis error times the rates."""
    rate = row_norm(gyr_u) + row_norm(gyr_f)
    s = np.empty((len(gyr_u), 2))
    s[:, 0] = GYRO_NOISE_RAD_S + AXIS_NOISE_RAD * rate
    s[:, 1] = ORIENT_NOISE
    return s


def relative_rate(
    q_u: FloatArray, q_f: FloatArray, w_u: FloatArray, w_f: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``q_upper_from_forearm`` (N, 4) and the relative angular velocity ``w_rel = R(q_upper_from_forearm)
    w_f - w_u`` (N, 3, rad/s, upper frame) of ``q_world_from_*`` and each sensor's rates."""
    q_uf = qmult(qconj(q_u), q_f)
    return q_uf, qrotate(q_uf, w_f) - w_u


def plane_residual2(
    q_u: FloatArray, q_f: FloatArray, w_u: FloatArray, w_f: FloatArray, j1: ArrayLike, j2: ArrayLike
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Per-sample squared 2-DoF gyro residual ((rad/s)^2) of corrected orientations, and the moving mask.

    ``w_rel = R(q_upper_from_forearm) w_f - w_u`` (upper frame) has only its part along the normal of
    the plane of ``j1`` (upper frame) and ``R j2`` (forearm axis mapped to the upper frame) unexplained
    by the 2-DoF model; ``q_u``, ``q_f`` (N, 4) ``q_world_from_*`` (the forearm heading-corrected),
    ``w_*`` (N, 3) rad/s in each sensor frame. Moving samples: :func:`armtrack.kinematics.axis.moving_mask`.
    """
    q_uf, w_rel = relative_rate(q_u, q_f, w_u, w_f)
    a1 = np.asarray(j1, dtype=float)
    a1 = a1 / np.linalg.norm(a1)
    n = np.cross(a1, qrotate(q_uf, np.asarray(j2, dtype=float)))
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
    return np.sum(w_rel * n, axis=1) ** 2, moving_mask(w_u, w_f)


def normalised_residual(
    q_u: FloatArray, q_f: FloatArray, w_u: FloatArray, w_f: FloatArray, j1: ArrayLike, j2: ArrayLike
) -> float:
    """Mean squared 2-DoF gyro residual (:func:`plane_residual2`) on moving samples, in units of its
    noise model's variance (:func:`sigmas`): ~1 or less where the model holds (heading and axes right);
    nan without moving samples."""
    e2, moving = plane_residual2(q_u, q_f, w_u, w_f, j1, j2)
    if not moving.any():
        return float("nan")
    sig = sigmas(w_u, w_f)[:, 0]
    return float(np.mean(e2[moving] / sig[moving] ** 2))


def normalised_axis_rates(
    q_u: FloatArray, q_f: FloatArray, w_u: FloatArray, w_f: FloatArray, j1: ArrayLike, j2: ArrayLike
) -> FloatArray:
    """How much each of the 2-DoF joint's axes moved, in units of the noise model (:func:`sigmas`).

    The relative rate ``w_rel`` (upper frame, as :func:`plane_residual2`) is split by least squares
    into ``flexion_rate j1 + pronation_rate R j2`` per sample; returns ``(2,)`` mean squared
    ``rate / sigma`` of [flexion, pronation] on moving samples: ~1 or less for an axis about which
    the joint did not turn beyond what axis error and gyro noise leave (a hinge's second axis); nan
    without moving samples, or where the axes are parallel (within ~0.06 deg: the split is undefined;
    axes a few degrees apart give finite rates, their noise amplified by ``1 / sin`` of that angle).
    """
    q_uf, w_rel = relative_rate(q_u, q_f, w_u, w_f)
    a1 = np.asarray(j1, dtype=float)
    a1 = a1 / np.linalg.norm(a1)
    a2 = qrotate(q_uf, np.asarray(j2, dtype=float) / np.linalg.norm(j2))
    # normal equations of [a1 a2] x = w_rel, per sample (2 x 2, closed form)
    c = a2 @ a1
    det = 1.0 - c * c
    b1, b2 = w_rel @ a1, np.sum(w_rel * a2, axis=1)
    moving = moving_mask(w_u, w_f) & (det > 1e-6)
    if not moving.any():
        return np.full(2, np.nan)
    det_ok = np.where(moving, det, 1.0)
    rates = np.stack([(b1 - c * b2) / det_ok, (b2 - c * b1) / det_ok], 1)
    sig = sigmas(w_u, w_f)[:, 0]
    return np.mean((rates[moving] / sig[moving, None]) ** 2, axis=0)


def evaluate(coef: FloatArray, delta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Residuals ``(N, 2)`` and their derivatives by ``delta`` ``(N, 2)`` at per-sample ``delta``."""
    c = np.cos(delta)[:, None]
    s = np.sin(delta)[:, None]
    r = coef[..., 0] * c + coef[..., 1] * s + coef[..., 2]
    d = -coef[..., 0] * s + coef[..., 1] * c
    return r, d


def gyro_design_j1(q_u, w_u, q_c, p_c) -> FloatArray:
    """``G`` (N, 3) in the upper sensor frame with ``r_g = j1 . G`` (``q_c``, ``p_c`` corrected world)."""
    return qrotate(q_u * np.array([1.0, -1, -1, -1]), np.cross(q_c, p_c) + np.cross(w_u, q_c))


def gyro_design_j2(q_fc, a1, w_u, p_c) -> FloatArray:
    """``G`` (N, 3) in the forearm sensor frame with ``r_g = j2 . G`` (``q_fc`` corrected orientation)."""
    return qrotate(q_fc * np.array([1.0, -1, -1, -1]), np.cross(p_c - w_u, a1))


def robust_weights(u: FloatArray) -> FloatArray:
    """Huber IRLS weights of normalised residuals ``u`` (any shape), threshold :data:`hm.HUBER_K`."""
    au = np.abs(u)
    return np.where(au <= hm.HUBER_K, 1.0, hm.HUBER_K / np.maximum(au, 1e-12))


def smooth_heading(
    t: FloatArray,
    coef: FloatArray,
    sig: FloatArray,
    x0: FloatArray,
    knot_s: float,
    inflation: float,
    iterations: int = 8,
    rest: NDArray[np.bool_] | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Robust Gauss-Newton for ``delta`` as a piecewise-linear function with knots every ``knot_s``.

    Residuals ``coef`` (N, 2, 3) with standard deviations ``sig`` (N, 2), each sample's variance
    inflated by ``inflation`` (correlation time / dt). Smoothness prior: integrated random walk of the
    drift rate plus the angle random walk of :mod:`heading_model`, as a banded (second-difference)
    system, and the rest prior for the samples flagged in ``rest`` (N,)
    (:func:`heading_model.smoothness_prior`). Returns ``(knots, delta (N,), weight (N,))``; ``weight``
    is the robust weight of the gyro residual times that of the orientation residual, in ``[0, 1]``.
    """
    K = len(x0)
    k0, al = knot_weights(t, K, knot_s)  # al: the weight of knot k0 + 1 in a sample's delta
    k1 = k0 + 1
    bl = 1 - al  # that of knot k0
    w00, w11 = bl**2, al**2  # the normal equations' interpolation weights, fixed over the iterations
    P = hm.smoothness_prior(t, knot_s, K, rest)

    var = sig * sig * inflation
    sd = np.sqrt(var)
    x = x0.copy()
    wts = np.ones_like(sig)
    for _ in range(iterations):
        delta = bl * x[k0] + al * x[k1]
        r, d = evaluate(coef, delta)
        wts = robust_weights(r / sd)
        hw = wts * d * d / var
        gw = wts * d * r / var
        # the sums over both residuals: numpy's sum over the axis, written out (it differs only in the
        # sign of a zero sum of two -0.0, which the bincounts below, starting from +0.0, do not see)
        h = hw[:, 0] + hw[:, 1]
        gr = gw[:, 0] + gw[:, 1]
        A = P.copy()
        A[2] += np.bincount(k0, h * w00, K) + np.bincount(k1, h * w11, K) + 1e-9
        A[1, 1:] += np.bincount(k0, h * al * bl, K)[:-1]
        g = np.bincount(k0, gr * bl, K) + np.bincount(k1, gr * al, K) + hm.banded_sym_times(P, x)
        step = solveh_banded(A, -g, lower=False)
        x = x + step
        if np.max(np.abs(step)) < 1e-6:
            break
    delta = bl * x[k0] + al * x[k1]
    return x, delta, wts[:, 0] * wts[:, 1]


def knot_weights(t: FloatArray, n_knots: int, knot_s: float) -> tuple[NDArray[np.intp], FloatArray]:
    """Each sample's knot interval ``k0`` (N,) and the weight ``al`` (N,) of knot ``k0 + 1`` in its
    piecewise-linear value (knots every ``knot_s`` from ``t[0]``; the last interval extends to the end)."""
    u = (t - t[0]) / knot_s
    k0 = np.minimum(np.floor(u).astype(int), n_knots - 2)
    return k0, u - k0


def knots_to_samples(t: FloatArray, x: FloatArray, knot_s: float) -> FloatArray:
    """``delta`` (N,) at times ``t`` of the piecewise-linear knots ``x`` (every ``knot_s`` from ``t[0]``)."""
    k0, al = knot_weights(t, len(x), knot_s)
    return (1 - al) * x[k0] + al * x[k0 + 1]


def robust_cost(u: FloatArray) -> FloatArray:
    """Huber cost in chi-square units of normalised residuals ``u``: ``u^2`` within :data:`hm.HUBER_K`,
    linear beyond (the cost whose IRLS weights are :func:`robust_weights`)."""
    au = np.abs(u)
    return np.where(au <= hm.HUBER_K, au * au, 2 * hm.HUBER_K * au - hm.HUBER_K**2)


def heading_cost(
    t: FloatArray,
    coef: FloatArray,
    sig: FloatArray,
    x: FloatArray,
    knot_s: float,
    inflation: float,
    rest: NDArray[np.bool_] | None = None,
    prior: FloatArray | None = None,
) -> float:
    """The objective :func:`smooth_heading` minimises, in chi-square units, at knots ``x``: the robust
    cost of both residuals plus the drift prior's ``x^T P x`` (``prior``: that ``P``,
    :func:`heading_model.smoothness_prior` of ``t``, ``rest``, when the caller has it)."""
    r, _ = evaluate(coef, knots_to_samples(t, x, knot_s))
    data = float(np.sum(robust_cost(r / np.sqrt(sig * sig * inflation))))
    P = hm.smoothness_prior(t, knot_s, len(x), rest) if prior is None else prior
    return data + float(x @ hm.banded_sym_times(P, x))


def viterbi(
    cost: FloatArray, grid: FloatArray, step_sigma_rad: float | FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Best path over a grid for a batch of problems: ``cost`` (B, W, G) -> (path indices (B, W), total (B,)).

    Transition cost ``0.5 (wrap(d_k - d_{k-1}) / sigma_k)^2`` between neighbouring windows, with
    ``step_sigma_rad`` a scalar or one value per step ``(W - 1,)`` (windows unevenly spaced in time).
    """
    B, W, G = cost.shape
    sig = np.broadcast_to(np.asarray(step_sigma_rad, dtype=float), (max(W - 1, 0),))
    diff2 = 0.5 * hm.wrap(grid[:, None] - grid[None, :]) ** 2
    # the transition costs of each distinct step sigma, once (windows are mostly evenly spaced)
    sig_u, which = np.unique(sig, return_inverse=True)
    trans = diff2[None] / (sig_u**2)[:, None, None]
    steps = [trans[i] for i in which.tolist()]  # the transition costs into each window k >= 1
    acc = cost[:, 0].copy()
    back = np.zeros((W, B, G), dtype=np.intp)  # back[k, b, to]: the best "from" bin of window k - 1
    tot = np.empty((B, G, G))  # [b, to, from]
    tot_flat = tot.reshape(-1)
    row_start = np.arange(B * G).reshape(B, G) * G  # flat index of tot[b, to, 0]
    best = np.empty((B, G), dtype=np.intp)
    for k in range(1, W):
        np.add(acc[:, None, :], steps[k - 1], out=tot)
        tot.argmin(axis=2, out=back[k])
        np.add(row_start, back[k], out=best)
        acc = tot_flat.take(best)  # tot[b, to, back[k, b, to]]
        acc += cost[:, k]
    path = np.empty((B, W), dtype=np.intp)
    path[:, -1] = np.argmin(acc, axis=1)
    total = acc[np.arange(B), path[:, -1]]
    for k in range(W - 1, 0, -1):
        path[:, k - 1] = back[k, np.arange(B), path[:, k]]
    return path, total


def window_step_sigma(win_s: float | FloatArray) -> float | FloatArray:
    """Standard deviation (rad) of the heading change between windows ``win_s`` apart (drift model).

    Angle random walk, an unknown drift rate (VQF's residual heading drift) times the gap, and 4 deg
    for the window-to-window scatter of the grid estimate; ``win_s`` scalar or array (s).
    """
    g = np.asarray(win_s, dtype=float)
    out = np.sqrt(hm.ANGLE_RW_RAD_SQRT_S**2 * g + (hm.INITIAL_RATE_STD_RAD_S * g) ** 2 + np.deg2rad(4.0) ** 2)
    return float(out) if out.ndim == 0 else out
