"""The 2-DoF elbow (flexion + pronation): axis estimation and magnetometer-free heading correction.

Conventions: ``q_world_from_<sensor>`` scalar first ``(N, 4)`` (world z up, each sensor's heading
drifting on its own), gyroscopes ``(N, 3)`` rad/s in each sensor frame, time ``(N,)`` s. The result
is a heading offset ``delta`` (rad) applied to the forearm in the world frame:

    ``q_world_from_forearm_corr = heading_quat(delta) * q_world_from_forearm``

The joint: flexion about ``flexion_upper`` (fixed in the upper band frame, the humerus Z axis),
pronation about ``pronation_forearm`` (fixed in the forearm band frame, the forearm Y axis), the two
axes at a constant angle (cosine ``carrying_cos``). Residuals and their noise model are in
:mod:`armtrack.kinematics.elbow2dof_model` (relative angular velocity in the plane of the axes; constant
angle between the axes), the drift model in :mod:`armtrack.kinematics.heading_model`.

**Axes** (:func:`estimate_elbow_axes_2dof`): priors from how a band sits — its x axis is along its
segment, so the pronation axis is close to the forearm band's ``±x`` and the flexion axis is
perpendicular to the upper band's ``x``; only its twist ``alpha`` about x is unknown. A global grid
over ``alpha`` (5 deg) and over the heading offset per 5 s window (5 deg, Viterbi path with the drift
model) finds the start; wrong guesses cannot trap it. Then alternating refinement: both axes by a
weighted eigen-problem of the (linear-in-the-axis) gyro residual with a prior on their tilt, the
carrying cosine by a weighted median, the heading by the robust smoother. The gyro residual does not
depend on the axes' signs; :func:`estimate_elbow_axes_2dof` leaves the ISB signs to calibration.

**The flexion twist's uncertainty.** The orientation residual assumes axes right to 3 deg. Where the
elbow barely flexes (raising a straight arm) the motion does not identify the twist, yet ``a1 . a2``
still moves with the few degrees of flexion the gyroscopes cannot see, and a heading fitted to it with
a wrong axis was 20-40 deg off. Each fit therefore weighs the orientation residual with the twist's
standard deviation (:func:`elbow2dof_model.orientation_sigma`): during the refinement the one the
search's gyro-only gap implies; for the result the one the whole fit implies with the heading held at
the fitted one (:func:`_twist_std_at_fit`: the axis turned 20 deg either way, the carrying cosine
re-fitted, the rise of the cost), kept in ``Elbow2DofAxes.twist_std_rad`` for the online filter and
later fits with these axes (0 for axes given from outside, taken as they are). Where the elbow flexes,
the residual ties the twist itself and keeps its weight.

The search sees a bounded, informative subsample (the most excited 5 s window of each stretch of a long
recording), and the twist is chosen with a weak prior on the relative heading
(:data:`DELTA_PRIOR_STD_RAD`) about the heading that bends the elbow least over those samples, which
only decides between twists the data cannot separate. Where those
are two separate solutions (a still upper arm: the heading turned so that the forearm's axis of
rotation stays across the upper band's x), the elbow's range of motion and, failing it, the smaller
mean flexion choose instead (:func:`_alike_twist_alternative`).

**Offline** (:func:`correct_heading_elbow_offline`): the same, or with given axes a grid + Viterbi over
the heading only, then robust Gauss-Newton over a piecewise-linear ``delta`` (knots 0.5 s, samples
decimated to 5 Hz) with the drift model as a banded smoothness prior (rests, with no information,
hold the estimate), evaluated at every sample by interpolation. A recording of two minutes or more is
first searched for a band that slid round the arm (:func:`slide_splits`: the flexion axis' twist per
minute); the parts before and after a move are corrected on their own (``axes_moves``).

**Online** (:class:`OnlineElbowHeadingCorrector`): an extended Kalman filter on ``[delta, rate]`` with
the same residuals (Huber-gated, plain floats per sample). Axes (and a fresh heading) come from the
batch estimator (same prior) run on a buffer of the samples decimated to 25 Hz, after 1.5, 3, 6, 12,
24, 48, 96 s of motion and then every :data:`ONLINE_REPEAT_S` (15 s) of motion. The buffer holds the
last :data:`ONLINE_WINDOW_S` (60 s, 1500 samples; one re-estimate takes ~20 ms), so the cost per
sample is O(1) amortised, and so the axes follow a band that slides round the arm during a long
session (within about half a window of motion: the robust fit sides with the majority of the
window). A re-fit whose window did not identify the axes (a long rest, motion that never turns the
forearm) keeps the axes it has, unless they leave far more of the window's relative rate unexplained
than the re-fit does (:data:`KEEP_UNEXPLAINED_RATIO`: then the data contradict them). Each fit, offline
and online, is checked against its mirror twin (``delta + pi``, the carrying cosine negated), which
fits the gyroscopes as well in planar motion, by the elbow's range of motion and the joint centre's
acceleration (:mod:`armtrack.kinematics.elbow_twin`); online, a re-fit those tests leave undecided
keeps the side the running heading is on (:meth:`OnlineElbowHeadingCorrector._resolve_twin`). Where
there is no running heading (offline, and online before the correction starts) an undecided fit takes
the side that bends the elbow less (:func:`armtrack.kinematics.elbow_range.flexion_prior`), not the
heading prior's, which with the bands at any twist on the arm is a coin. Until the first estimate the
output carries only a start heading, the one that bends the elbow least over the samples so far
(:class:`armtrack.kinematics.elbow_range.LeastFlexionHeading`,
:attr:`OnlineElbowHeadingCorrector.start_heading_rad`): the 6D headings' difference is wherever the
two filters started.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.arrays import check_series as _check
from armtrack.core.arrays import floor_quotient, map_rows, median_step, row_norm
from armtrack.core.quat import heading_quat, qconj, qmult, qrotate, quat_from_axis_angle, turn_heading
from armtrack.estimation.vqf_estimator import offline_orientation
from armtrack.kinematics import elbow2dof_model as em
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.elbow_range import (
    MIN_OUTSIDE_S,
    OTHER_OUTSIDE_RATIO,
    LeastFlexionHeading,
    bands_along_limb,
    flexion_prior,
    least_flexion_heading,
    mean_flexion,
    outside_fraction,
    signed_flexion_rad,
)
from armtrack.kinematics.elbow_twin import hypothesis_costs
from armtrack.kinematics.online_stage import OnlineStage, check_sample

FloatArray = NDArray[np.float64]
#: Both accelerometers' specific forces (m/s^2), ``(acc_upper, acc_forearm)``, each ``(N, 3)``.
Accelerations = tuple[FloatArray, FloatArray]
_NO_ACC = np.full(6, np.nan)
#: The band's long axis in its own frame (the flexion axis' twist is about the upper band's).
_BAND_X = np.array([1.0, 0.0, 0.0])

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
#: Target rate (Hz) of the samples entering the final heading smoother: its knots are
#: :data:`KNOT_S` apart and each sample's variance is inflated by the correlation time over its period,
#: so decimating loses no information the model uses; the result is interpolated to all samples.
SMOOTH_RATE_HZ = 5.0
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

#: Offline, blocks (s) whose flexion-axis twist is searched on their own to find a band that slid
#: round the arm (as the online re-fit window: a minute of natural motion identifies the twist).
SLIDE_BLOCK_S = 60.0
#: Offline, the shortest part (s) a recording is split into at a slide (enough motion to fit its axes).
MIN_PART_S = 30.0
#: The smaller-flexion tie-break looks at at most this many samples, spread over the recording.
PRIOR_SAMPLES = 6000
#: Online, an undecided re-fit keeps the running side when it lands at least this much nearer to the
#: running heading or to its half-turn (rad; from 90 deg). Nearer to 90 deg both are as far, the
#: running heading is no evidence (early re-fits with wrong axes leave it 80-90 deg off), and the
#: smaller-flexion tie-break decides where it can.
RUNNING_SIDE_CLEAR_RAD = float(np.deg2rad(30.0))
#: An alike twist (:func:`_alike_twist_alternative`) replaces the pick where, the range deciding
#: neither, it bends the elbow this much less on average (rad): twice the ~5 deg a band's tilt on the
#: limb moves a mean flexion by. Smaller than the twins' gap (``elbow_range.PRIOR_FLEXION_GAP_RAD``),
#: which leaves the twin alone where the upper arm is raised less than 10 deg (there the two bend the
#: elbow alike by construction); two alike twists are separate solutions with no such tie.
ALIKE_FLEXION_GAP_RAD = float(np.deg2rad(10.0))

ONLINE_SCHEDULE_S = (1.5, 3.0, 6.0, 12.0, 24.0, 48.0, 96.0)
#: Online, a re-fit whose window does not identify the axes keeps the ones in use unless their
#: unexplained relative rate (``1 - quality``) is, squared, more than this times the re-fit's: the
#: variance ratio by which :mod:`joint_model` prefers one joint model to another.
KEEP_UNEXPLAINED_RATIO = 2.0
#: After the schedule, seconds of motion between re-fits (one costs ~20 ms on the window).
ONLINE_REPEAT_S = 15.0
#: Seconds of the most recent samples (at :data:`FIT_RATE_HZ`) a re-fit sees: a minute of natural
#: motion identifies both axes (the schedule's first fits use less), and a band that slid is
#: followed within about half of it.
ONLINE_WINDOW_S = 60.0


@dataclass
class Elbow2DofAxes:
    """Flexion axis (upper sensor frame), pronation axis (forearm sensor frame), unit vectors.

    ``carrying_cos`` is the constant cosine of the angle between their world directions;
    ``quality`` in [0, 1] is ``1 - rms(gyro residual) / rms(relative rate)`` on the moving samples;
    ``excited`` whether the motion identified the axes (enough motion, a unique twist), with the
    reason in ``message``. ``twist_gap`` is the chi-square gap of the twist search (gyroscopes
    alone), ``twist_std_rad`` the flexion axis' twist uncertainty from the whole fit, the heading held
    (:func:`_twist_std_at_fit`; 0: axes taken as exact, as for axes given from outside). It weighs
    the orientation residual; it is not the axis' accuracy: conditional on the fitted heading, it
    does not see the twist/heading trade-off of a hanging upper arm (there it can be ~1 deg with the
    twist 60 deg off), which ``excited`` and ``message`` report.
    """

    flexion_upper: FloatArray
    pronation_forearm: FloatArray
    carrying_cos: float
    quality: float
    excited: bool
    message: str
    twist_gap: float = float("nan")
    twist_std_rad: float = 0.0


@dataclass
class ElbowHeadingCorrection:
    """Result of :func:`correct_heading_elbow_offline`.

    ``q_world_from_forearm`` (N, 4) corrected forearm orientation, ``delta_rad`` (N,) heading applied,
    ``axes`` used, ``weight`` (N,) robust weight of each sample's constraints (0 rejected .. 1 trusted).
    ``axes_moves``: where the flexion axis moved in the upper band's frame (a band slid round the arm),
    ``(s since the first sample, deg)``; the recording was then corrected in parts, each with its own
    axes, and ``axes`` are those of the longest part whose axes are identified (else the longest).
    """

    q_world_from_forearm: FloatArray
    delta_rad: FloatArray
    axes: Elbow2DofAxes
    weight: FloatArray
    axes_moves: list[tuple[float, float]] = field(default_factory=list)
    carrying_cos: float = field(init=False)

    def __post_init__(self) -> None:
        self.carrying_cos = self.axes.carrying_cos


@dataclass(frozen=True)
class DecimatedSamples:
    """Every ``stride``-th sample of a recording from the first (checked arrays): the samples the
    heading is smoothed on (:data:`SMOOTH_RATE_HZ`), gathered once for the band-slide search and the
    correction that follows it. Shapes as :func:`correct_heading_elbow_offline`'s, ``len(t)`` rows."""

    stride: int
    t: FloatArray
    q_u: FloatArray
    q_f: FloatArray
    gyr_u: FloatArray
    gyr_f: FloatArray

    @classmethod
    def of(cls, stride: int, t, q_u, q_f, gyr_u, gyr_f) -> DecimatedSamples:
        """The samples ``0, stride, 2 stride, ...`` of the given arrays."""
        idx = np.arange(0, len(t), stride)
        return cls(stride, *(np.take(a, idx, axis=0) for a in (t, q_u, q_f, gyr_u, gyr_f)))


