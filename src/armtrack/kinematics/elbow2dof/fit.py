"""The 2-DoF elbow's axes: the flexion axis' twist search, the refinement, one fit on given samples.

The heading windows of the grid searches (:data:`WINDOW_S`, :func:`_windows`, :func:`_window_blocks`);
the global grid over the flexion axis' twist and the heading (:func:`_twist_search`) and, with given
axes, over the heading only (:func:`_grid_delta_path`); the alternating refinement of both axes, the
carrying cosine and the smoothed heading from a twist (:func:`_refine_from_twist`); the twists the
gyroscopes cannot tell apart (:func:`_alike_runs`, :func:`_alike_twist_alternative`); the twist's
standard deviation at the fit (:func:`_twist_std_at_fit`); one fit on given samples (:func:`_fit`,
used by the offline correction and by every online re-fit); the bounded, informative subsample the
search sees (:func:`decimation_stride`, :func:`_fit_indices`); and :func:`estimate_elbow_axes_2dof`.
Method and conventions: :mod:`armtrack.kinematics.elbow2dof`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.arrays import check_series as _check
from armtrack.core.arrays import floor_quotient, median_step, row_norm
from armtrack.core.quat import heading_quat, qmult, qrotate, quat_from_axis_angle
from armtrack.kinematics import elbow2dof_model as em
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.elbow2dof.result import _BAND_X, PRIOR_SAMPLES, Elbow2DofAxes, FloatArray, _unit
from armtrack.kinematics.elbow_range import (
    MIN_OUTSIDE_S,
    OTHER_OUTSIDE_RATIO,
    bands_along_limb,
    least_flexion_heading,
    mean_flexion,
    outside_fraction,
    signed_flexion_rad,
)

#: Heading window of the global grid search (s): the drift is nearly constant over it.
WINDOW_S = 5.0
#: Knot spacing of the smoother (s): the relative heading drifts slowly (heading_model), 0.5 s resolves it.
KNOT_S = 0.5
#: Heading grid of the search (bins over 360 deg): 5 deg.
DELTA_BINS = 72
#: Twist grid of the flexion axis about the upper band's x (bins over 180 deg; the sign is free): 7.5 deg
#: (a start only: the axes are refined continuously afterwards).
ALPHA_BINS = 24
#: Rate (rad/s) above which a sample counts as moving (as :mod:`axis`).
MOVING_RATE_RAD_S = 0.1
#: Minimum seconds of motion for excited axes.
MIN_MOVING_S = 5.0
#: Chi-square gap between the best twist and any twist >= 20 deg away for the axes to count as excited.
MIN_ALPHA_GAP = 9.0
#: Prior standard deviation (rad) of the axes' tilt from the band priors (flexion axis off the plane
#: perpendicular to the upper band's x, pronation axis off the forearm band's x): 10 deg.
AXIS_PRIOR_STD_RAD = np.deg2rad(10.0)
#: Target rate (Hz) of the samples entering the axis search (decimated above it).
FIT_RATE_HZ = 25.0
#: At most this many samples enter the axis search (120 s at 25 Hz): longer recordings contribute
#: their most excited :data:`WINDOW_S` windows, one per equal stretch of the recording.
MAX_FIT_SAMPLES = 3000
#: Rate (rad/s) at which a sensor's rate is capped when scoring a window's excitation (impacts and
#: saturated swings do not dominate the choice).
EXCITATION_CAP_RAD_S = 2.0
REFINE_ROUNDS = 3
#: Grid residuals are capped at this chi-square per sample (robust to outliers).
GRID_CAP = (2 * hm.HUBER_K) ** 2
#: Samples per block in which the grid searches build and sum their (samples x bins) cost grids (a
#: block's grids stay in the CPU cache; the sums are the same, see :func:`_window_blocks`).
GRID_BLOCK_SAMPLES = 1024
MIN_QUALITY = 0.6
#: Prior standard deviation (rad) of the relative heading in the twist search, about the heading that
#: bends the elbow least over the fit's samples (:func:`armtrack.kinematics.elbow_range.
#: least_flexion_heading`; zero, the 6D filters' own difference, is wherever they started), with the
#: spread of a heading uniform on the circle (pi / sqrt 3 = 104 deg), so it never outweighs the data
#: and only decides between twists the motion cannot separate (a still upper arm).
DELTA_PRIOR_STD_RAD = np.pi / math.sqrt(3.0)
#: An alike twist (:func:`_alike_twist_alternative`) replaces the pick where, the range deciding
#: neither, it bends the elbow this much less on average (rad): twice the ~5 deg a band's tilt on the
#: limb moves a mean flexion by. Smaller than the twins' gap (``elbow_range.PRIOR_FLEXION_GAP_RAD``),
#: which leaves the twin alone where the upper arm is raised less than 10 deg (there the two bend the
#: elbow alike by construction); two alike twists are separate solutions with no such tie.
ALIKE_FLEXION_GAP_RAD = float(np.deg2rad(10.0))


def _check_time(t: ArrayLike) -> FloatArray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise ValueError(f"t must be 1-D with at least 2 samples, got shape {t.shape}")
    bad = np.diff(t) <= 0
    if bad.any():
        raise ValueError(f"t must increase strictly (sample {int(np.argmax(bad)) + 1})")
    return t


def _windows(t: FloatArray) -> tuple[FloatArray, NDArray[np.intp]]:
    """Non-empty :data:`WINDOW_S` windows of increasing times ``t``: (centres (W,) s, bounds (W + 1,)).

    Samples ``bounds[k]:bounds[k + 1]`` fall in window ``k``; windows may be unevenly spaced (gaps).
    """
    w = floor_quotient(t - t[0], WINDOW_S).astype(np.intp)  # (t - t[0]) // WINDOW_S
    bounds = np.concatenate([[0], np.flatnonzero(np.diff(w)) + 1, [len(t)]])
    return t[0] + WINDOW_S * (w[bounds[:-1]] + 0.5), bounds


def _window_cost(c: FloatArray, bounds: NDArray[np.intp]) -> FloatArray:
    """Per-window sums (W, D) of per-sample costs ``c`` (N, D) (windows from :func:`_windows`)."""
    return np.add.reduceat(c, bounds[:-1], axis=0)


def _window_blocks(bounds: NDArray[np.intp]) -> list[tuple[int, int, slice, NDArray[np.intp]]]:
    """Runs of consecutive whole windows of about :data:`GRID_BLOCK_SAMPLES` samples, as ``(w0, w1,
    samples, block bounds)``: windows ``w0:w1``, their samples, and the bounds of :func:`_windows` within
    them. The grid searches build their per-sample cost grids (samples x bins) and sum them into windows
    a block at a time: each window's sum is the same sequential sum over its own samples, and a block's
    grids stay in the CPU cache."""
    n_win = len(bounds) - 1
    per = max(1, round(GRID_BLOCK_SAMPLES * n_win / max(int(bounds[-1]), 1)))
    out = []
    for w0 in range(0, n_win, per):
        w1 = min(w0 + per, n_win)
        a, b = int(bounds[w0]), int(bounds[w1])
        out.append((w0, w1, slice(a, b), bounds[w0 : w1 + 1] - a))
    return out


def _path_to_samples(t: FloatArray, centres: FloatArray, path_rad: FloatArray) -> FloatArray:
    return np.interp(t, centres, np.unwrap(path_rad))


def _knots(t: FloatArray) -> FloatArray:
    return t[0] + KNOT_S * np.arange(math.ceil((t[-1] - t[0]) / KNOT_S) + 2)


def _grid_delta_path(t, coef, sig, inflation) -> FloatArray:
    """Viterbi start of ``delta`` per sample from the residual coefficients of given axes."""
    grid = np.linspace(-np.pi, np.pi, DELTA_BINS, endpoint=False)
    cg, sg = np.cos(grid).astype(np.float32), np.sin(grid).astype(np.float32)
    centres, bounds = _windows(t)
    cf = (coef / sig[:, :, None]).astype(np.float32)  # a start for the smoother: float32 suffices
    sums = np.empty((len(centres), DELTA_BINS), dtype=np.float32)
    for w0, w1, rows, b in _window_blocks(bounds):
        capped = []
        for k in range(2):  # capped squared residual (samples, D) of each constraint, in place
            r = cf[rows, k, 0:1] * cg
            r += cf[rows, k, 1:2] * sg
            r += cf[rows, k, 2:3]
            np.multiply(r, r, out=r)
            capped.append(np.minimum(r, GRID_CAP, out=r))
        c = capped[0]
        c += capped[1]
        sums[w0:w1] = _window_cost(c, b)
    cost = sums.astype(float) / inflation
    path, _ = em.viterbi(cost[None], grid, em.window_step_sigma(np.diff(centres)))
    return _path_to_samples(t, centres, grid[path[0]])


def _twist_coefficients(q_u, q_f, w_u, p) -> tuple[FloatArray, FloatArray]:
    """Gyro-residual coefficients ``[A, B, C]`` (N, 3) of the flexion axis along the upper band's y and z
    (pronation axis the forearm band's x): twist ``alpha`` gives ``cos alpha c_y + sin alpha c_z``.
    ``w_u``, ``p``: both gyroscopes in the world, ``qrotate(q_u, gyr_u)`` and ``qrotate(q_f, gyr_f)``."""
    ex, ey, ez = np.eye(3)
    q = qrotate(q_f, ex)
    cy = em.coefficients(qrotate(q_u, ey), q, w_u, p, 0.0)[:, 0]
    cz = em.coefficients(qrotate(q_u, ez), q, w_u, p, 0.0)[:, 0]
    return cy, cz


def _twist_grid() -> FloatArray:
    return np.linspace(0.0, np.pi, ALPHA_BINS, endpoint=False)


def _twist_search(t, q_u, q_f, w_u, p, sig, inflation):
    """Global grid over the flexion axis' twist ``alpha`` and the heading per window (gyro residual).

    ``w_u``, ``p``: both gyroscopes in the world (:func:`_twist_coefficients`). Returns ``(alpha (rad),
    delta per sample, chi-square gap to twists >= em.TWIST_SPAN_RAD (20 deg) away, alternatives)``;
    ``alternatives``: ``(alpha, delta per sample)`` of the best twist of each other run of twists
    within :data:`MIN_ALPHA_GAP` of the best (:func:`_alike_twist_alternative`).
    """
    cy, cz = _twist_coefficients(q_u, q_f, w_u, p)
    dgrid = np.linspace(-np.pi, np.pi, DELTA_BINS, endpoint=False)
    agrid = _twist_grid()
    cd, sd = np.cos(dgrid), np.sin(dgrid)
    inv = 1.0 / sig[:, 0:1]
    centres, bounds = _windows(t)
    cost = np.empty((ALPHA_BINS, len(centres), DELTA_BINS))
    cos_a, sin_a = [np.float32(math.cos(al)) for al in agrid], [np.float32(math.sin(al)) for al in agrid]
    cap = np.float32(GRID_CAP)
    for w0, w1, rows, b in _window_blocks(bounds):
        # normalised residuals (samples, D) of the y and z twists; float32: a grid start, refined in
        # float64
        ry = ((cy[rows, 0:1] * cd + cy[rows, 1:2] * sd + cy[rows, 2:3]) * inv[rows]).astype(np.float32)
        rz = ((cz[rows, 0:1] * cd + cz[rows, 1:2] * sd + cz[rows, 2:3]) * inv[rows]).astype(np.float32)
        r, tmp = np.empty_like(ry), np.empty_like(ry)
        for a in range(ALPHA_BINS):  # capped squared residual of each twist, in place
            np.multiply(cos_a[a], ry, out=r)
            r += np.multiply(sin_a[a], rz, out=tmp)
            np.multiply(r, r, out=r)
            cost[a, w0:w1] = _window_cost(np.minimum(r, cap, out=r), b)
    cost /= inflation
    path, total = em.viterbi(cost, dgrid, em.window_step_sigma(np.diff(centres)))
    best = int(np.argmin(total))
    far = np.abs(hm.wrap(2 * (agrid - agrid[best]))) / 2 >= em.TWIST_SPAN_RAD
    gap = float(np.min(total[far]) - total[best]) if far.any() else 0.0
    # the gap above is the data's alone; the choice adds the prior on the relative heading
    # (DELTA_PRIOR_STD_RAD, centred on the heading that bends the elbow least over these samples),
    # which decides between twists the data cannot tell apart (a still upper arm: twist and heading
    # trade off) and is negligible against a well-identified twist
    centre = least_flexion_heading(q_u, q_f)
    prior = np.mean((hm.wrap(dgrid[path] - centre) / DELTA_PRIOR_STD_RAD) ** 2, axis=1)
    best = int(np.argmin(total + prior))
    # the other solutions the data cannot tell from the best, for the range-of-motion check of an
    # unidentified twist (_alike_twist_alternative): the best twist of each run of alike twists apart
    # from the pick's (a twist and heading that trade off continuously are one run)
    alternatives = [
        (float(agrid[a]), _path_to_samples(t, centres, dgrid[path[a]]))
        for run in _alike_runs(total - total.min() < MIN_ALPHA_GAP)
        if best not in run
        for a in [min(run, key=lambda k: total[k])]
    ]
    return float(agrid[best]), _path_to_samples(t, centres, dgrid[path[best]]), gap, alternatives


def _alike_runs(alike: NDArray[np.bool_]) -> list[list[int]]:
    """Runs of consecutive true bins of the twist grid, which wraps (``alpha`` and ``alpha + pi`` are
    one axis)."""
    n = len(alike)
    if alike.all():
        return [list(range(n))]
    start = int(np.flatnonzero(~alike)[0])  # a false bin: no run crosses it
    runs: list[list[int]] = []
    for k in range(start + 1, start + n + 1):
        i = k % n
        if not alike[i]:
            continue
        if runs and (i - 1) % n == runs[-1][-1]:
            runs[-1].append(i)
        else:
            runs.append([i])
    return runs


def _flexion_axis(alpha: float) -> FloatArray:
    """The flexion axis at twist ``alpha`` (rad) about the upper band's x, in that band's frame."""
    return np.array([0.0, math.cos(alpha), math.sin(alpha)])


def _refit_axis(G: FloatArray, w: FloatArray, prior: FloatArray, old: FloatArray) -> FloatArray:
    """Smallest eigenvector of ``sum w G G^T + prior``, signed like ``old``."""
    M = (G * w[:, None]).T @ G + prior
    _, vecs = np.linalg.eigh(M)
    j = vecs[:, 0]
    return j if float(j @ old) >= 0 else -j


class _TwistFit(NamedTuple):
    """A fit refined from one twist of the flexion axis (:func:`_refine_from_twist`)."""

    j1: FloatArray  # flexion axis, upper band frame
    j2: FloatArray  # pronation axis, forearm band frame
    c_axes: float  # carrying cosine
    coef: FloatArray  # residual coefficients (elbow2dof_model.coefficients)
    q2: FloatArray  # the pronation axis in the world, (N, 3)
    knots: FloatArray  # the smoothed heading at its knots (rad)
    delta: FloatArray  # the smoothed heading per sample (rad)
    wts: FloatArray  # the smoother's robust weights
    twist_std: float  # the flexion twist's standard deviation at the fit (rad)


class _FitInputs(NamedTuple):
    """What every refinement of one fit shares (:func:`_fit`): the samples, both gyroscopes in the
    world, the noise model, rests and the heading's knot times."""

    t: FloatArray
    q_u: FloatArray
    q_f: FloatArray
    gyr_u: FloatArray
    gyr_f: FloatArray
    w_u: FloatArray  # the upper gyroscope in the world
    p: FloatArray  # the forearm gyroscope in the world (uncorrected)
    sig: FloatArray
    inflation: float
    rest: NDArray[np.bool_]
    t_knots: FloatArray


def _refine_from_twist(inp: _FitInputs, alpha: float, delta: FloatArray, gap: float) -> _TwistFit:
    """Both axes, the carrying cosine and the smoothed heading refined from a twist ``alpha`` of the
    flexion axis and its heading path ``delta`` (:func:`_twist_search`). Refined with the twist as
    uncertain as the gyroscopes left it (``gap``); its standard deviation at the fit
    (:func:`_twist_std_at_fit`) then adds what the orientation residual knows, for the last
    smoothing."""
    t, q_u, q_f, _, gyr_f, w_u, p, sig, inflation, rest, t_knots = inp
    ex = _BAND_X
    j1 = _flexion_axis(alpha)
    j2 = ex.copy()
    c_axes = 0.0
    twist_std = em.twist_std_rad(gap)
    knots = np.interp(t_knots, t, delta)
    lam = 1.0 / AXIS_PRIOR_STD_RAD**2
    wts = np.ones(len(t))
    for _ in range(REFINE_ROUNDS):
        q_fc = qmult(heading_quat(delta), q_f)
        p_c = qrotate(q_fc, gyr_f)
        w = wts / (sig[:, 0] ** 2 * inflation)
        G1 = em.gyro_design_j1(q_u, w_u, qrotate(q_fc, j2), p_c)
        j1 = _refit_axis(G1, w, lam * np.outer(ex, ex), j1)
        a1 = qrotate(q_u, j1)
        G2 = em.gyro_design_j2(q_fc, a1, w_u, p_c)
        j2 = _refit_axis(G2, w, lam * (np.eye(3) - np.outer(ex, ex)), j2)
        v = np.sum(a1 * qrotate(q_fc, j2), axis=1)
        c_axes = float(_weighted_median(v, wts))
        q2 = qrotate(q_f, j2)
        coef = em.coefficients(qrotate(q_u, j1), q2, w_u, p, c_axes)
        sig_r = _with_orientation_sigma(sig, q_u, q2, j1, twist_std, delta)
        knots, delta, wts = em.smooth_heading(t, coef, sig_r, knots, KNOT_S, inflation, rest=rest)
    twist_std = _twist_std_at_fit(t, q_u, q2, w_u, p, sig, inflation, rest, j1, coef, knots, delta, wts)
    sig_r = _with_orientation_sigma(sig, q_u, q2, j1, twist_std, delta)
    knots, delta, wts = em.smooth_heading(t, coef, sig_r, knots, KNOT_S, inflation, rest=rest)
    return _TwistFit(j1, j2, c_axes, coef, q2, knots, delta, wts, twist_std)


def _range_and_flexion(t, q_u, q_f, delta, j1) -> tuple[float, float]:
    """Seconds the elbow's flexion about ``j1`` at ``delta`` lies outside its range
    (:func:`armtrack.kinematics.elbow_range.outside_fraction`) and its mean (rad,
    :func:`armtrack.kinematics.elbow_range.mean_flexion`), on at most :data:`PRIOR_SAMPLES` samples
    spread over ``t``."""
    idx = np.linspace(0, len(t) - 1, min(len(t), PRIOR_SAMPLES)).astype(int)
    theta = signed_flexion_rad(q_u[idx], q_f[idx], delta[idx], j1)
    return float(t[-1] - t[0]) * outside_fraction(theta), mean_flexion(theta)


def _alike_twist_alternative(inp: _FitInputs, fit: _TwistFit, alternatives, gap: float) -> _TwistFit | None:
    """Where the motion did not identify the flexion axis' twist, the heading prior picked one of the
    twists that fit the gyroscopes alike (``alternatives``: the others, with their heading paths). A
    still upper arm is the case: the forearm turns about one world axis, and a turn of the forearm's
    heading that keeps that axis across the upper band's x fits as well; where the axis is not
    horizontal that turn is not half a turn, so the twin test (``delta + pi``) does not see it. With
    the bands along the limb (:func:`bands_along_limb`) the elbow's range of motion tells them apart
    as it does the twins: a pick outside the range for :data:`MIN_OUTSIDE_S` gives way to the alike
    twist outside for at most a tenth as long; and where the range does not decide, a pick that bends
    the elbow :data:`ALIKE_FLEXION_GAP_RAD` more on average than an alike twist inside the range gives
    way to the one that bends it least (the review's still, raised upper arms had the pick at 150-160
    deg of mean flexion, the truth at 55-65; hanging ones 83 against 64). The
    replacement is the refined fit from that twist (:func:`_refine_from_twist`), taken where it shows
    the bands along the limb, still wins by the same rule, and fits the gyroscopes within
    :data:`MIN_ALPHA_GAP` of the pick (:func:`_gyro_cost`: alike on the grid can part once refined).
    None where nothing replaces the pick."""
    t, q_u, q_f = inp.t, inp.q_u, inp.q_f
    j1, j2, delta = _unit(fit.j1), _unit(fit.j2), fit.delta
    if not alternatives or not bands_along_limb(j1, j2):
        return None
    out_now, mean_now = _range_and_flexion(t, q_u, q_f, delta, j1)

    def wins(out: float, mean: float) -> bool:
        if out_now >= MIN_OUTSIDE_S:
            return out <= OTHER_OUTSIDE_RATIO * out_now
        return out < MIN_OUTSIDE_S and mean <= mean_now - ALIKE_FLEXION_GAP_RAD

    scored = []
    for alpha, d in alternatives:
        out, mean = _range_and_flexion(t, q_u, q_f, d, _flexion_axis(alpha))
        if wins(out, mean):
            scored.append((out, mean, alpha, d))
    if not scored:
        return None
    _, _, alpha, d_alt = min(scored, key=lambda s: (s[0], s[1]))
    alt = _refine_from_twist(inp, alpha, d_alt, gap)
    j1a, j2a = _unit(alt.j1), _unit(alt.j2)
    if not bands_along_limb(j1a, j2a) or not wins(*_range_and_flexion(t, q_u, q_f, alt.delta, j1a)):
        return None
    if _gyro_cost(alt, inp) > _gyro_cost(fit, inp) + MIN_ALPHA_GAP:
        return None  # refined, it fits the gyroscopes worse than the data allow: not alike after all
    return alt


def _gyro_cost(fit: _TwistFit, inp: _FitInputs) -> float:
    """The twist search's measure of a refined fit (:func:`_refine_from_twist`): the sum of capped
    squared normalised gyroscope residuals over the inflation (a chi-square)."""
    r, _ = em.evaluate(fit.coef, fit.delta)
    return float(np.sum(np.minimum((r[:, 0] / inp.sig[:, 0]) ** 2, GRID_CAP))) / inp.inflation


def _fit(t, q_u, q_f, gyr_u, gyr_f, dt, axes: Elbow2DofAxes | None):
    """Axes (estimated when ``axes`` is None) and the smoothed heading on the given samples.

    Estimated axes carry the flexion twist's uncertainty (:func:`_twist_std_at_fit`); the last smoothing
    (and, with axes given, the only one) weighs the orientation residual with it
    (:func:`elbow2dof_model.orientation_sigma`)."""
    inflation = max(hm.CORRELATION_TIME_S / dt, 1.0)
    # both gyroscopes in the world (the forearm's uncorrected), the same in every round
    w_u, p = qrotate(q_u, gyr_u), qrotate(q_f, gyr_f)
    sig = em.sigmas(gyr_u, gyr_f)
    moving = (row_norm(gyr_u) > MOVING_RATE_RAD_S) | (row_norm(gyr_f) > MOVING_RATE_RAD_S)
    n_moving = int(moving.sum())
    moving_s = n_moving * dt
    rest = hm.rest_mask(t, gyr_u, gyr_f)
    t_knots = _knots(t)
    if axes is None:
        alpha, delta, gap, alternatives = _twist_search(t, q_u, q_f, w_u, p, sig, inflation)
        inp = _FitInputs(t, q_u, q_f, gyr_u, gyr_f, w_u, p, sig, inflation, rest, t_knots)
        fit = _refine_from_twist(inp, alpha, delta, gap)
        if not gap >= MIN_ALPHA_GAP:
            fit = _alike_twist_alternative(inp, fit, alternatives, gap) or fit
        j1, j2, c_axes, coef, q2, knots, delta, wts, twist_std = fit
    else:
        j1, j2 = _unit(axes.flexion_upper), _unit(axes.pronation_forearm)
        c_axes, gap = float(axes.carrying_cos), axes.twist_gap
        twist_std = axes.twist_std_rad
        q2 = qrotate(q_f, j2)
        coef = em.coefficients(qrotate(q_u, j1), q2, w_u, p, c_axes)
        delta = _grid_delta_path(
            t, coef, _with_orientation_sigma(sig, q_u, q2, j1, twist_std, None), inflation
        )
        knots = np.interp(t_knots, t, delta)
        sig_r = _with_orientation_sigma(sig, q_u, q2, j1, twist_std, delta)
        knots, delta, wts = em.smooth_heading(t, coef, sig_r, knots, KNOT_S, inflation, rest=rest)
    if n_moving < 2:
        # no motion, no information on the heading: the one that bends the elbow least, as the online
        # filter's start heading (with the grid's flat costs the fit's is whichever bin came first)
        delta = np.full(len(t), least_flexion_heading(q_u, q_f))
        knots = np.full(len(t_knots), delta[0])
    r, _ = em.evaluate(coef, delta)
    rel = row_norm(qrotate(qmult(heading_quat(delta), q_f), gyr_f) - w_u)
    if n_moving >= 2:
        rms_rel = max(float(np.sqrt(np.mean(rel[moving] ** 2))), 1e-9)
        quality = float(np.clip(1 - np.sqrt(np.mean(r[moving, 0] ** 2)) / rms_rel, 0, 1))
    else:
        quality = 0.0
    problems = []
    if moving_s < MIN_MOVING_S:
        problems.append(f"only {moving_s:.1f} s of motion (need {MIN_MOVING_S:.0f} s)")
    if not gap >= MIN_ALPHA_GAP:
        problems.append(
            f"motion did not identify the flexion axis (twist gap {gap:.1f} < {MIN_ALPHA_GAP}):"
            " bend the elbow while moving the upper arm in several directions"
        )
    if quality < MIN_QUALITY:
        problems.append(f"poor 2-DoF fit (quality {quality:.2f} < {MIN_QUALITY})")
    excited = moving_s >= MIN_MOVING_S and gap >= MIN_ALPHA_GAP
    out_axes = Elbow2DofAxes(
        j1, j2, c_axes, quality, bool(excited), "; ".join(problems) or "ok", gap, float(twist_std)
    )
    return out_axes, delta, wts, (t_knots, knots)


def _with_orientation_sigma(sig, q_u, q2, j1, twist_std: float, delta) -> FloatArray:
    """``sig`` (N, 2) with the orientation residual's sigma for a flexion twist uncertain by
    ``twist_std`` (rad) at heading ``delta`` (N,; None: the bound over headings); ``q2 = R_wf j2``
    (N, 3, uncorrected forearm). ``sig`` itself where the twist is taken as exact."""
    if twist_std == 0:
        return sig
    out = sig.copy()
    a_twist = qrotate(q_u, np.cross(_BAND_X, j1))
    out[:, 1] = em.orientation_sigma(em.twist_sensitivity(a_twist, q2, delta), twist_std)
    return out


def _twist_std_at_fit(t, q_u, q2, w_u, p, sig, inflation, rest, j1, coef, knots, delta, wts) -> float:
    """Standard deviation (rad) of the fitted flexion axis' twist, the heading held at the fit's.

    The search's gap (``twist_gap``) sees the gyroscopes alone; the orientation residual also ties the
    twist where the elbow flexes (only the right axis keeps ``a1 . a2`` constant). Here the flexion
    axis is turned :data:`elbow2dof_model.TWIST_SPAN_RAD` either way about the upper band's x, the
    carrying cosine re-fitted at the fitted heading (``knots``), and the rise of the robust cost
    (:func:`elbow2dof_model.heading_cost`: both residuals and the drift prior) gives the std
    (:func:`elbow2dof_model.twist_std_rad`). ``coef``, ``knots``, ``delta``: the fit's (``q2 = R_wf j2``,
    uncorrected). Holding the heading leaves out the trade-off between
    twist and heading (a hanging upper arm, planar motion): counted in (the heading re-fitted from the
    grid for each turn) it took the orientation residual's weight where planar motion needs it to tie
    the heading (docs/accuracy.md, "Round 12").
    """
    a2 = hm.rotate_heading(q2, delta)  # the forearm's axis, heading-corrected
    P = hm.smoothness_prior(t, KNOT_S, len(knots), rest)  # the same for the three costs
    costs = [em.heading_cost(t, coef, sig, knots, KNOT_S, inflation, rest, P)]
    for turn in (-em.TWIST_SPAN_RAD, em.TWIST_SPAN_RAD):
        a1 = qrotate(q_u, qrotate(quat_from_axis_angle(_BAND_X, turn), j1))
        c = float(_weighted_median(np.sum(a1 * a2, axis=1), wts))
        coef_turned = em.coefficients(a1, q2, w_u, p, c)
        costs.append(em.heading_cost(t, coef_turned, sig, knots, KNOT_S, inflation, rest, P))
    return em.twist_std_rad(min(costs[1], costs[2]) - costs[0])


def _weighted_median(v: FloatArray, w: FloatArray) -> float:
    order = np.argsort(v)
    cw = np.cumsum(w[order])
    return float(v[order][np.searchsorted(cw, 0.5 * cw[-1])])


def decimation_stride(t: FloatArray, rate_hz: float, step_s: float | None = None) -> int:
    """Sample step that brings ``t``'s rate down to at most about ``rate_hz`` (1 for a single sample).

    ``step_s``: :func:`median_step` of ``t`` when the caller already has it (computed here otherwise).
    """
    if len(t) <= 1:
        return 1
    step = median_step(t) if step_s is None else step_s
    return max(1, round(1.0 / (rate_hz * step)))


def _fit_indices(
    t: FloatArray, gyr_u: FloatArray, gyr_f: FloatArray, step_s: float | None = None
) -> NDArray[np.intp]:
    """Bounded, informative indices for the axis search (O(N) vectorised, the search then O(1)).

    All samples decimated to :data:`FIT_RATE_HZ`; beyond :data:`MAX_FIT_SAMPLES` of them, whole
    :data:`WINDOW_S` windows: the recording is cut into as many equal stretches as windows fit, and
    each contributes its most excited window (largest sum of both sensors' capped rates), so the
    samples are spread over the recording and the heading stays continuous inside each window.
    ``step_s``: :func:`median_step` of ``t`` when known.
    """
    stride = decimation_stride(t, FIT_RATE_HZ, step_s)
    idx = np.arange(0, len(t), stride)
    if len(idx) <= MAX_FIT_SAMPLES:
        return idx
    # the decimated samples as strided views (the same values as gathered at idx, without the copies)
    _, bounds = _windows(t[::stride])
    rate = np.minimum(row_norm(gyr_u[::stride]), EXCITATION_CAP_RAD_S) + np.minimum(
        row_norm(gyr_f[::stride]), EXCITATION_CAP_RAD_S
    )
    score = np.add.reduceat(rate, bounds[:-1])
    per_window = max(1, int(np.median(np.diff(bounds))))
    groups = np.array_split(np.arange(len(score)), max(1, MAX_FIT_SAMPLES // per_window))
    chosen = [g[int(np.argmax(score[g]))] for g in groups if len(g)]
    return np.concatenate([idx[bounds[k] : bounds[k + 1]] for k in chosen])


def estimate_elbow_axes_2dof(
    t: ArrayLike,
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    gyr_upper: ArrayLike,
    gyr_forearm: ArrayLike,
    acc_upper: ArrayLike | None = None,
    acc_forearm: ArrayLike | None = None,
) -> Elbow2DofAxes:
    """Flexion and pronation axes from natural motion (see the package docstring).

    ``acc_*`` are accepted for interface symmetry and unused (gyro residuals are robust to the
    bands' soft-tissue accelerations). The relative heading is estimated jointly and discarded.
    """
    return _estimate_axes(*_inputs(t, q_world_from_upper, q_world_from_forearm, gyr_upper, gyr_forearm))


def _estimate_axes(t, q_u, q_f, gyr_u, gyr_f, step_s: float | None = None) -> Elbow2DofAxes:
    """:func:`estimate_elbow_axes_2dof` on checked arrays (``step_s``: :func:`median_step` of ``t`` when
    known)."""
    idx = _fit_indices(t, gyr_u, gyr_f, step_s)
    if len(idx) > 1:
        dt_fit = median_step(t[idx])
    else:
        dt_fit = median_step(t) if step_s is None else step_s
    axes, _, _, _ = _fit(t[idx], q_u[idx], q_f[idx], gyr_u[idx], gyr_f[idx], dt_fit, None)
    return axes


def _inputs(t, q_u, q_f, gyr_u, gyr_f):
    t = _check_time(t)
    n = len(t)
    return (
        t,
        _check("q_world_from_upper", q_u, n, 4),
        _check("q_world_from_forearm", q_f, n, 4),
        _check("gyr_upper", gyr_u, n, 3),
        _check("gyr_forearm", gyr_f, n, 3),
    )
