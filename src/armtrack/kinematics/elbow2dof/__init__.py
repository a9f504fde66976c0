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

**Modules.** :mod:`~armtrack.kinematics.elbow2dof.result` (the data types: :class:`Elbow2DofAxes`,
:class:`ElbowHeadingCorrection`, :class:`DecimatedSamples`; constants the stages share),
:mod:`~armtrack.kinematics.elbow2dof.fit` (the axes: the twist search, the refinement, one fit on
given samples, :func:`estimate_elbow_axes_2dof`), :mod:`~armtrack.kinematics.elbow2dof.slide` (a band
that slid round the arm, offline: :func:`slide_splits`), :mod:`~armtrack.kinematics.elbow2dof.offline`
(:func:`correct_heading_elbow_offline`), :mod:`~armtrack.kinematics.elbow2dof.mirror` (a fit or its
mirror twin, offline and online), :mod:`~armtrack.kinematics.elbow2dof.online`
(:class:`OnlineElbowHeadingCorrector`). This package re-exports their public names (and the private
ones that tests and docs name as ``elbow2dof.X``); a monkeypatch must set a name in the submodule that
looks it up (``online._fit``, ``offline.slide_splits``): rebinding it here changes nothing.
"""

from armtrack.kinematics.elbow2dof.fit import (
    ALIKE_FLEXION_GAP_RAD,
    ALPHA_BINS,
    AXIS_PRIOR_STD_RAD,
    DELTA_BINS,
    DELTA_PRIOR_STD_RAD,
    EXCITATION_CAP_RAD_S,
    FIT_RATE_HZ,
    GRID_BLOCK_SAMPLES,
    GRID_CAP,
    KNOT_S,
    MAX_FIT_SAMPLES,
    MIN_ALPHA_GAP,
    MIN_MOVING_S,
    MIN_QUALITY,
    MOVING_RATE_RAD_S,
    REFINE_ROUNDS,
    WINDOW_S,
    decimation_stride,
    estimate_elbow_axes_2dof,
)
from armtrack.kinematics.elbow2dof.fit import _alike_runs as _alike_runs
from armtrack.kinematics.elbow2dof.fit import _alike_twist_alternative as _alike_twist_alternative
from armtrack.kinematics.elbow2dof.fit import _fit as _fit
from armtrack.kinematics.elbow2dof.fit import _fit_indices as _fit_indices
from armtrack.kinematics.elbow2dof.fit import _twist_grid as _twist_grid
from armtrack.kinematics.elbow2dof.fit import _twist_search as _twist_search
from armtrack.kinematics.elbow2dof.fit import _twist_std_at_fit as _twist_std_at_fit
from armtrack.kinematics.elbow2dof.offline import MIN_PART_S, correct_heading_elbow_offline
from armtrack.kinematics.elbow2dof.online import (
    KEEP_UNEXPLAINED_RATIO,
    ONLINE_REPEAT_S,
    ONLINE_SCHEDULE_S,
    ONLINE_WINDOW_S,
    RUNNING_SIDE_CLEAR_RAD,
    OnlineElbowHeadingCorrector,
)
from armtrack.kinematics.elbow2dof.online import _sample_coefficients as _sample_coefficients
from armtrack.kinematics.elbow2dof.result import (
    PRIOR_SAMPLES,
    SMOOTH_RATE_HZ,
    DecimatedSamples,
    Elbow2DofAxes,
    ElbowHeadingCorrection,
)
from armtrack.kinematics.elbow2dof.slide import SLIDE_BLOCK_S, block_twists, slide_splits
from armtrack.kinematics.elbow2dof.slide import _twist_diff as _twist_diff
from armtrack.kinematics.elbow2dof.slide import _twist_moves as _twist_moves

__all__ = [
    "ALIKE_FLEXION_GAP_RAD",
    "ALPHA_BINS",
    "AXIS_PRIOR_STD_RAD",
    "DELTA_BINS",
    "DELTA_PRIOR_STD_RAD",
    "EXCITATION_CAP_RAD_S",
    "FIT_RATE_HZ",
    "GRID_BLOCK_SAMPLES",
    "GRID_CAP",
    "KEEP_UNEXPLAINED_RATIO",
    "KNOT_S",
    "MAX_FIT_SAMPLES",
    "MIN_ALPHA_GAP",
    "MIN_MOVING_S",
    "MIN_PART_S",
    "MIN_QUALITY",
    "MOVING_RATE_RAD_S",
    "ONLINE_REPEAT_S",
    "ONLINE_SCHEDULE_S",
    "ONLINE_WINDOW_S",
    "PRIOR_SAMPLES",
    "REFINE_ROUNDS",
    "RUNNING_SIDE_CLEAR_RAD",
    "SLIDE_BLOCK_S",
    "SMOOTH_RATE_HZ",
    "WINDOW_S",
    "DecimatedSamples",
    "Elbow2DofAxes",
    "ElbowHeadingCorrection",
    "OnlineElbowHeadingCorrector",
    "block_twists",
    "correct_heading_elbow_offline",
    "decimation_stride",
    "estimate_elbow_axes_2dof",
    "slide_splits",
]