def _check_time(t: ArrayLike) -> FloatArray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise ValueError(f"t must be 1-D with at least 2 samples, got shape {t.shape}")
    bad = np.diff(t) <= 0
    if bad.any():
        raise ValueError(f"t must increase strictly (sample {int(np.argmax(bad)) + 1})")
    return t


def _unit(v: ArrayLike) -> FloatArray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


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


def _window_forms(sub: DecimatedSamples):
    """Per :data:`WINDOW_S` window, the gyro residual's cost as a function of twist and heading.

    On the samples decimated to :data:`SMOOTH_RATE_HZ`, the residual of the flexion-axis twist
    ``alpha`` about the upper band's x and heading ``delta`` is ``u(delta) . (cos alpha c_y + sin alpha
    c_z)`` with ``u = (cos delta, sin delta, 1)`` (as :func:`_twist_search`, uncapped), so a window's
    cost is ``u^T M(alpha) u`` with ``M = cos^2 Syy + sin^2 Szz + cos sin Syz`` from three 3x3 sums.
    Returns ``(window start times (W,), syy, szz, syz (W, 3, 3))``, normalised by the noise model
    (variances inflated by the correlation time). ``sub``: the samples decimated to
    :data:`SMOOTH_RATE_HZ`.
    """
    t, q_u, q_f, gyr_u, gyr_f = sub.t, sub.q_u, sub.q_f, sub.gyr_u, sub.gyr_f
    dt = median_step(t)
    scale = 1.0 / math.sqrt(max(hm.CORRELATION_TIME_S / dt, 1.0))
    inv = scale / em.sigmas(gyr_u, gyr_f)[:, 0:1]
    cy, cz = _twist_coefficients(q_u, q_f, qrotate(q_u, gyr_u), qrotate(q_f, gyr_f))
    cy, cz = cy * inv, cz * inv
    _, bounds = _windows(t)
    win = bounds[:-1]
    syy = np.add.reduceat(cy[:, :, None] * cy[:, None, :], win, axis=0)
    szz = np.add.reduceat(cz[:, :, None] * cz[:, None, :], win, axis=0)
    syz = np.add.reduceat(cy[:, :, None] * cz[:, None, :], win, axis=0)
    return t[win], syy, szz, syz + syz.transpose(0, 2, 1)


