"""Which elbow model the recording identifies: the 2-DoF elbow, or its degenerate case, the hinge.

Conventions as :mod:`armtrack.kinematics.heading` / :mod:`armtrack.kinematics.elbow2dof`:
``q_world_from_*`` (N, 4) scalar first, rates rad/s, accelerations m/s^2, ``delta_rad`` the heading
(about world z) applied to the forearm sensor's orientation.

The 2-DoF elbow (flexion axis fixed in the upper band, pronation axis in the forearm band) needs a
motion that tells its flexion axis apart: when the forearm does not rotate about its own axis, the
2-DoF twist search is ambiguous by construction (every pronation axis fits a hinge), and a heading
taken from an arbitrary one of the candidates can be far off (OpenAXES circle-150, a robot hinge:
41 deg). The same motion is then exactly a hinge, which the 1-DoF model (one axis in both frames)
does identify. :func:`correct_heading_elbow_or_hinge` therefore runs the 2-DoF correction and the
hinge correction, and compares how well each corrected result explains the measured relative angular
velocity ``w_rel = R(q_upper_from_forearm) w_f - w_u`` (upper
frame, moving samples): the 2-DoF model allows ``w_rel`` in the plane of ``j1`` and ``R j2``, the hinge
only along ``j_u``; the rms of the rest is each model's residual (rad/s, :func:`unexplained_rate_rms`).
The hinge's residual has two components (perpendicular to a line), the 2-DoF's one (normal to a plane), so
with the same isotropic noise ``r_hinge^2 = 2 r_2dof^2`` in expectation: the hinge is taken when
``r_hinge^2 <= 2 r_2dof^2``, i.e. when it explains the motion at least as well per constrained component.
(Online, where the 2-DoF fit does not explain its own motion within its noise model, the hinge is taken
unless the motion rejects it: :func:`hinge_explains`, an F test; see
:class:`OnlineElbowOrHingeCorrector`.) The 2-DoF model has one degree of freedom more, so with a right
heading and real pronation its residual is far the smaller (simulated Myo flexion with pronation: 0.02 vs
0.35 rad/s); the hinge wins on a hinge, and where the 2-DoF result went wrong (the OpenAXES robot hinge:
2-DoF alone 1.5 / 41 / 1.9 deg, the selection 1.1 / 1.1 / 1.0). Otherwise the 2-DoF result stands with its
warning (a Myo forearm that flexes without pronating: the 2-DoF prior of the pronation axis along the
band's x still gives the right answer there). A hinge whose axis in one frame is not observed at all (that
segment never turns: biceps curls with the upper arm held still) is not taken on its residual either
(:data:`HINGE_UNOBSERVED_INFORMATION_RAD_S`): its heading aligns an arbitrary axis. Which model was used,
and both residuals, are reported (``model``, ``note``).

When the 2-DoF axes *are* identified, the 2-DoF result is first checked on the recording's most
informative minute (:data:`CHECK_BLOCK_S`, at :data:`CHECK_RATE_HZ`): where it explains that minute's
relative rate within its own noise model (mean squared normalised residual <= 1; every simulated
motion, rigid or soft: <= 0.14) and both its axes turned (below) there is nothing to check;
otherwise the hinge is compared on that minute (the hinge smoother is the costly part), and on the
whole recording only when the minute says hinge: identified 2-DoF axes can be confidently wrong
where the bands do not sit like Myos (synthetic hinges with random axes: 17.9 deg -> 0.6; a real
two-IMU recording of shoulder abduction with the elbow locked, 2-DoF elbow angle 91 deg, the hinge
9.6, as the online choice and ``--joint hinge`` give). Every simulated Myo motion keeps the 2-DoF model.

Two cases where the 2-DoF fit is a hinge in disguise, and the residual comparison alone cannot tell
(measured on real hinge rigs, whose residuals are not isotropic: the 2-DoF model's free axis absorbs
the largest part of them, ``r_h^2 / 2 r_2dof^2`` 1.05-1.42 where the hinge is the better heading):

* **Parallel axes** (:data:`PARALLEL_AXES_COS`): the fit put both axes on the hinge axis (where that
  axis happens to satisfy both band priors: DIODEM rigid s2-s3 and the three foam pairs, 1-3 deg apart;
  simulated Myo elbows 75-85 deg at the default 10 deg carrying angle, 53-70 deg at 20-25 deg with the
  bands twisted). Then ``a1 . Rz(delta) a2 = c`` hardly depends on the heading, and the
  2-DoF heading is loose (rigid s2-s3 2.17 deg against the hinge's 0.62). The hinge is taken (offline
  and in the online choice) whenever its own axes are excited; offline also where they are not but
  its residual fits (``r_h^2 <= 2 r_2dof^2``): the parallel fit's heading is then its least-flexion
  guess, which rests on the bands lying along the limb, and a fit that puts the forearm band's x on
  the flexion axis contradicts that (OpenAXES circle-100 from 15 s, axis information 0.003: 2-DoF
  38 deg, the hinge 2.4, with the IMUs turned on their segments 2.4-6.7). The rule for an unobserved
  hinge below protects 2-DoF fits whose axes are apart (a Myo arm's), not parallel ones.
* **A second axis that never turns** (:func:`armtrack.kinematics.elbow2dof_model.normalised_axis_rates`
  <= 1 for one axis): identified 2-DoF axes explain a hinge's motion within their noise model (the
  2-DoF plane contains the hinge line), so the check below would stop there; the hinge is compared
  as well (rigid s3-s4 0.63 -> 0.44 deg). A real elbow's forearm usually turns about its pronation
  axis (simulated Myo motions: 0.38-35 in those units; the hinge rigs 0.01-0.04), but not always
  (motions without pronation, as ``report_planar``: 0.02-0.15): there the hinge refines the 2-DoF
  heading and is taken only within :data:`HEADING_AGREE_RAD` of it (a horizontal hinge axis also fits
  the heading 180 deg away, which the 2-DoF fit's constant axis angle excludes: simulated
  ``report_planar`` with the bands twisted 90 deg, elbow angle 0.58 deg -> 92.5 without that guard),
  and the calibration keeps the 2-DoF axes (``elbow_axes_hold``).

Known limit: the 2-DoF fit assumes the forearm band's x axis lies along the forearm (the Myo's, the
prior of its pronation axis). IMUs strapped otherwise on a joint that moves as a hinge can make the
2-DoF fit confident and wrong (synthetic hinges with random axes and little upper-arm motion: 12-108
deg); ``--joint hinge`` is the model for them.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import f as f_dist

from armtrack.core.arrays import median_step
from armtrack.core.quat import qconj_mult, qrotate, turn_heading
from armtrack.kinematics import elbow2dof_model as em
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.axis import HingeAxes, moving_mask
from armtrack.kinematics.elbow2dof.fit import decimation_stride
from armtrack.kinematics.elbow2dof.offline import correct_heading_elbow_offline
from armtrack.kinematics.elbow2dof.online import OnlineElbowHeadingCorrector
from armtrack.kinematics.elbow2dof.result import Elbow2DofAxes, ElbowHeadingCorrection
from armtrack.kinematics.heading import HeadingCorrection, OnlineHeadingCorrector, correct_heading_offline
from armtrack.kinematics.online_stage import OnlineStage

FloatArray = NDArray[np.float64]


#: Under the hinge with isotropic noise ``r_hinge^2 = HINGE_RATIO * r_2dof^2`` in expectation (module
#: docstring: two constrained components against one).
HINGE_RATIO = 2.0
#: Online, where the 2-DoF fit fails its own noise model, the hinge is given up only where the relative
#: rate rejects it at this level (:func:`hinge_explains`).
HINGE_REJECT_LEVEL = 0.99

#: Below this hinge ``information_rad_s`` (rad/s, ~0.9 deg/s: the rate gyroscope noise and soft tissue
#: give a segment that does not turn) one of the hinge's axes is not observed at all, and its heading,
#: which aligns that axis in both frames, is arbitrary: offline the hinge is then not taken on its
#: residual, and the 2-DoF result (with the bands' priors) stands. Biceps curls with the upper arm held
#: still: 0.000-0.004, the hinge 145-161 deg off in heading; OpenAXES's robot (no axis excited either):
#: 0.035-0.049.
HINGE_UNOBSERVED_INFORMATION_RAD_S = 0.015

#: A 2-DoF fit whose two axes are closer to parallel than to perpendicular (``|carrying_cos| >
#: cos 45 deg``) is no elbow (an elbow's flexion and pronation axes are 70-90 deg apart: carrying angle
#: 0-20 deg) but a hinge written with two axes: its one-line relative rate fits both, and the 2-DoF
#: constraint ``a1 . Rz(delta) a2 = c`` tells the heading only through ``sin`` of the angle between
#: the axes, nearly nothing; the hinge correction is the model of that motion.
PARALLEL_AXES_COS = math.cos(math.radians(45.0))


def axes_parallel(axes: Elbow2DofAxes) -> bool:
    """Whether a 2-DoF fit's two axes are closer to parallel than perpendicular
    (:data:`PARALLEL_AXES_COS`): a hinge written with two axes."""
    return abs(axes.carrying_cos) > PARALLEL_AXES_COS


#: Where identified 2-DoF axes explained the motion and only the pronation axis never turned, the
#: hinge heading correction is taken only within this of the 2-DoF heading (mean difference, rad):
#: further off, the hinge picked the mirrored heading a horizontal hinge axis also fits.
HEADING_AGREE_RAD = math.radians(45.0)


def offline_hinge_fits(r_hinge: float, r_elbow: float, elbow_identified: bool, moving_s: float) -> bool:
    """Offline, whether the hinge fits the motion as well as the 2-DoF elbow (unexplained relative
    rates :func:`unexplained_rate_rms`, rad/s, from ``moving_s`` seconds of motion).

    Where the 2-DoF axes are identified: at the ratio's mean, ``r_hinge^2 <= HINGE_RATIO r_2dof^2``
    (their result is the better one where the forearm pronates little; :func:`hinge_explains`).
    Where they are not, the 2-DoF result rests on the bands' priors, and its second axis, fitted to
    what no motion determined, explains noise: the hinge stands unless the relative rate rejects it
    (:func:`hinge_explains`, the online choice's test). Measured (docs/accuracy.md, "Round 20"): on
    OpenAXES with a Myo-class gyroscope scale error (ratios 2.25, hinge 0.027 and 2-DoF 0.018 rad/s
    rms on circle-250) the mean test kept a 2-DoF result 5.28 deg off where the hinge gives 0.90.
    """
    if r_hinge**2 <= HINGE_RATIO * r_elbow**2:
        return True
    return not elbow_identified and hinge_explains(r_hinge, r_elbow, moving_s)


@dataclass
class ElbowOrHingeCorrection:
    """Result of :func:`correct_heading_elbow_or_hinge`.

    ``model`` is ``"elbow"`` (2-DoF) or ``"hinge"``; ``elbow_axes`` the 2-DoF axes (identified or not;
    the pipeline's calibration uses them only when identified and kept, or when ``elbow_axes_hold``);
    ``elbow_axes_hold`` is true where the hinge was taken over identified 2-DoF axes that explained the
    motion within their noise model (only the pronation axis never turned: the axes are right, and a
    calibration fitted afresh on a motion without pronation can miss the upper band's twist);
    ``hinge_axes`` the hinge axes
    when the hinge was tried (else None); ``note`` says what was done and why (empty when the
    identified 2-DoF axes' result was kept without a whole-recording comparison); ``axes_moves`` where
    the 2-DoF correction found the flexion axis moved (a band slid), ``(s since the first sample,
    deg)``, when the 2-DoF result is kept.
    """

    q_world_from_forearm: FloatArray
    delta_rad: FloatArray
    model: str
    elbow_axes: Elbow2DofAxes
    hinge_axes: HingeAxes | None
    note: str
    axes_moves: list[tuple[float, float]] = field(default_factory=list)
    elbow_axes_hold: bool = False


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
    tt = np.asarray(t, dtype=float)
    # the median sample step, once for every stage (the elbow correction checks ``t`` itself)
    step_s = median_step(tt) if tt.ndim == 1 and len(tt) > 1 else None
    elbow = correct_heading_elbow_offline(
        t,
        q_world_from_upper,
        q_world_from_forearm,
        gyr_upper,
        gyr_forearm,
        acc_upper,
        acc_forearm,
        step_s=step_s,
    )
    q_u, q_f = np.asarray(q_world_from_upper, dtype=float), np.asarray(q_world_from_forearm, dtype=float)
    w_u, w_f = np.asarray(gyr_upper, dtype=float), np.asarray(gyr_forearm, dtype=float)
    acc = (
        None if acc_upper is None or acc_forearm is None else (np.asarray(acc_upper), np.asarray(acc_forearm))
    )
    hinge: HeadingCorrection | None = None
    parallel = axes_parallel(elbow.axes)
    explained = False
    if elbow.axes.excited and not parallel:
        found = _hinge_on_check_minute(tt, q_u, q_f, w_u, w_f, acc, elbow, step_s)
        if found is None:
            return _elbow_kept(elbow, None, "")
        hinge, whole, explained = found
        if not whole:
            hinge = None
    if hinge is None:
        hinge = correct_heading_offline(tt, q_u, q_f, w_u, w_f, *(acc or (None, None)), dof=1)
    ha = hinge.axes
    assert isinstance(ha, HingeAxes)
    r_elbow = unexplained_rate_rms(
        q_u, elbow.q_world_from_forearm, w_u, w_f, elbow.axes.flexion_upper, elbow.axes.pronation_forearm
    )
    r_hinge = unexplained_rate_rms(q_u, hinge.q_world_from_forearm, w_u, w_f, ha.j_upper, None)
    figures = f"unexplained relative rate: hinge {r_hinge:.3f}, 2-DoF {r_elbow:.3f} rad/s rms"
    observed = ha.information_rad_s >= HINGE_UNOBSERVED_INFORMATION_RAD_S  # false for nan
    moving_s = moving_seconds(w_u, w_f, step_s) if step_s is not None else 0.0
    hinge_fits = offline_hinge_fits(r_hinge, r_elbow, elbow.axes.excited, moving_s)
    # the 2-DoF axes are a hinge's (PARALLEL_AXES_COS)
    hinge_by_axes = parallel and (ha.excited or hinge_fits)
    if hinge_by_axes or (observed and hinge_fits):
        if hinge_by_axes:
            gap_deg = math.degrees(math.acos(min(1.0, abs(elbow.axes.carrying_cos))))
            why = f"the 2-DoF fit's axes are {gap_deg:.0f} deg from parallel, a hinge; {figures}"
        else:
            why = figures
        note = (
            f"elbow axes: {elbow.axes.message}; the motion is a hinge ({why}): hinge heading correction used"
        )
        if not ha.excited:
            note += f" (hinge axis: {ha.message})"
        if explained:
            # the 2-DoF result explained the motion (only its pronation axis never turned): its axes
            # are right, and its heading is free of the hinge's sign ambiguity (a horizontal hinge axis
            # fits two headings 180 deg apart): the hinge refines that heading, it does not overturn it
            gap = float(np.angle(np.mean(np.exp(1j * (hinge.delta_rad - elbow.delta_rad)))))
            if abs(gap) > HEADING_AGREE_RAD:
                return _elbow_kept(
                    elbow,
                    ha,
                    f"elbow axes: {elbow.axes.message}; 2-DoF result kept (the hinge heading correction"
                    f" is {math.degrees(gap):.0f} deg from it; {figures})",
                )
        q_h, d_h = hinge.q_world_from_forearm, hinge.delta_rad
        return ElbowOrHingeCorrection(q_h, d_h, "hinge", elbow.axes, ha, note, elbow_axes_hold=explained)
    if not observed and hinge_fits:
        figures += (
            f"; the hinge's axis is not observed (information {ha.information_rad_s:.3f} <"
            f" {HINGE_UNOBSERVED_INFORMATION_RAD_S} rad/s: a segment that does not turn)"
        )
    return _elbow_kept(elbow, ha, f"elbow axes: {elbow.axes.message}; 2-DoF result kept ({figures})")


def _elbow_kept(
    elbow: ElbowHeadingCorrection, hinge_axes: HingeAxes | None, note: str
) -> ElbowOrHingeCorrection:
    return ElbowOrHingeCorrection(
        elbow.q_world_from_forearm, elbow.delta_rad, "elbow", elbow.axes, hinge_axes, note, elbow.axes_moves
    )


def _hinge_on_check_minute(
    t: FloatArray,
    q_u: FloatArray,
    q_f: FloatArray,
    w_u: FloatArray,
    w_f: FloatArray,
    acc: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
    elbow: ElbowHeadingCorrection,
    step_s: float | None = None,
) -> tuple[HeadingCorrection, bool, bool] | None:
    """The check of identified 2-DoF axes (module docstring) on the most informative minute: None when
    the 2-DoF result stands; else the hinge correction of that minute, whether that minute is the
    whole recording at its own rate (then it is the hinge correction of the recording), and whether
    the 2-DoF result explained that minute within its noise model (then only its second axis did not
    turn: the 2-DoF axes are right, and the 2-DoF heading has no sign ambiguity). ``step_s``: the
    median sample step of ``t`` when known."""
    block = _check_block(t, q_u, elbow.q_world_from_forearm, w_u, w_f, step_s)
    b = slice(block.start, block.stop, decimation_stride(t, CHECK_RATE_HZ, step_s))
    j1, j2 = elbow.axes.flexion_upper, elbow.axes.pronation_forearm
    q_fe = elbow.q_world_from_forearm[b]
    explained = em.normalised_residual(q_u[b], q_fe, w_u[b], w_f[b], j1, j2) <= 1.0
    if explained and np.nanmin(em.normalised_axis_rates(q_u[b], q_fe, w_u[b], w_f[b], j1, j2)) > 1.0:
        return None  # the 2-DoF result explains that minute within its noise model, both axes turning
    acc_b = (None, None) if acc is None else (acc[0][b], acc[1][b])
    hinge = correct_heading_offline(t[b], q_u[b], q_f[b], w_u[b], w_f[b], *acc_b, dof=1)
    ha = hinge.axes
    assert isinstance(ha, HingeAxes)
    r_e = unexplained_rate_rms(q_u[b], q_fe, w_u[b], w_f[b], j1, j2)
    r_h = unexplained_rate_rms(q_u[b], hinge.q_world_from_forearm, w_u[b], w_f[b], ha.j_upper, None)
    if not (ha.excited and r_h**2 <= HINGE_RATIO * r_e**2):
        return None
    return hinge, block == range(len(t)) and b.step == 1, explained


def _check_block(
    t: FloatArray,
    q_u: FloatArray,
    q_f: FloatArray,
    w_u: FloatArray,
    w_f: FloatArray,
    step_s: float | None = None,
) -> range:
    """Samples of the recording's most informative :data:`CHECK_BLOCK_S` (all of a shorter one): the
    block with the largest mean squared relative rate of the 2-DoF result (sampled at ~5 Hz).
    ``step_s``: the median sample step of ``t`` when known."""
    n = len(t)
    if n < 2 or t[-1] - t[0] <= CHECK_BLOCK_S:
        return range(n)
    step = max(1, round(0.2 / (median_step(t) if step_s is None else step_s)))
    idx = np.arange(0, n, step)
    q_uf = qconj_mult(q_u[idx], q_f[idx])
    rel2 = np.sum((qrotate(q_uf, w_f[idx]) - w_u[idx]) ** 2, axis=1)
    c = np.concatenate([[0.0], np.cumsum(rel2)])
    ends = np.searchsorted(t[idx], t[idx] + CHECK_BLOCK_S)
    score = (c[ends] - c[: len(idx)]) / np.maximum(ends - np.arange(len(idx)), 1)
    score[t[idx] + CHECK_BLOCK_S > t[-1]] = -1.0  # whole blocks only
    start = int(idx[int(np.argmax(score))])
    return range(start, int(np.searchsorted(t, t[start] + CHECK_BLOCK_S)))


def _model_residual2(q_u, q_f, w_u, w_f, j1, j2) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Per-sample squared residual of a joint model ((rad/s)^2, summed over its components) and the
    moving mask (see :func:`unexplained_rate_rms`)."""
    if j2 is not None:
        return em.plane_residual2(q_u, q_f, w_u, w_f, j1, j2)
    _, w_rel = em.relative_rate(q_u, q_f, w_u, w_f)
    a1 = np.asarray(j1, dtype=float)
    a1 = a1 / np.linalg.norm(a1)
    e = w_rel - np.outer(w_rel @ a1, a1)
    return np.sum(e**2, axis=1), moving_mask(w_u, w_f)


def hinge_explains(r_hinge: float, r_elbow: float, moving_s: float) -> bool:
    """Whether the unexplained relative rates (:func:`unexplained_rate_rms`, rad/s) leave the hinge
    standing against the 2-DoF elbow, from ``moving_s`` seconds of motion: they do not reject it.

    Under the hinge with isotropic noise ``r_hinge^2 / (HINGE_RATIO r_2dof^2)`` is a ratio of mean
    squares with ``2 n`` and ``n`` degrees of freedom, ``n = moving_s / CORRELATION_TIME_S`` independent
    samples per component (:data:`armtrack.kinematics.heading_model.CORRELATION_TIME_S`): an F
    variable of mean 1. The hinge is rejected where the ratio lies beyond its
    :data:`HINGE_REJECT_LEVEL` quantile (a minute of motion: 1.73; ten seconds: 4.4). Comparing at the
    mean itself (``r_hinge^2 <= HINGE_RATIO r_2dof^2``) makes the choice on a true hinge a coin flip:
    a rigid hinge played backwards (DIODEM s2-s3), whose 2-DoF re-fits did not explain their motion,
    ran on the 2-DoF filter for 12 of 59 s, its ratio 1.6-2.3 against 2, at 2.5-5.7 deg where the
    hinge filter gave 0.7-1.1. A real elbow's pronation leaves the hinge a ratio
    ``r_hinge^2 / r_2dof^2`` of 23-1400 (simulated Myo motions); but where the 2-DoF model holds, a
    forearm that pronates little (drinking) is a hinge to this test, and the 2-DoF heading is the
    better one (simulated: 21 of 300 online cases worse by 0.3-2.1 deg with the test applied there),
    so the online choice uses it only where the 2-DoF fit fails its own noise model. False where a
    rate is ``nan`` (no motion: nothing to compare).
    """
    if not (math.isfinite(r_hinge) and math.isfinite(r_elbow)):
        return False
    n = max(moving_s / hm.CORRELATION_TIME_S, 1.0)
    return r_hinge**2 <= HINGE_RATIO * r_elbow**2 * float(f_dist.ppf(HINGE_REJECT_LEVEL, 2 * n, n))


def moving_seconds(gyr_upper: FloatArray, gyr_forearm: FloatArray, step_s: float) -> float:
    """Seconds of motion (:func:`armtrack.kinematics.axis.moving_mask`) in samples ``step_s`` apart."""
    return float(np.count_nonzero(moving_mask(gyr_upper, gyr_forearm))) * step_s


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
    e2, moving = _model_residual2(
        q_world_from_upper, q_world_from_forearm, gyr_upper, gyr_forearm, axis_upper, axis_forearm
    )
    if not moving.any():
        return float("nan")
    return float(np.sqrt(np.mean(e2[moving])))


#: With identified 2-DoF axes the hinge is still checked, on the recording's most informative minute
#: (:func:`_check_block`; the whole of a shorter recording): identified 2-DoF axes can be confidently
#: wrong where the bands do not sit like Myos (a real locked elbow in shoulder abduction: 2-DoF 91 deg
#: elbow angle, the hinge 9.6). The bound keeps the check's cost to one minute of the hinge smoother
#: (~0.1 s) whatever the recording's length; only when it says hinge is the whole recording compared.
CHECK_BLOCK_S = 60.0
#: ... at most this rate (the arm's motion is below 5 Hz; the check's cost scales with its samples).
CHECK_RATE_HZ = 12.5


# ------------------------------------------------------------------------------------------------ online

#: The online choice looks at the last minute of motion (the online filters' re-fit window), kept at
#: 25 Hz (the 2-DoF filter's fit rate), and is re-made at least every 5 s (the heading windows' length)
#: and whenever either filter starts or re-fits its axes.
CHOICE_WINDOW_S = 60.0
CHOICE_RATE_HZ = 25.0
CHOICE_EVERY_S = 5.0
#: Online, a hinge heading further than this from that of a 2-DoF filter whose fit explains its motion
#: is on the mirror's side (nearer the 2-DoF heading half a turn away) and is not taken. Online the
#: two headings are compared as they are now, and the 2-DoF filter can drift tens of degrees between
#: re-fits, where the hinge is the better heading (simulated arm_raise: 43 deg apart, the hinge right):
#: so the test is the side, not offline's :data:`HEADING_AGREE_RAD` on the whole recording's mean.
ONLINE_MIRROR_GAP_RAD = 0.5 * math.pi


class OnlineElbowOrHingeCorrector(OnlineStage):
    """Causal heading correction with the elbow model the motion so far identifies (``process --online``).

    The causal twin of :func:`correct_heading_elbow_or_hinge`: the online 2-DoF elbow filter
    (:class:`~armtrack.kinematics.elbow2dof.OnlineElbowHeadingCorrector`) and the online hinge filter
    (:class:`~armtrack.kinematics.heading.OnlineHeadingCorrector`, ``dof=1``) both run on every sample;
    the output is the forearm corrected by the one whose model explains the last
    :data:`CHOICE_WINDOW_S` of motion: the unexplained relative rate of each (:func:`unexplained_rate_rms`
    with that filter's axes and its own heading at each sample), the hinge when
    ``r_hinge^2 <= HINGE_RATIO * r_2dof^2``, as offline; but where the 2-DoF filter's latest re-fit does
    not explain its own motion within its noise model (:attr:`OnlineElbowHeadingCorrector.fit_residual`
    > 1), the hinge unless the motion rejects it (:func:`hinge_explains`): comparing at the
    expectation is a coin flip on a true hinge, and the 2-DoF model is then in doubt too. The choice is
    re-made every :data:`CHOICE_EVERY_S` and whenever a filter starts or re-fits. With pronation the 2-DoF
    model explains the motion far better (simulated Myo arm: the 2-DoF filter throughout); on a joint that
    moves as a hinge, and where the 2-DoF filter's Myo-mounting priors do not hold, the hinge wins.
    Where the 2-DoF filter's axes are parallel (:data:`PARALLEL_AXES_COS`) the choice is the hinge,
    as offline (a synthetic hinge whose axis satisfies both band priors: 5.7 -> 1.4 deg over 10-60 s,
    one switch instead of five). Where the 2-DoF filter's latest re-fit explains its motion within its
    noise model (:attr:`OnlineElbowHeadingCorrector.fit_residual` <= 1), the hinge is not taken while
    its heading is on the far side of the 2-DoF filter's (:data:`ONLINE_MIRROR_GAP_RAD`), as offline
    (:data:`HEADING_AGREE_RAD`): in planar motion the hinge explains the motion as well, and its
    horizontal axis also fits the heading half a turn away (simulated report motion, 40 seeds: the
    mirror on 1, 71 deg elbow-angle error -> 2.4).

    Online, unlike offline, the comparison is made even when the 2-DoF axes are identified: the
    first fits of a short history can be confident and wrong (a real hinge with foam-mounted IMUs:
    2-DoF alone 25.6 deg, the hinge filter alone 5.7). Before the first comparison (the hinge filter
    has not started, or too few samples have both correcting) the 2-DoF filter's output is used only
    where its latest re-fit explains the motion it was fitted on within its own noise model
    (:attr:`OnlineElbowHeadingCorrector.fit_residual` <= 1, the offline check's rule; once accepted it
    stays in use until the comparison decides, so a started correction is not withdrawn) and does not
    put both axes on one line (:meth:`_elbow_is_hinge`, round 16); else the hinge filter's, else
    none: reported as uncorrected, with only the 2-DoF filter's least-flexion start heading
    (:attr:`OnlineElbowHeadingCorrector.start_heading_rad`) applied, or none while its fit is
    parallel. On a Myo arm its band
    priors make the first fits right and they pass (simulated arms, 8 motions, rigid and soft:
    <= 0.43); on IMUs mounted otherwise a first 2-DoF output 50-120 deg off fails it (real hinges:
    3.4-37 on three DIODEM pairs throughout, 18 on the first fit of a fourth; the pairs whose first
    2-DoF output was right: <= 0.09). Those three pairs were 4.8 / 11.8 / 8.2 deg with the 2-DoF
    output used from its start, and are now as the hinge filter alone (1.3 / 7.3 / 5.7). That gain
    is there because those rigs' IMUs start with close 6D headings (uncorrected 5-14 deg off in those
    seconds); where the two headings start at random, uncorrected is no better on average than the
    rejected output (synthetic random-start hinges), and what the check buys is that the output
    says it is uncorrected instead of passing a 2-DoF heading that fails its own model as corrected.
    Once accepted, a later re-fit that fails that check before the first comparison does not move the
    heading: the output holds the heading it had (:attr:`heading_held`, :attr:`held_s` seconds of
    it) until a re-fit passes again or the comparison decides. A fit that does not explain its own
    motion gives no heading to go by, and the 6D headings drift slowly meanwhile (OpenAXES
    circle-250 with a Myo-class gyroscope bias: a re-fit with residual 5.3, 98 deg from the running
    heading, took the output 42-49 deg off for 3 s, 5.95 deg over the run; held: 1.17).

    Interface as the two filters: :meth:`update` (one sample) returns the corrected
    ``q_world_from_forearm`` (4,), :meth:`process` does arrays; :attr:`delta_rad` (rad) is the heading
    applied, :attr:`initialized` whether the output is corrected, :attr:`model` the filter in use
    (``"elbow"``, ``"hinge"``, or None before either), :attr:`model_s` seconds of output per model,
    :attr:`switches` ``(s since the first sample, model)`` each time the choice changed,
    :attr:`axes_moves` the moves the filter in use reported, :attr:`axes_identified` whether the motion
    so far identified the axes in use, :attr:`unidentified_s` seconds of corrected output with axes it
    had not (and :attr:`unidentified_message`, the latest such fit's reason), :attr:`held_s` seconds
    of output with the heading held, :attr:`joint_centre_s` seconds of the hinge filter's output
    with the joint centre's heading alone, after its hinge re-fits misfit
    (:meth:`armtrack.kinematics.heading.OnlineHeadingCorrector._joint_centre_instead`: a joint that
    is no hinge and no elbow).
    """

    def __init__(self, dt_s: float) -> None:
        if not dt_s > 0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        self.dt_s = float(dt_s)
        self.reset()

    def reset(self) -> None:
        """Forget all state."""
        self.elbow = OnlineElbowHeadingCorrector(self.dt_s)
        self.hinge = OnlineHeadingCorrector(self.dt_s, dof=1)
        self.model: str | None = None
        self.delta_rad = 0.0
        self.initialized = False
        self.model_s = {"elbow": 0.0, "hinge": 0.0}
        self.unidentified_s = 0.0
        self.unidentified_message = ""
        self.held_s = 0.0
        self.joint_centre_s = 0.0
        #: whether the output's correction started from the joint centre alone (the hinge filter's,
        #: before any axis fit)
        self.started_from_joint_centre = False
        self.switches: list[tuple[float, str]] = []
        self._moves_in_use: list[tuple[str, int]] = []  # (model, index in its filter's axes_moves)
        self._choice: str | None = None  # the residual comparison's latest verdict (None: none yet)
        self._elbow_accepted = False  # the 2-DoF output passed its check before the first comparison
        self._held: float | None = None  # the heading held while a later 2-DoF re-fit fails its check
        self._elbow_refits = 0
        self._clock = hm.StartClock()
        self._stride = max(1, round(1.0 / (CHOICE_RATE_HZ * self.dt_s)))
        self._count = 0
        self._buf: deque[tuple[FloatArray, FloatArray, FloatArray, FloatArray, float, float, bool]] = deque(
            maxlen=max(10, round(CHOICE_WINDOW_S / (self._stride * self.dt_s)))
        )
        self._next_s = CHOICE_EVERY_S
        self._events: tuple[object, ...] = ()
        self._moves_seen = {"elbow": 0, "hinge": 0}

    @property
    def started_at_s(self) -> float | None:
        """Time (s since the first sample) at which the output was first corrected; None while not."""
        return self._clock.started_at_s

    @property
    def axes_moves(self) -> list[tuple[float, float]]:
        """The axes moves (a band slid) that the filter in use reported, ``(s since the first sample,
        deg)``, as that filter has them now (a move still in progress grows in place)."""
        filters = {"elbow": self.elbow, "hinge": self.hinge}
        return [filters[m].axes_moves[i] for m, i in self._moves_in_use]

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
        """One sample in (``q_world_from_*`` (4,), rad/s, m/s^2), the corrected ``q_world_from_forearm``
        (4,) out."""
        dt = self.dt_s if dt_s is None else float(dt_s)
        q_u = np.asarray(q_world_from_upper, dtype=float)
        q_f = np.asarray(q_world_from_forearm, dtype=float)
        g_u = np.asarray(gyr_upper, dtype=float)
        g_f = np.asarray(gyr_forearm, dtype=float)
        # the 2-DoF filter checks the sample (check_sample) before any state changes, here or in it;
        # the hinge filter's identical check then passes
        self.elbow.update(q_u, q_f, g_u, g_f, acc_upper, acc_forearm, dt)
        self._clock.tick(dt)
        self.hinge.update(q_u, q_f, g_u, g_f, acc_upper, acc_forearm, dt)
        if self._count % self._stride == 0:
            both = self.elbow.initialized and self.hinge.initialized
            self._buf.append(
                (
                    q_u.copy(),
                    q_f.copy(),
                    g_u.copy(),
                    g_f.copy(),
                    self.elbow.delta_rad,
                    self.hinge.delta_rad,
                    both,
                )
            )
        self._count += 1
        now = self._clock.elapsed_s or 0.0
        events = (self.elbow.initialized, self.hinge.initialized, id(self.elbow.axes), id(self.hinge.axes))
        if now >= self._next_s or events != self._events:
            self._events = events
            # not decided yet (too few samples with both filters correcting): again at the next sample
            self._next_s = now + CHOICE_EVERY_S if self._choose() else now
        if self.elbow.initialized and not self._elbow_accepted:
            # before the first comparison the 2-DoF output is used once a re-fit of it has explained the
            # motion it was fitted on within its noise model (the offline check's rule; nan, no motion:
            # nothing against it), and kept from then on: a started correction is not withdrawn; not
            # a fit with parallel axes, whose heading its constraint does not observe (below)
            self._elbow_accepted = not self.elbow.fit_residual > 1.0 and not self._elbow_is_hinge()
        elif self.elbow.refits != self._elbow_refits:
            # a later re-fit of the accepted 2-DoF output: before the first comparison, one that fails
            # its own noise model does not move the heading in use (class docstring)
            failed = self._choice is None and self.model == "elbow" and self.elbow.fit_residual > 1.0
            if not failed:
                self._held = None
            elif self._held is None:
                self._held = self.delta_rad
        self._elbow_refits = self.elbow.refits
        if self._choice is not None:
            self._held = None  # the comparison decides from here on
        model = self._model_in_use()
        if model != self.model:
            if model is not None:
                self.switches.append((now, model))
            self.model = model
        self.initialized = model is not None
        if model is None:
            # uncorrected: the least-flexion start heading (bands along the limb assumed), or none where
            # the 2-DoF fit says the joint is a hinge written with two axes, which no Myo arm gives
            self.delta_rad = 0.0 if self._elbow_is_hinge() else self.elbow.start_heading_rad
        else:
            f = self.elbow if model == "elbow" else self.hinge
            held = self.heading_held
            self.delta_rad = float(self._held if held else f.delta_rad)
            self.model_s[model] += dt
            if held:
                self.held_s += dt
            if self.hinge_rejected:
                self.joint_centre_s += dt
            if not self.axes_identified:
                self.unidentified_s += dt
                self.unidentified_message = self.elbow.axes.message if self.elbow.axes is not None else ""
            self._moves_in_use.extend((model, i) for i in range(self._moves_seen[model], len(f.axes_moves)))
        self._moves_seen = {"elbow": len(self.elbow.axes_moves), "hinge": len(self.hinge.axes_moves)}
        if self.initialized and self._clock.started_at_s is None:
            self.started_from_joint_centre = self.from_joint_centre
        self._clock.mark(self.initialized)
        return turn_heading(q_f, self.delta_rad)

    @property
    def heading_held(self) -> bool:
        """Whether the output's heading is held where it was, because a later 2-DoF re-fit failed its own
        noise model before the first comparison (class docstring)."""
        return self.model == "elbow" and self._held is not None

    @property
    def from_joint_centre(self) -> bool:
        """Whether the output is the hinge filter's heading from the joint centre alone, before any
        axis fit (:attr:`armtrack.kinematics.heading.OnlineHeadingCorrector.from_joint_centre`)."""
        return self.model == "hinge" and self.hinge.from_joint_centre

    @property
    def hinge_rejected(self) -> bool:
        """Whether the output is the hinge filter's heading from the joint centre alone, after its
        hinge misfit (:attr:`armtrack.kinematics.heading.OnlineHeadingCorrector.hinge_rejected`)."""
        return self.model == "hinge" and self.hinge.hinge_rejected

    @property
    def provisional(self) -> bool:
        """Whether the output is the hinge filter's, corrected with axes no second fit has confirmed
        yet (:attr:`armtrack.kinematics.heading.OnlineHeadingCorrector.provisional`)."""
        return self.model == "hinge" and self.hinge.provisional

    def _elbow_is_hinge(self) -> bool:
        """Whether the 2-DoF filter's latest fit put its two axes on one line (:func:`axes_parallel`):
        its constraint ``a1 . Rz(delta) a2 = c`` then hardly depends on the heading, and its heading is
        its prior's, the least-flexion guess, whose premise (bands along the limb, as a Myo sits) such
        a fit contradicts (simulated Myo elbows: the axes 53-85 deg apart). OpenAXES played
        backwards, whose hinge filter never starts: the 2-DoF output 35-44 deg off, the 6D heading
        1.2 (round 16)."""
        return self.elbow.axes is not None and axes_parallel(self.elbow.axes)

    @property
    def axes_identified(self) -> bool | None:
        """Whether the motion so far identified the axes of the filter in use (None while neither
        corrects). The hinge filter corrects only with identified axes; the 2-DoF filter starts with
        its first fit, identified or not (a still upper arm leaves the flexion axis' twist, and with
        it the relative heading, to the fit's prior: the heading that bends the elbow least)."""
        if self.model is None:
            return None
        if self.model == "hinge":
            return True
        return self.elbow.axes is not None and bool(self.elbow.axes.excited)

    def _model_in_use(self) -> str | None:
        elbow_on, hinge_on = self.elbow.initialized, self.hinge.initialized
        # before the first comparison: the 2-DoF filter once accepted (update), else the hinge filter,
        # or (before that starts) no correction
        if elbow_on and hinge_on:
            if self._choice is None:
                return "elbow" if self._elbow_accepted else "hinge"
            return self._choice
        if elbow_on:
            return "elbow" if self._elbow_accepted else None
        return "hinge" if hinge_on else None

    def _choose(self) -> bool:
        """The residual comparison on the buffered minute (class docstring); sets ``_choice``. False
        when there was nothing to compare yet (both filters must be correcting)."""
        ea, ha = self.elbow.axes, self.hinge.axes
        if not (self.elbow.initialized and self.hinge.initialized) or ea is None or ha is None:
            return True  # nothing to choose between: the model in use follows which filter runs
        assert isinstance(ha, HingeAxes)
        # only the samples where both filters were correcting: before its start a filter's heading is
        # the uncorrected one, which its axes were never meant to explain
        cols = list(zip(*(b for b in self._buf if b[6]), strict=True))
        if len(cols) == 0 or len(cols[0]) < 10:
            return False
        q_u, q_f, w_u, w_f = (np.array(c) for c in cols[:4])
        d_e, d_h = np.array(cols[4]), np.array(cols[5])
        r_elbow = unexplained_rate_rms(
            q_u, turn_heading(q_f, d_e), w_u, w_f, ea.flexion_upper, ea.pronation_forearm
        )
        r_hinge = unexplained_rate_rms(q_u, turn_heading(q_f, d_h), w_u, w_f, ha.j_upper, None)
        if axes_parallel(ea) and ha.excited:
            self._choice = "hinge"  # the 2-DoF axes are a hinge's, as offline
        elif math.isfinite(r_elbow) and math.isfinite(r_hinge):
            if self.elbow.fit_residual > 1.0:
                # the 2-DoF fit does not explain its own motion within its noise model: the simpler
                # model, the hinge, stands unless the motion rejects it (a coin flip at the expectation
                # otherwise, on a true hinge)
                hinge = hinge_explains(r_hinge, r_elbow, moving_seconds(w_u, w_f, self._stride * self.dt_s))
            else:
                hinge = r_hinge**2 <= HINGE_RATIO * r_elbow**2
                if hinge and self.elbow.fit_residual <= 1.0:
                    # a 2-DoF fit that explains its motion: the hinge does not overturn its heading (a
                    # horizontal hinge axis also fits the heading half a turn away); the headings now,
                    # as each filter's re-fit (which re-makes this choice) may have flipped it
                    gap = hm.heading_gap_rad(self.hinge.delta_rad, self.elbow.delta_rad)
                    hinge = gap <= ONLINE_MIRROR_GAP_RAD
            self._choice = "hinge" if hinge else "elbow"
        return True