def _form_cost(syy, szz, syz, alpha: FloatArray, delta: FloatArray) -> FloatArray:
    """Window costs ``(W, len(alpha), len(delta))`` of :func:`_window_forms`'s quadratic forms."""
    ca, sa = np.cos(alpha)[None, :, None, None], np.sin(alpha)[None, :, None, None]
    m = ca * ca * syy[:, None] + sa * sa * szz[:, None] + ca * sa * syz[:, None]  # (W, A, 3, 3)
    u = np.stack([np.cos(delta), np.sin(delta), np.ones_like(delta)], axis=1)
    uu = (u[:, :, None] * u[:, None, :]).reshape(len(delta), 9)
    return m.reshape(len(m), len(alpha), 9) @ uu.T


def block_twists(t_win: FloatArray, wcost: FloatArray) -> tuple[NDArray[np.intp], FloatArray, FloatArray]:
    """The flexion axis' twist per :data:`SLIDE_BLOCK_S` block from window costs ``(W, ALPHA_BINS)``
    (minimised over the heading, which is free between windows; windows starting at ``t_win``).

    Returns ``(block of each window (W,), alpha per block (B,) rad in [0, pi) refined between grid
    bins, gap per block (B,))``, ``gap`` as :func:`_twist_search`'s (identified from
    :data:`MIN_ALPHA_GAP`).
    """
    agrid = _twist_grid()
    block = ((t_win - t_win[0]) // SLIDE_BLOCK_S).astype(np.intp)
    total = np.zeros((int(block[-1]) + 1, ALPHA_BINS))
    np.add.at(total, block, wcost)
    best = np.argmin(total, axis=1)
    rows = np.arange(len(total))
    # parabola through the best bin and its neighbours (the twist is periodic in pi)
    c0, cm, cp = total[rows, best], total[rows, (best - 1) % ALPHA_BINS], total[rows, (best + 1) % ALPHA_BINS]
    curv = cm + cp - 2 * c0
    shift = np.where(curv > 0, 0.5 * (cm - cp) / np.where(curv > 0, curv, 1.0), 0.0)
    alpha = (agrid[best] + np.clip(shift, -0.5, 0.5) * np.pi / ALPHA_BINS) % np.pi
    far = np.abs(hm.wrap(2 * (agrid[None, :] - agrid[best][:, None]))) / 2 >= np.deg2rad(20.0)
    gap = np.min(np.where(far, total, np.inf), axis=1) - c0
    return block, alpha, gap


def _twist_diff(a: float, b: float) -> float:
    """Angle (rad) between two twists (axes without sign: period pi)."""
    return abs(float(hm.wrap(2.0 * (a - b)))) / 2.0


def _twist_moves(block, alpha, gap, wcost) -> list[tuple[int, float]]:
    """Twist changes between identified blocks: ``[(window index of the split, angle rad)]``.

    A block further than :data:`heading_model.AXES_MOVED_RAD` from the current part's twist is a move
    when the next identified block is too (else it is one odd block, ignored); the new part's twist is
    that of both, or of the next alone when the first lies between (the slide happened inside it).
    The first part needs two identified blocks before anything can split from it (its first block
    could be the odd one). The split is the window boundary, from the part's last block to the end
    of the new part's first, that best separates the old twist from the new.
    """
    ident = [b for b in range(len(alpha)) if gap[b] >= MIN_ALPHA_GAP]
    agrid = _twist_grid()

    def circ_mean(blocks: list[int]) -> float:
        return float(np.angle(np.mean(np.exp(2j * alpha[blocks]))) / 2.0) % np.pi

    def nearest_bin(a: float) -> int:
        return int(np.argmin([_twist_diff(a, g) for g in agrid]))

    def far(b: int, ref: float) -> bool:
        return _twist_diff(alpha[b], ref) > hm.AXES_MOVED_RAD

    moves: list[tuple[int, float]] = []
    part = ident[:1]
    first_part = True
    k = 1
    while k < len(ident):
        ref = circ_mean(part)
        b = ident[k]
        if not far(b, ref):
            part.append(b)
            k += 1
            continue
        nxt = ident[k + 1] if k + 1 < len(ident) else None
        if nxt is None or not far(nxt, ref):
            k += 1  # one odd block (or the last one, which nothing confirms)
            continue
        if first_part and len(part) < 2:
            part = [b]  # the first block was the odd one
            k += 1
            continue
        new_blocks = [b, nxt] if not far(nxt, alpha[b]) else [nxt]
        new = circ_mean(new_blocks)
        w0 = int(np.flatnonzero(block == part[-1])[0])
        w1 = int(np.flatnonzero(block == new_blocks[0])[-1]) + 1
        a_old, a_new = nearest_bin(ref), nearest_bin(new)
        before = np.concatenate([[0.0], np.cumsum(wcost[w0:w1, a_old])])
        after = np.concatenate([np.cumsum(wcost[w0:w1, a_new][::-1])[::-1], [0.0]])
        s = w0 + int(np.argmin(before + after))
        if 0 < s < len(wcost):
            moves.append((s, _twist_diff(new, ref)))
        part = new_blocks
        first_part = False
        k = ident.index(new_blocks[-1]) + 1
    return moves


def slide_splits(
    t, q_u, q_f, gyr_u, gyr_f, step_s: float | None = None, *, decimated: DecimatedSamples | None = None
) -> list[tuple[float, float]]:
    """Where a band slid round the arm: ``[(time s, angle rad), ...]`` (checked arrays).

    The flexion axis' twist in the upper band's frame per :data:`SLIDE_BLOCK_S` block
    (:func:`block_twists`, from :func:`_window_forms`): identified blocks in order, a block further
    than :data:`heading_model.AXES_MOVED_RAD` from the current part's twist (circular mean of its
    blocks) starts a new part when the next identified block confirms it (one odd block is ignored),
    split at the window boundary between them that best separates the old twist from the new. Not
    seen: a slide of the forearm band about its own axis (the pronation axis is that axis), and one
    while the twist is not identified (an upper arm hanging still: the band's turn is then a heading
    step, and splitting there does not help, since each part's twist is as unknown). ``step_s``:
    :func:`median_step` of ``t`` when known; ``decimated``: the samples decimated to
    :data:`SMOOTH_RATE_HZ` (:func:`decimation_stride`) when the caller has them (gathered here otherwise).
    """
    if decimated is None:
        decimated = DecimatedSamples.of(
            decimation_stride(t, SMOOTH_RATE_HZ, step_s), t, q_u, q_f, gyr_u, gyr_f
        )
    t_win, syy, szz, syz = _window_forms(decimated)
    if len(t_win) < 2:
        return []
    wcost = _form_cost(syy, szz, syz, _twist_grid(), np.linspace(-np.pi, np.pi, DELTA_BINS, endpoint=False))
    wcost = wcost.min(axis=2)
    block, alpha, gap = block_twists(t_win, wcost)
    return [(float(t_win[w]), ang) for w, ang in _twist_moves(block, alpha, gap, wcost)]


def estimate_elbow_axes_2dof(
    t: ArrayLike,
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    gyr_upper: ArrayLike,
    gyr_forearm: ArrayLike,
    acc_upper: ArrayLike | None = None,
    acc_forearm: ArrayLike | None = None,
) -> Elbow2DofAxes:
    """Flexion and pronation axes from natural motion (see module docstring).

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


def correct_heading_elbow_offline(
    t: ArrayLike,
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    gyr_upper: ArrayLike,
    gyr_forearm: ArrayLike,
    acc_upper: ArrayLike | None = None,
    acc_forearm: ArrayLike | None = None,
    axes: Elbow2DofAxes | None = None,
    *,
    step_s: float | None = None,
) -> ElbowHeadingCorrection:
    """Correct the forearm's heading over a whole recording with the 2-DoF elbow (non-causal).

    Shapes: ``t`` (N,) s, ``q_*`` (N, 4), ``gyr_*`` (N, 3) rad/s. ``axes`` None: estimated from the
    motion (on a bounded, informative subsample, :func:`estimate_elbow_axes_2dof`). The heading is then
    smoothed on the samples decimated to :data:`SMOOTH_RATE_HZ` and its piecewise-linear knots are
    evaluated at every sample; ``weight`` of a sample is that of the last smoothed sample before it.
    With ``axes`` None and at least two :data:`SLIDE_BLOCK_S` blocks, a band that slid round the arm
    (:func:`slide_splits`) splits the recording into parts corrected on their own (``axes_moves``).
    Cost: a few vectorised passes over the N samples plus work bounded per knot. ``step_s``:
    :func:`median_step` of ``t`` when the caller has it (computed once here otherwise).
    """
    t, q_u, q_f, gyr_u, gyr_f = _inputs(t, q_world_from_upper, q_world_from_forearm, gyr_upper, gyr_forearm)
    acc = _accelerations(len(t), acc_upper, acc_forearm)
    step = median_step(t) if step_s is None else step_s
    if axes is None and t[-1] - t[0] >= 2 * SLIDE_BLOCK_S:
        # the 5 Hz samples, gathered once for the search and, when it finds no slide, the correction
        sub = DecimatedSamples.of(decimation_stride(t, SMOOTH_RATE_HZ, step), t, q_u, q_f, gyr_u, gyr_f)
        splits = slide_splits(t, q_u, q_f, gyr_u, gyr_f, step, decimated=sub)
        if splits:
            return _correct_in_parts(t, q_u, q_f, gyr_u, gyr_f, [ts for ts, _ in splits], acc, step)
        return _correct_offline(t, q_u, q_f, gyr_u, gyr_f, axes, acc, step, sub)
    return _correct_offline(t, q_u, q_f, gyr_u, gyr_f, axes, acc, step)


def _accelerations(n: int, acc_u: ArrayLike | None, acc_f: ArrayLike | None) -> Accelerations | None:
    """Both accelerometers, each checked ``(n, 3)`` (no joined copy), or None without them."""
    if acc_u is None or acc_f is None:
        return None
    return _check("acc_upper", acc_u, n, 3), _check("acc_forearm", acc_f, n, 3)


def _correct_in_parts(
    t,
    q_u,
    q_f,
    gyr_u,
    gyr_f,
    split_s: list[float],
    acc: Accelerations | None = None,
    step_s: float | None = None,
) -> ElbowHeadingCorrection:
    """:func:`_correct_offline` on each part between the ``split_s`` times (s), joined.

    A split closer than :data:`MIN_PART_S` to the start, the end or the split before it is dropped
    (too little motion to fit a part's axes). The moves reported are the angles between consecutive
    parts' fitted flexion axes; ``axes`` are those of the longest part whose axes are identified
    (else of the longest part). ``step_s``: :func:`median_step` of the whole ``t`` when known (each
    part has its own).
    """
    cuts = [0]
    for ts in split_s:
        c = int(np.searchsorted(t, ts))
        if t[c] - t[cuts[-1]] >= MIN_PART_S and t[-1] - t[c] >= MIN_PART_S:
            cuts.append(c)
    cuts.append(len(t))
    if len(cuts) == 2:
        return _correct_offline(t, q_u, q_f, gyr_u, gyr_f, None, acc, step_s)
    parts = [
        _correct_offline(
            t[a:b],
            q_u[a:b],
            q_f[a:b],
            gyr_u[a:b],
            gyr_f[a:b],
            None,
            None if acc is None else (acc[0][a:b], acc[1][a:b]),
        )
        for a, b in itertools.pairwise(cuts)
    ]
    length = np.diff(cuts)
    excited = [p.axes.excited for p in parts]
    pick = int(np.argmax(np.where(excited, length, -1))) if any(excited) else int(np.argmax(length))
    moves = [
        (
            float(t[c] - t[0]),
            float(np.rad2deg(hm.axis_angle_signless(a.axes.flexion_upper, b.axes.flexion_upper))),
        )
        for c, (a, b) in zip(cuts[1:-1], itertools.pairwise(parts), strict=True)
    ]
    return ElbowHeadingCorrection(
        np.concatenate([p.q_world_from_forearm for p in parts]),
        np.concatenate([p.delta_rad for p in parts]),
        parts[pick].axes,
        np.concatenate([p.weight for p in parts]),
        moves,
    )


def _correct_offline(
    t,
    q_u,
    q_f,
    gyr_u,
    gyr_f,
    axes: Elbow2DofAxes | None,
    acc: Accelerations | None = None,
    step_s: float | None = None,
    decimated: DecimatedSamples | None = None,
) -> ElbowHeadingCorrection:
    """One set of axes for the whole of ``t`` (checked arrays); with the accelerometers (``acc``,
    upper and forearm) the mirror twin is resolved (:mod:`armtrack.kinematics.elbow_twin`).
    ``step_s``: :func:`median_step` of ``t`` when known; ``decimated``: the samples decimated to
    :data:`SMOOTH_RATE_HZ` (:func:`decimation_stride`) when the caller has them (used when they are
    the ones smoothed here: at least two)."""
    if step_s is None:
        step_s = median_step(t)
    if axes is None:
        axes = _estimate_axes(t, q_u, q_f, gyr_u, gyr_f, step_s)
    stride = decimation_stride(t, SMOOTH_RATE_HZ, step_s)
    if len(t) <= stride:  # fewer than two smoothed samples: smooth them all
        stride = 1
    sub = decimated
    if sub is None or sub.stride != stride:
        sub = DecimatedSamples.of(stride, t, q_u, q_f, gyr_u, gyr_f)
    dt_s = median_step(sub.t)
    _, _, wts_s, (t_knots, knots) = _fit(sub.t, sub.q_u, sub.q_f, sub.gyr_u, sub.gyr_f, dt_s, axes)
    delta = np.interp(t, t_knots, knots)
    # the weight of the last smoothed sample at or before each sample (``t`` increases strictly, so
    # sample i follows smoothed sample i // stride)
    wts = np.repeat(wts_s, stride)[: len(t)]
    used = replace(axes)
    if acc is not None:
        delta, used = _resolve_twin(t, q_u, q_f, gyr_u, gyr_f, acc, delta, used)
    return ElbowHeadingCorrection(map_rows(turn_heading, q_f, delta), delta, used, wts)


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


def _rot(q: list[float], v: list[float]) -> tuple[float, float, float]:
    """``q v q*`` for one unit quaternion ``[w, x, y, z]`` and 3-vector (plain floats, per-sample path)."""
    w, x, y, z = q
    vx, vy, vz = v
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + y * tz - z * ty,
        vy + w * ty + z * tx - x * tz,
        vz + w * tz + x * ty - y * tx,
    )


def _sample_coefficients(q_u, q_f, g_u, g_f, j1, j2, c_axes, j_twist=None):
    """One sample's ``[[A, B, C] of r_g, [A, B, C] of r_o]``, ``[sigma_g, sigma_o]`` and, with
    ``j_twist = x_band x j1``, the ``[A, B, C]`` of the orientation residual's twist sensitivity
    (``a_twist . Rz(delta) q``; None without ``j_twist``).

    Plain-float twin of :func:`elbow2dof_model.coefficients` / :func:`elbow2dof_model.sigmas` /
    :func:`elbow2dof_model.twist_sensitivity` for the online filter (tested equal).
    """
    a1 = _rot(q_u, j1)
    q = _rot(q_f, j2)
    wu = _rot(q_u, g_u)
    p = _rot(q_f, g_f)
    m = (q[1] * p[2] - q[2] * p[1], q[2] * p[0] - q[0] * p[2], q[0] * p[1] - q[1] * p[0])
    n = (a1[1] * wu[2] - a1[2] * wu[1], a1[2] * wu[0] - a1[0] * wu[2], a1[0] * wu[1] - a1[1] * wu[0])
    coef = (
        (
            a1[0] * m[0] + a1[1] * m[1] + n[0] * q[0] + n[1] * q[1],
            a1[1] * m[0] - a1[0] * m[1] + n[1] * q[0] - n[0] * q[1],
            a1[2] * m[2] + n[2] * q[2],
        ),
        (a1[0] * q[0] + a1[1] * q[1], a1[1] * q[0] - a1[0] * q[1], a1[2] * q[2] - c_axes),
    )
    rate = math.sqrt(g_u[0] ** 2 + g_u[1] ** 2 + g_u[2] ** 2) + math.sqrt(
        g_f[0] ** 2 + g_f[1] ** 2 + g_f[2] ** 2
    )
    twist = None
    if j_twist is not None:
        a = _rot(q_u, j_twist)
        twist = (a[0] * q[0] + a[1] * q[1], a[1] * q[0] - a[0] * q[1], a[2] * q[2])
    return coef, (em.GYRO_NOISE_RAD_S + em.AXIS_NOISE_RAD * rate, em.ORIENT_NOISE), twist


# ------------------------------------------------------------------------------------------------ online


class OnlineElbowHeadingCorrector(OnlineStage):
    """Causal 2-DoF heading correction, a streaming stage (see module docstring).

    ``update(q_u, q_f, gyr_u, gyr_f, acc_u, acc_f, dt_s)`` takes one sample of both sensors
    (``q_world_from_*`` (4,), rad/s, m/s^2; ``acc_*`` resolve each re-fit's mirror twin,
    :meth:`_resolve_twin`, and may be None) and returns the corrected
    ``q_world_from_forearm`` (4,); :meth:`process` does the same for ``(N, ·)`` arrays and returns
    ``(N, 4)``. :attr:`delta_rad` is the current heading offset, :attr:`axes` the current axes
    (None until the first estimate), :attr:`initialized` whether the correction has started,
    :attr:`fit_residual` how well the latest re-fit explains the motion it was fitted on
    (:func:`armtrack.kinematics.elbow2dof_model.normalised_residual` with its smoothed heading: ~1 or
    less where the 2-DoF model holds; nan before the first re-fit or without motion).
    """

    def __init__(self, dt_s: float, axes: Elbow2DofAxes | None = None) -> None:
        if not dt_s > 0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        self.dt_s = float(dt_s)
        self._given_axes = axes
        self.reset()

    @property
    def started_at_s(self) -> float | None:
        """Time (s since the first sample) at which the correction started; None while it has not."""
        return self._clock.started_at_s

    def reset(self) -> None:
        """Forget all state (axes given to the constructor are kept)."""
        self.axes: Elbow2DofAxes | None = self._given_axes
        self.initialized = False
        self.fit_residual = float("nan")
        self._clock = hm.StartClock()
        self.delta_rad = 0.0
        self._rate = 0.0
        self._P = (0.0, 0.0, 0.0)  # covariance of [delta, rate]: (var, cov, var)
        self._t = 0.0
        self._stride = max(1, round(1.0 / (FIT_RATE_HZ * self.dt_s)))
        self._count = 0
        self._buf: deque[tuple[float, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]] = deque(
            maxlen=max(10, round(ONLINE_WINDOW_S / (self._stride * self.dt_s)))
        )
        self._moving_s = 0.0
        self._next = 0
        self._rest = hm.RestTracker()
        self._next_s = ONLINE_SCHEDULE_S[0]
        self._axes_id: Elbow2DofAxes | None = None
        self._j1: list[float] = []
        self._j2: list[float] = []
        self._j_twist: list[float] | None = None
        self._twist_std = 0.0
        self._axes_watch = hm.AxesMoveWatch()
        self._start = LeastFlexionHeading()

    @property
    def start_heading_rad(self) -> float:
        """The heading applied before the correction starts (rad): the one that bends the elbow least
        over the samples so far (:class:`armtrack.kinematics.elbow_range.LeastFlexionHeading`), held
        from the first fit on."""
        return self._start.heading_rad

    @property
    def axes_moves(self) -> list[tuple[float, float]]:
        """Re-fits that moved the axes (a band moved on the limb): ``(s since the first sample, deg)``."""
        return self._axes_watch.moves

    # -- axes and a fresh heading from the (decimated, capped) history
    def _collect(self, q_u, q_f, gyr_u, gyr_f, acc_u, acc_f, dt) -> None:
        self._t += dt
        if max(math.sqrt(gyr_u @ gyr_u), math.sqrt(gyr_f @ gyr_f)) > MOVING_RATE_RAD_S:
            self._moving_s += dt
        if self._count % self._stride == 0:
            acc = _NO_ACC if acc_u is None or acc_f is None else np.concatenate([acc_u, acc_f]).astype(float)
            self._buf.append((self._t, q_u.copy(), q_f.copy(), gyr_u.copy(), gyr_f.copy(), acc))
        self._count += 1
        if self._moving_s < self._next_s or len(self._buf) < 10:
            return
        self._next += 1
        self._next_s = hm.refit_due_s(ONLINE_SCHEDULE_S, ONLINE_REPEAT_S, self._next)
        t = np.array([b[0] for b in self._buf])
        cols = [np.array([b[k] for b in self._buf]) for k in range(1, 5)]
        dt_fit = median_step(t)
        axes, delta, _, _ = _fit(t, *cols, dt_fit, self._given_axes)
        if self._given_axes is None and self.axes is not None and self.axes.excited and not axes.excited:
            # this window did not identify the axes (a long rest, no forearm rotation): keep ours,
            # unless they leave far more of its relative rate unexplained than its own fit does
            kept = _fit(t, *cols, dt_fit, self.axes)
            if (1.0 - kept[0].quality) ** 2 <= KEEP_UNEXPLAINED_RATIO * (1.0 - axes.quality) ** 2:
                axes, delta = kept[0], kept[1]
        acc = np.array([b[5] for b in self._buf])
        if np.isfinite(acc).all():
            delta, axes = self._resolve_twin(t, cols, acc, delta, axes)
        self.axes = axes  # given axes: the fit's copy (the mirror twin's carrying cosine, if it won)
        self.fit_residual = em.normalised_residual(
            cols[0],
            turn_heading(cols[1], delta),
            cols[2],
            cols[3],
            axes.flexion_upper,
            axes.pronation_forearm,
        )
        if self._given_axes is None and axes.excited and self._next >= len(ONLINE_SCHEDULE_S):
            # settled: watch for a band move
            self._axes_watch.observe(self._clock.elapsed_s or 0.0, axes.flexion_upper, axes.pronation_forearm)
        tail = t >= t[-1] - WINDOW_S
        rate = float(np.polyfit(t[tail] - t[-1], delta[tail], 1)[0]) if tail.sum() > 2 else 0.0
        # the buffer ends at this sample: continue from the smoothed heading and its slope
        d_end = float(delta[-1])
        self.delta_rad = d_end + 2 * np.pi * round((self.delta_rad - d_end) / (2 * np.pi))
        self._rate = rate
        self._P = (float(np.deg2rad(2.0)) ** 2, 0.0, hm.INITIAL_RATE_STD_RAD_S**2 / 4)
        self.initialized = True

    def _resolve_twin(self, t, cols, acc, delta, axes):
        """A re-fit or its mirror twin (:mod:`armtrack.kinematics.elbow_twin`), decided causally by the
        joint-centre test on the buffer (:func:`_twin_costs_causal`). Where the test does not decide,
        the side the running filter is on is kept: a re-fit that lands half a turn from the running
        heading has only the search's weak heading prior for that side, while the running heading
        carries the earlier re-fits' decisions and the filter's tracking since. Before the first
        correction (no running heading) an undecided re-fit takes the side that bends the elbow less
        (:func:`_flexion_prior`), and so does one that lands within
        :data:`RUNNING_SIDE_CLEAR_RAD` of 90 deg from the running heading (no evidence either way),
        where that tie-break decides."""
        costs = _twin_costs_causal(t, *cols, acc, delta, axes)
        if costs.twin_wins or costs.keep_wins:
            twin = costs.twin_wins
        elif not self.initialized:
            twin = _flexion_prior(cols[0], cols[1], delta, axes) < 0
        else:
            gap = hm.heading_gap_rad(float(delta[-1]), self.delta_rad)
            clear = abs(gap - 0.5 * np.pi) >= RUNNING_SIDE_CLEAR_RAD
            prior = 0 if clear else _flexion_prior(cols[0], cols[1], delta, axes)
            twin = prior < 0 if prior else gap > 0.5 * np.pi
        return _mirror(delta, axes) if twin else (delta, axes)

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
        g_u = np.asarray(gyr_upper, dtype=float)
        g_f = np.asarray(gyr_forearm, dtype=float)
        was = self.initialized
        check_sample(self._clock.samples, q_u, q_f, g_u, g_f, acc_upper, acc_forearm, dt)
        self._clock.tick(dt)
        event = self._rest.update(g_u, g_f, dt)
        if event and was:
            self._P, self._rate = hm.rest_transition(self._P, self._rate, event)
        if was:
            self._step(q_u, q_f, g_u, g_f, dt)
        else:
            self._start.update(q_u, q_f)
            self.delta_rad = self._start.heading_rad
        self._collect(q_u, q_f, g_u, g_f, acc_upper, acc_forearm, dt)
        self._clock.mark(self.initialized)
        h = 0.5 * self.delta_rad
        c, s = math.cos(h), math.sin(h)
        w, x, y, z = q_f.tolist()
        return np.array([c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w])

    def _step(self, q_u, q_f, g_u, g_f, dt) -> None:
        assert self.axes is not None
        if self._axes_id is not self.axes:
            self._j1 = _unit(self.axes.flexion_upper).tolist()
            self._j2 = _unit(self.axes.pronation_forearm).tolist()
            self._axes_id = self.axes
            self._twist_std = self.axes.twist_std_rad
            self._j_twist = np.cross(_BAND_X, self._j1).tolist() if self._twist_std > 0 else None
        self.delta_rad += self._rate * dt
        p00, p01, p11 = hm.predict_drift(self._P, dt, self._rest.at_rest)
        ax = self.axes
        coef, sig, twist = _sample_coefficients(
            q_u.tolist(),
            q_f.tolist(),
            g_u.tolist(),
            g_f.tolist(),
            self._j1,
            self._j2,
            ax.carrying_cos,
            self._j_twist,
        )
        inflation = max(hm.CORRELATION_TIME_S / dt, 1.0)
        c, s = math.cos(self.delta_rad), math.sin(self.delta_rad)
        if twist is not None:  # the axes' flexion twist is uncertain (module docstring)
            d = twist[0] * c + twist[1] * s + twist[2]
            sig = (sig[0], math.sqrt(sig[1] ** 2 + (d * self._twist_std) ** 2))
        for k in range(2):
            ck = coef[k]
            r = ck[0] * c + ck[1] * s + ck[2]
            hs = -ck[0] * s + ck[1] * c
            var = sig[k] * sig[k] * inflation
            u = abs(r) / math.sqrt(hs * hs * p00 + var)
            if u > hm.HUBER_K:
                var *= u / hm.HUBER_K
            S = hs * hs * p00 + var
            k0, k1 = p00 * hs / S, p01 * hs / S
            self.delta_rad -= k0 * r
            self._rate -= k1 * r
            p00, p01, p11 = p00 - k0 * hs * p00, p01 - k0 * hs * p01, p11 - k1 * hs * p01
            c, s = math.cos(self.delta_rad), math.sin(self.delta_rad)
        self._P = (p00, p01, p11)
