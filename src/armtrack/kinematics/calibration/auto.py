"""Automatic calibration from the recording itself (the default of ``armtrack process``).

:func:`auto_calibration` needs both sensors and, for the full path, their orientations in one shared
heading (the forearm heading-corrected by the 2-DoF elbow model, as ``armtrack process`` passes them):
the flexion axis (humerus ``Z``, upper band frame) and the pronation axis (forearm ``Y``, forearm band
frame) are the heading corrector's axes or fitted to the relative motion
(:func:`_fit_elbow_axes_consistent`); their signs come from physical cues (:func:`_choose_signs`:
elbow range, gravity, the upper band's lever arm, the carrying angle); the reference heading from the
humerus hanging still. Without orientations the gyro-only hinge fit of
:mod:`armtrack.kinematics.calibration.functional` refines the upper band's twist. When the motion
does not identify the axes, the default mounting is kept (each band's x direction from gravity) and
``quality["message"]`` says why.

The cost is bounded: the axis fit and the sign tests run on at most :data:`AUTO_MAX_SAMPLES` /
:data:`SIGN_MAX_SAMPLES` samples, so it does not grow with N. Left-arm data are mirrored first (see
:mod:`armtrack.kinematics.calibration.model`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.anatomy import Q_SEGMENT_FROM_SENSOR_DEFAULT, X_AXIS, Y_AXIS, Z_AXIS
from armtrack.core.arrays import row_norm
from armtrack.core.quat import qconj, qmult, qrotate
from armtrack.core.recording import GRAVITY_M_S2, Recording
from armtrack.kinematics.anthropometry import DEFAULT_HEIGHT_M, segment_lengths
from armtrack.kinematics.calibration.functional import calibrate_functional
from armtrack.kinematics.calibration.model import (
    FLEXION_RANGE_RAD,
    STATIC_GYR_MAX_RAD_S,
    Calibration,
    _check_side,
    _side_q,
    _side_v,
    _static_mask,
    _unit,
    align_axis,
    mounting_twist,
    quat_segment_from_axes,
)
from armtrack.kinematics.elbow2dof.result import Elbow2DofAxes

FloatArray = NDArray[np.float64]

#: The arm counts as hanging when the humerus is within this angle of vertical (rad).
HANGING_MAX_RAD = math.radians(20.0)
#: Elbow motion counts as excited when the RMS of | |w_forearm| - |w_upper| | exceeds this (rad/s).
FLEXION_EXCITATION_MIN_RAD_S = 0.15
#: Minimum hinge-fit quality ``1 - rms(residual) / rms(|w|)`` for auto calibration to use the axis.
MIN_HINGE_QUALITY = 0.9
#: Auto calibration looks at most at this many samples (the cost does not grow with N) ...
AUTO_MAX_SAMPLES = 6000
#: The sign tests use a uniform subsample of at most this many samples.
SIGN_MAX_SAMPLES = 2000
#: ... picked from this many equal parts of the recording (the most excited ones in each).
AUTO_BLOCKS = 600
#: A sample moves when |w_upper| + |w_forearm| exceeds this (rad/s, ~6 deg/s: above gyro noise).
AUTO_MOVING_RAD_S = 0.1
#: At least this many moving samples for the axis fit.
MIN_FIT_SAMPLES = 100
#: Scale (rad/s) of the 2-DoF residual (gyro noise, soft tissue) for the Cauchy weights.
AXIS_RESIDUAL_SCALE_RAD_S = 0.1
#: Prior std (rad) of the axes' tilt from the band priors (flexion axis perpendicular to the upper
#: band's x, pronation axis along the forearm band's x): 10 deg, as the bands sit along the arm.
AXIS_PRIOR_STD_RAD = math.radians(10.0)
AXIS_FIT_ROUNDS = 4
#: The flexion axis counts as identified when the mean information in its free direction exceeds
#: this (rad/s): the RMS relative rate that a wrong twist would leave unexplained.
MIN_FLEXION_INFORMATION_RAD_S = 0.05
#: Minimum 2-DoF fit quality ``1 - rms(residual) / rms(relative rate)``.
MIN_ELBOW_FIT_QUALITY = 0.6
#: Candidates whose fraction of flexion samples outside the range is within this of the best tie.
SIGN_TIE_FRACTION = 0.02
#: The chosen flexion-axis sign must beat the opposite one by this fraction of samples.
MIN_SIGN_MARGIN = 0.05
#: Largest plausible carrying angle (rad); a larger one means wrong axes.
MAX_CARRYING_RAD = math.radians(25.0)


def _uniform_subsample(n: int, max_samples: int = AUTO_MAX_SAMPLES) -> NDArray[np.int_]:
    """At most ``max_samples`` indices spread evenly over ``n`` samples (all when ``n`` is smaller)."""
    if n <= max_samples:
        return np.arange(n)
    return np.linspace(0, n - 1, max_samples).round().astype(int)


def _excitation_subsample(
    rate_rad_s: FloatArray, max_samples: int = AUTO_MAX_SAMPLES, blocks: int = AUTO_BLOCKS
) -> NDArray[np.int_]:
    """Indices of the most excited samples, spread over the recording.

    The recording is cut into ``blocks`` equal parts; from each the ``max_samples // blocks`` samples
    with the highest ``rate_rad_s`` are kept, if they move (above :data:`AUTO_MOVING_RAD_S`). The cost
    is O(N) and the result has at most ``max_samples`` indices, so the fit's cost does not grow with N.
    """
    n = len(rate_rad_s)
    moving = np.isfinite(rate_rad_s) & (rate_rad_s > AUTO_MOVING_RAD_S)
    if n <= max_samples:
        return np.flatnonzero(moving)
    per = max(1, max_samples // blocks)
    size = math.ceil(n / blocks)
    padded = np.full(blocks * size, -np.inf)
    padded[:n] = np.where(moving, rate_rad_s, -np.inf)
    top = np.argpartition(padded.reshape(blocks, size), size - per, axis=1)[:, size - per :]
    idx = (top + size * np.arange(blocks)[:, None]).ravel()
    idx = np.sort(idx[idx < n])
    return idx[moving[idx]]


def _smallest_eigvec(m: FloatArray) -> tuple[FloatArray, FloatArray]:
    vals, vecs = np.linalg.eigh(m)
    return vecs[:, 0], vals


def _fit_elbow_axes_consistent(
    q_upper_from_forearm: FloatArray, w_rel_upper: FloatArray
) -> tuple[FloatArray, FloatArray, dict[str, float]]:
    """Flexion axis ``j1`` (upper band frame) and pronation axis ``j2`` (forearm band frame).

    Needs heading-consistent orientations (``q_upper_from_forearm`` (M, 4)) and the relative angular
    velocity of the forearm in the upper band frame ``w_rel_upper = j1 df/dt + R_uf j2 dp/dt`` (M, 3)
    rad/s. The 2-DoF elbow makes ``det[j1, R_uf j2, w_rel] = 0``, linear in each axis when the other
    is fixed: alternating smallest-eigenvector solutions (global for each axis, no start needed),
    Cauchy-weighted with scale :data:`AXIS_RESIDUAL_SCALE_RAD_S`, with Gaussian priors (std
    :data:`AXIS_PRIOR_STD_RAD`) that ``j1`` is perpendicular to the upper band's x and ``j2`` along the
    forearm band's x. Signs are arbitrary here (see :func:`_choose_signs`).

    Diagnostics: ``flexion_information_rad_s`` (the weakest data direction of ``j1`` in the plane
    perpendicular to the band's x: sqrt of the eigenvalue of the mean information), the same for
    ``pronation_information_rad_s``, and ``residual_rms_rad_s``.
    """
    ex = X_AXIS
    w = w_rel_upper
    n = len(w)
    j2 = ex.copy()
    wts = np.ones(n)
    prior = 1.0 / AXIS_PRIOR_STD_RAD**2
    s2 = AXIS_RESIDUAL_SCALE_RAD_S**2
    p_perp = np.eye(3) - np.outer(ex, ex)
    j1 = Z_AXIS.copy()
    info1 = info2 = 0.0
    for _ in range(AXIS_FIT_ROUNDS):
        b = qrotate(q_upper_from_forearm, j2)
        g = np.cross(b, w)  # j1 . g = det[j1, b, w]
        m1 = (g * wts[:, None]).T @ g / s2
        j1_new, _ = _smallest_eigvec(m1 + prior * np.outer(ex, ex))
        j1 = j1_new if float(j1_new @ j1) >= 0 else -j1_new
        # information within the plane perpendicular to x (where the prior leaves j1 free)
        e_perp = np.cross(ex, j1)
        e_perp /= max(float(np.linalg.norm(e_perp)), 1e-12)
        info1 = float(e_perp @ m1 @ e_perp) * s2 / max(float(wts.sum()), 1e-12)
        h = qrotate(qconj(q_upper_from_forearm), np.cross(w, j1))  # j2 . h = det
        m2 = (h * wts[:, None]).T @ h / s2
        j2_new, _ = _smallest_eigvec(m2 + prior * p_perp)
        j2 = j2_new if float(j2_new @ ex) >= 0 else -j2_new
        info2 = float(np.min(np.linalg.eigvalsh(p_perp @ m2 @ p_perp + 1e9 * np.outer(ex, ex)))) * s2
        info2 /= max(float(wts.sum()), 1e-12)
        r = np.einsum("ij,j->i", g, j1)
        wts = 1.0 / (1.0 + r * r / s2)
    r = np.einsum("ij,j->i", np.cross(qrotate(q_upper_from_forearm, j2), w), j1)
    diag = {
        "flexion_information_rad_s": math.sqrt(max(info1, 0.0)),
        "pronation_information_rad_s": math.sqrt(max(info2, 0.0)),
        "residual_rms_rad_s": float(np.sqrt(np.mean(r * r))) if n else float("nan"),
        "relative_rate_rms_rad_s": float(np.sqrt(np.mean(np.sum(w * w, axis=1)))) if n else 0.0,
    }
    return j1, j2, diag


def _prior_mounting(flipped: bool) -> FloatArray:
    """The default mounting, or with x pointing proximally (a half turn about the segment's Z)."""
    q = Q_SEGMENT_FROM_SENSOR_DEFAULT.copy()
    return qmult(np.array([0.0, 0.0, 0.0, 1.0]), q) if flipped else q


def _mountings_from_axes(
    j1: FloatArray, j2: FloatArray, s_u: float, s_z: float, s_f: float
) -> tuple[FloatArray, FloatArray]:
    """Mountings for one sign choice: upper ``Y = s_u * (-x)`` orthogonalised to ``Z = s_z j1``;
    forearm ``Y = s_f * (-j2)`` with the prior twist (default, or flipped when ``s_f < 0``)."""
    return _upper_mounting(j1, s_u, s_z), _forearm_mounting(j2, s_f)


def _upper_mounting(j1: FloatArray, s_u: float, s_z: float) -> FloatArray:
    """The upper mounting of :func:`_mountings_from_axes`."""
    return quat_segment_from_axes(-s_u * X_AXIS, z_s=s_z * j1)


def _forearm_mounting(j2: FloatArray, s_f: float) -> FloatArray:
    """The forearm mounting of :func:`_mountings_from_axes`."""
    return align_axis(_prior_mounting(s_f < 0), Y_AXIS, -s_f * j2)


def _sign_cues(
    upper: tuple[FloatArray, FloatArray, float], forearm: tuple[FloatArray, FloatArray]
) -> tuple[float, float, float]:
    """Physical cues for one candidate (uniform subsample, heading-consistent orientations), from its
    per-band parts (:func:`_upper_sign_cues`, :func:`_forearm_sign_cues`, computed once per mounting).

    ``outside``: fraction of ISB flexion angles outside :data:`FLEXION_RANGE_RAD` (the elbow bends
    one way, mostly > 0); ``down``: mean vertical component of both segments' distal directions
    (-Y; negative when the arm mostly hangs below horizontal); ``behind``: fraction of elevated
    (> 30 deg) samples with the humerus raised behind the frontal plane, relative to where its X
    points while hanging (arms are raised in front of the body far more than behind it).
    """
    from armtrack.core.anatomy import elbow_angles_from_quat

    q_wh, down_h, behind = upper
    q_wfs, down_f = forearm
    flex, _, _ = elbow_angles_from_quat(qmult(qconj(q_wh), q_wfs))
    outside = float(np.mean((flex < FLEXION_RANGE_RAD[0]) | (flex > FLEXION_RANGE_RAD[1])))
    down = float(np.mean(down_h + down_f) / 2)
    return outside, down, behind


def _forearm_sign_cues(q_ff: FloatArray, qwf: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The part of :func:`_sign_cues` that depends on the forearm mounting alone: the forearm segment's
    orientation and the vertical component of its distal direction."""
    q_wfs = qmult(qwf, qconj(q_ff))
    return q_wfs, qrotate(q_wfs, -Y_AXIS)[:, 2]


def _upper_sign_cues(q_hu: FloatArray, qwu: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """The part of :func:`_sign_cues` that depends on the upper mounting alone: the humerus'
    orientation, the vertical component of its distal direction and ``behind``."""
    q_wh = qmult(qwu, qconj(q_hu))
    d_h = qrotate(q_wh, -Y_AXIS)
    x_h = qrotate(q_wh, X_AXIS)
    hang = d_h[:, 2] < -math.cos(HANGING_MAX_RAD)
    fwd = x_h[hang].sum(axis=0)
    fwd = np.array([fwd[0], fwd[1], 0.0])
    up = d_h[:, 2] > -math.cos(math.radians(30.0))
    nf = float(np.linalg.norm(fwd))
    usable = up.sum() >= 10 and hang.sum() >= 10 and nf > 1e-9  # needs a hanging pose for "forward"
    behind = float(np.mean(d_h[up] @ fwd < -0.17 * nf)) if usable else float("nan")
    return q_wh, d_h[:, 2], behind


def _lever_arm_cue(acc_u: FloatArray, gyr_u: FloatArray, qwu: FloatArray) -> tuple[float, float]:
    """Where the shoulder is along the upper band's x, from the centripetal acceleration.

    The upper band sits ~0.2 m distal of the shoulder; rotating the humerus at ``w`` presses it
    towards the shoulder with ``|w x x|^2 r`` along x. Regress the band's free acceleration along x
    (``acc - up * g``, sensor frame) on ``|w x x|^2``: the slope ``k`` (m) is negative when x points
    away from the shoulder (distally). Returns ``(k, t)``, ``t`` the slope's t-statistic.
    """
    up = qrotate(qconj(qwu), np.array([0.0, 0.0, GRAVITY_M_S2]))
    a = acc_u[:, 0] - up[:, 0]
    p = np.sum(np.cross(gyr_u, X_AXIS) ** 2, axis=1)
    ok = np.isfinite(a) & np.isfinite(p)
    a, p = a[ok], p[ok]
    if len(a) < 10 or float(np.sum(p * p)) < 1e-9:
        return 0.0, 0.0
    pc, ac = p - p.mean(), a - a.mean()
    den = float(pc @ pc)
    if den < 1e-12:
        return 0.0, 0.0
    k = float(pc @ ac) / den
    res = ac - k * pc
    se = math.sqrt(float(res @ res) / max(len(a) - 2, 1) / den)
    return k, k / max(se, 1e-12)


def _choose_signs(
    j1: FloatArray,
    j2: FloatArray,
    qwu: FloatArray,
    qwf: FloatArray,
    lever: tuple[float, float],
) -> tuple[tuple[float, float, float], dict[str, Any]]:
    """The sign of each axis (upper long axis, flexion axis, forearm long axis) from several cues.

    All 8 candidates are scored by :func:`_sign_cues`. The elbow cue (flexion inside the
    physiological range) fixes the flexion axis' sign relative to the long axes and the relative
    direction of the two long axes. It cannot tell the arm from its twin turned end over end (both
    long axes reversed, carrying angle negated); three independent votes do: gravity (segments mostly
    pointing down), the centripetal lever arm of the upper band (:func:`_lever_arm_cue`, shoulder
    proximal) and the carrying angle (valgus, positive, in nearly everyone). The shoulder cue (arm
    raised in front rather than behind) is reported as ``sign_shoulder_agrees`` (advisory: its
    "forward" is the humerus X while hanging, which humeral rotation turns). ``sign_consistent`` is
    false when the votes tie or lose, or the flexion-axis sign wins by less than :data:`MIN_SIGN_MARGIN`.
    """
    combos = [(su, sz, sf) for su in (1.0, -1.0) for sz in (1.0, -1.0) for sf in (1.0, -1.0)]
    # as _mountings_from_axes for each combination; the upper mounting depends on (s_u, s_z) only
    # and the forearm's on s_f only, so each distinct one is built once
    uppers = {(su, sz): _upper_mounting(j1, su, sz) for su, sz, _ in combos}
    forearms = {sf: _forearm_mounting(j2, sf) for _, _, sf in combos}
    mounts = [(uppers[su, sz], forearms[sf]) for su, sz, sf in combos]
    # the per-band parts of the cues, once per distinct mounting
    upper_cues = {k: _upper_sign_cues(m, qwu) for k, m in uppers.items()}
    forearm_cues = {k: _forearm_sign_cues(m, qwf) for k, m in forearms.items()}
    cues = [_sign_cues(upper_cues[su, sz], forearm_cues[sf]) for su, sz, sf in combos]
    outside = np.array([c[0] for c in cues])
    # best elbow candidate for each upper long-axis direction
    best = {
        su: min((k for k in range(8) if combos[k][0] == su), key=lambda k: outside[k]) for su in (1.0, -1.0)
    }
    kp, km = best[1.0], best[-1.0]
    _, carry_p, _ = elbow_angles_from_quat_mean(*mounts[kp], qwu, qwf)
    votes = {
        "gravity": -float(np.sign(cues[kp][1] - cues[km][1]))
        if abs(cues[kp][1] - cues[km][1]) > 0.1
        else 0.0,
        "lever_arm": -float(np.sign(lever[0])) if abs(lever[1]) > 3.0 else 0.0,
        "carrying": float(np.sign(carry_p)) if abs(carry_p) > math.radians(3.0) else 0.0,
    }
    total = sum(votes.values())
    tied_ends = abs(outside[kp] - outside[km]) <= SIGN_TIE_FRACTION
    if tied_ends:
        k = kp if total >= 0 else km
    else:  # the elbow cue alone separates the long-axis directions (e.g. one band flipped)
        k = kp if outside[kp] < outside[km] else km
    twin = combos.index((combos[k][0], -combos[k][1], combos[k][2]))
    margin = float(outside[twin] - outside[k])
    b_k, b_t = cues[k][2], cues[twin][2]
    shoulder_ok = not (np.isfinite(b_k) and np.isfinite(b_t)) or b_k <= b_t
    s_u = combos[k][0]
    agree = [v for v in votes.values() if v == s_u]
    disagree = [v for v in votes.values() if v == -s_u]
    info = {
        "sign_flexion_outside_range": float(outside[k]),
        "sign_margin": margin,
        "sign_votes_upper_x_distal": votes,
        "lever_arm_m": lever[0],
        "lever_arm_t": lever[1],
        "sign_behind_fraction": b_k if np.isfinite(b_k) else None,
        "sign_behind_fraction_flipped": b_t if np.isfinite(b_t) else None,
        # advisory only: "forward" comes from the humerus X while hanging, which humeral rotation turns
        "sign_shoulder_agrees": bool(shoulder_ok),
        "sign_consistent": bool(margin >= MIN_SIGN_MARGIN and (not tied_ends or len(agree) > len(disagree))),
    }
    return combos[k], info


def auto_calibration(
    recording: Recording,
    q_world_from_upper: ArrayLike | None = None,
    q_world_from_forearm: ArrayLike | None = None,
    *,
    side: str = "right",
    height_m: float = DEFAULT_HEIGHT_M,
    flexion_pronation_rad: float = 0.0,
    axes: Elbow2DofAxes | None = None,
    gyr_norms: tuple[ArrayLike, ArrayLike] | None = None,
) -> Calibration:
    """Calibrate from the recording itself (the default when the user gives no calibration file).

    ``q_world_from_upper`` / ``q_world_from_forearm`` (N, 4) must share one heading (e.g. the forearm
    heading-corrected by :func:`armtrack.kinematics.elbow2dof.correct_heading_elbow_offline`, as
    ``armtrack process`` does): the axes are then read off the relative motion directly, and they are
    the axes that the correction made consistent. The cost is bounded: the axis fit and the sign tests
    run on at most :data:`AUTO_MAX_SAMPLES` samples (the most excited ones, spread over the recording;
    a uniform subsample for the sign tests and the heading), so it does not grow with N.

    1. Axes: flexion axis in the upper band frame = humerus ``Z``; pronation axis in the forearm band
       frame = forearm ``Y``; the upper band's long axis (x) gives the humerus ``Y`` (orthogonalised to
       ``Z``). When ``axes`` (those of the heading correction that produced the orientations, in the
       *unmirrored* sensor frames, signs arbitrary) are given and identified (``axes.excited``), they
       are used: their global twist + heading search resolves the trade-off between the upper band's
       twist and the relative heading that a fit on the already-corrected data cannot see. Otherwise
       the axes are fitted to the relative motion (:func:`_fit_elbow_axes_consistent`).
       ``quality["axes_source"]`` says which.
    2. Signs (:func:`_choose_signs`): elbow flexion mostly in the physiological range, segments mostly
       pointing down, arm raised in front; any band twist, either way round.
    3. The forearm band's twist about ``Y`` only shifts the pronation zero, which no motion reveals
       (the forearm is one rigid body about its long axis): the prior twist is kept (the default
       mounting, sensor z lateral at pronation 0, or its flipped twin). Use a T-pose or
       :func:`calibrate_functional` to set it.
    4. Fallback: when the motion does not identify the flexion axis (information below
       :data:`MIN_FLEXION_INFORMATION_RAD_S`), the fit is poor, or the sign cues disagree, the default
       mounting is kept (x direction per band from gravity) and ``quality["message"]`` says why;
       ``quality["flexion_excited"]`` is then false.
    5. Reference heading (needs ``q_world_from_upper``): the mean horizontal direction of the humerus'
       anterior axis X over samples with the humerus hanging still (within :data:`HANGING_MAX_RAD` of
       vertical, upper gyro below :data:`STATIC_GYR_MAX_RAD_S`; all samples if there are fewer than
       10). Limits: a 6D heading drifts, so the reference is right on average only.

    Without orientations the gyro-only hinge fit (:func:`hinge_axes_from_gyro`) refines the upper
    band's twist when the motion looks like a hinge (a subsample as well).
    ``flexion_pronation_rad`` applies to that gyro-only path (see :func:`calibrate_functional`).
    ``gyr_norms``: the upper and forearm rates' norms per sample (:func:`row_norm` of each gyroscope,
    ``(N,)``; a mirrored arm's are the same) when the caller has them (computed here otherwise).
    """
    _check_side(side)
    for name in ("upper", "forearm"):
        if name not in recording.sensors:
            raise ValueError(
                f"auto calibration needs both sensors; the recording has {recording.sensor_names}"
            )
    n = len(recording)
    su, sf = recording.sensors["upper"], recording.sensors["forearm"]
    uni = _uniform_subsample(n)
    acc_u, acc_f = _side_v(su.acc_m_s2[uni], side), _side_v(sf.acc_m_s2[uni], side)
    gyr_u_all = _side_v(su.gyr_rad_s, side, axial=True)
    gyr_f_all = _side_v(sf.gyr_rad_s, side, axial=True)
    assert acc_u is not None and acc_f is not None and gyr_u_all is not None and gyr_f_all is not None
    quality: dict[str, Any] = {}
    qwu = qwf = None
    if q_world_from_upper is not None and q_world_from_forearm is not None:
        qwu = _side_q(np.asarray(q_world_from_upper, float), side)
        qwf = _side_q(np.asarray(q_world_from_forearm, float), side)
        assert qwu is not None and qwf is not None
        for name, q in (("q_world_from_upper", qwu), ("q_world_from_forearm", qwf)):
            if q.shape != (n, 4):
                raise ValueError(f"{name} must have shape ({n}, 4), got {q.shape}")
    # band direction per band (x distal or proximal) from gravity: the fallback and the gyro-only path
    mounts = []
    for name, acc, gyr in (("upper", acc_u, gyr_u_all[uni]), ("forearm", acc_f, gyr_f_all[uni])):
        m = _static_mask(acc, gyr)
        sel = acc[m] if m.sum() >= 10 else acc
        x_mean = float(np.nanmean(sel[:, 0])) if len(sel) else -1.0
        quality[f"x_proximal_{name}"] = bool(x_mean > 0)
        mounts.append(_prior_mounting(x_mean > 0))
    q_hu, q_ff = mounts
    if qwu is not None and qwf is not None:
        acc_u_all = _side_v(su.acc_m_s2, side)
        assert acc_u_all is not None
        rate = None
        if gyr_norms is not None:
            norm_u, norm_f = (np.asarray(g, dtype=float) for g in gyr_norms)
            if norm_u.shape != (n,) or norm_f.shape != (n,):
                raise ValueError(f"gyr_norms must have shape ({n},) each, got {norm_u.shape}, {norm_f.shape}")
            rate = norm_u + norm_f
        found = _auto_from_orientations(
            qwu, qwf, acc_u_all, gyr_u_all, gyr_f_all, quality, axes, side, rate=rate
        )
        if found is not None:
            q_hu, q_ff = found
    else:
        q_hu = _auto_gyro_only(
            gyr_u_all, gyr_f_all, acc_u, acc_f, uni, q_hu, q_ff, flexion_pronation_rad, quality
        )
    quality["twist_upper_deg"] = math.degrees(mounting_twist(q_hu))
    quality["twist_forearm_deg"] = math.degrees(mounting_twist(q_ff))
    quality["pronation_zero"] = "prior: default forearm band twist (motion cannot reveal it)"
    return _finish_auto(qwu, uni, side, height_m, q_hu, q_ff, gyr_u_all[uni], quality)


def _auto_from_orientations(
    qwu: FloatArray,
    qwf: FloatArray,
    acc_u: FloatArray,
    gyr_u: FloatArray,
    gyr_f: FloatArray,
    quality: dict[str, Any],
    axes: Elbow2DofAxes | None = None,
    side: str = "right",
    *,
    rate: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray] | None:
    """Steps 1-2 and 4 of :func:`auto_calibration` (mirrored, heading-consistent inputs) or None.

    ``axes``: the heading corrector's axes in the unmirrored sensor frames (mirrored here for ``side``);
    used instead of the fit when ``axes.excited``. ``rate``: ``row_norm(gyr_u) + row_norm(gyr_f)``
    when the caller has it.
    """
    if rate is None:
        rate = row_norm(gyr_u) + row_norm(gyr_f)  # NaN rows are never picked
    idx = _excitation_subsample(rate)
    idx = idx[np.isfinite(qwu[idx]).all(axis=1) & np.isfinite(qwf[idx]).all(axis=1)]
    uni = _uniform_subsample(len(qwu), SIGN_MAX_SAMPLES)
    uni = uni[np.isfinite(qwu[uni]).all(axis=1) & np.isfinite(qwf[uni]).all(axis=1)]
    quality["fit_samples"] = len(idx)
    if len(idx) < MIN_FIT_SAMPLES or len(uni) < MIN_FIT_SAMPLES:
        quality["flexion_excited"] = False
        quality["message"] = (
            f"elbow barely moved ({len(idx)} moving samples, need {MIN_FIT_SAMPLES}):"
            " default mounting assumed"
        )
        return None
    q_uf = qmult(qconj(qwu[idx]), qwf[idx])
    w_rel = qrotate(q_uf, gyr_f[idx]) - gyr_u[idx]
    j1, j2, diag = _fit_elbow_axes_consistent(q_uf, w_rel)
    quality.update(diag)
    given = _given_axes(axes, side)
    if given is not None:
        j1, j2 = given
        quality["axes_source"] = "heading corrector (global twist + heading search)"
    else:
        quality["axes_source"] = "relative-motion fit" + (
            f" (corrector's axes not identified: {axes.message})" if axes is not None else ""
        )
    if diag["pronation_information_rad_s"] < MIN_FLEXION_INFORMATION_RAD_S:
        j2 = X_AXIS.copy()  # pronation not exercised: the forearm band's x is its long axis (prior)
        quality["pronation_axis"] = "prior (forearm band x): the motion did not exercise pronation"
    if given is not None:  # the fit quality of the axes actually used
        r = np.einsum("ij,j->i", np.cross(qrotate(q_uf, j2), w_rel), j1)
        diag["residual_rms_rad_s"] = float(np.sqrt(np.mean(r * r)))
        quality["residual_rms_rad_s"] = diag["residual_rms_rad_s"]
    fit_quality = 1.0 - diag["residual_rms_rad_s"] / max(diag["relative_rate_rms_rad_s"], 1e-9)
    quality["elbow_fit_quality"] = fit_quality
    lever = _lever_arm_cue(acc_u[idx], gyr_u[idx], qwu[idx])
    signs, info = _choose_signs(j1, j2, qwu[uni], qwf[uni], lever)
    quality.update(info)
    problems = []
    if given is None and diag["flexion_information_rad_s"] < MIN_FLEXION_INFORMATION_RAD_S:
        problems.append(
            f"the motion did not identify the flexion axis (information "
            f"{diag['flexion_information_rad_s']:.3f} < {MIN_FLEXION_INFORMATION_RAD_S} rad/s:"
            " bend the elbow)"
        )
    if fit_quality < MIN_ELBOW_FIT_QUALITY:
        problems.append(f"poor 2-DoF elbow fit (quality {fit_quality:.2f} < {MIN_ELBOW_FIT_QUALITY})")
    if not info["sign_consistent"]:
        problems.append("the axis-sign cues (elbow range, gravity, lever arm, carrying angle) disagree")
    q_hu, q_ff = _mountings_from_axes(j1, j2, *signs)
    _, carrying, _ = elbow_angles_from_quat_mean(q_hu, q_ff, qwu[uni], qwf[uni])
    quality["carrying_deg"] = math.degrees(carrying)
    if abs(carrying) > MAX_CARRYING_RAD:
        problems.append(f"implausible carrying angle {math.degrees(carrying):.0f} deg")
    if problems:
        quality["flexion_excited"] = False
        quality["message"] = "; ".join(problems) + ": default mounting assumed"
        return None
    quality["flexion_excited"] = True
    quality["x_proximal_upper"] = bool(signs[0] < 0)
    quality["x_proximal_forearm"] = bool(signs[2] < 0)
    quality["message"] = "mountings from the elbow's flexion and pronation axes"
    return q_hu, q_ff


def _given_axes(axes: Elbow2DofAxes | None, side: str) -> tuple[FloatArray, FloatArray] | None:
    """The corrector's ``(flexion_upper, pronation_forearm)`` as unit vectors in the (mirrored for a left
    arm) sensor frames, the pronation axis along the band's +x, or None when absent, not identified or
    not finite. Their signs are decided later by :func:`_choose_signs`."""
    if axes is None or not axes.excited:
        return None
    j1 = np.asarray(axes.flexion_upper, float)
    j2 = np.asarray(axes.pronation_forearm, float)
    if j1.shape != (3,) or j2.shape != (3,):
        raise ValueError(
            "axes.flexion_upper and axes.pronation_forearm must be 3-vectors,"
            f" got shapes {j1.shape} and {j2.shape}"
        )
    if not (np.all(np.isfinite(j1)) and np.all(np.isfinite(j2))):
        return None
    j1 = _unit(_side_v(j1, side), "axes.flexion_upper")
    j2 = _unit(_side_v(j2, side), "axes.pronation_forearm")
    return j1, (j2 if float(j2 @ X_AXIS) >= 0 else -j2)


def elbow_angles_from_quat_mean(
    q_hu: FloatArray, q_ff: FloatArray, qwu: FloatArray, qwf: FloatArray
) -> tuple[float, float, float]:
    """Median ISB elbow angles ``(flexion, carrying, pronation)`` (rad) for given mountings."""
    from armtrack.core.anatomy import elbow_angles_from_quat

    q_hf = qmult(qmult(q_hu, qmult(qconj(qwu), qwf)), qconj(q_ff))
    f, c, p = elbow_angles_from_quat(q_hf)
    return float(np.median(f)), float(np.median(c)), float(np.median(p))


def _auto_gyro_only(
    gyr_u_all: FloatArray,
    gyr_f_all: FloatArray,
    acc_u: FloatArray,
    acc_f: FloatArray,
    uni: NDArray[np.int_],
    q_hu: FloatArray,
    q_ff: FloatArray,
    flexion_pronation_rad: float,
    quality: dict[str, Any],
) -> FloatArray:
    """Upper band mounting from the gyro-only hinge fit (no orientations), or ``q_hu`` unchanged."""
    gyr_u, gyr_f = gyr_u_all[uni], gyr_f_all[uni]
    ok = np.all(np.isfinite(gyr_u), axis=1) & np.all(np.isfinite(gyr_f), axis=1)
    excitation = (
        float(np.sqrt(np.mean((np.linalg.norm(gyr_f[ok], axis=1) - np.linalg.norm(gyr_u[ok], axis=1)) ** 2)))
        if ok.any()
        else 0.0
    )
    quality["flexion_excitation_rad_s"] = excitation
    quality["flexion_excited"] = bool(excitation >= FLEXION_EXCITATION_MIN_RAD_S)
    if not quality["flexion_excited"]:
        quality["message"] = "elbow barely moved: default mounting assumed"
        return q_hu
    base = Calibration(q_hu, q_ff, method="auto")
    try:
        cal = calibrate_functional(
            flexion={"gyr_upper": gyr_u, "gyr_forearm": gyr_f, "acc_upper": acc_u, "acc_forearm": acc_f},
            base=base,
            side="right",  # data already mirrored: run as a right arm
            flexion_pronation_rad=flexion_pronation_rad,
        )
    except ValueError as exc:
        quality["flexion_excited"] = False
        quality["message"] = f"flexion axis not estimated: {exc}; default mounting assumed"
        return q_hu
    quality.update({k: v for k, v in cal.quality.items() if k.startswith("flexion")})
    if cal.quality.get("flexion_hinge_quality", 0.0) < MIN_HINGE_QUALITY:
        quality["flexion_excited"] = False
        quality["message"] = (
            "elbow motion does not fit a hinge (pronation during flexion, or too little upper-arm "
            "motion): default mounting assumed"
        )
        return q_hu
    quality["message"] = "upper band twist from the gyro-only hinge fit (no orientations given)"
    return cal.q_humerus_from_upper_sensor


def _finish_auto(
    qwu: FloatArray | None,
    uni: NDArray[np.int_],
    side: str,
    height_m: float,
    q_hu: FloatArray,
    q_ff: FloatArray,
    gyr_u: FloatArray,
    quality: dict[str, Any],
) -> Calibration:
    """Step 5 of :func:`auto_calibration` (reference heading, on the uniform subsample ``uni``; ``qwu``
    already mirrored, ``gyr_u`` the upper gyro at ``uni``) and the result."""
    lengths = segment_lengths(height_m)
    heading = 0.0
    quality["heading_source"] = "none (0)"
    if qwu is not None:
        q_wh = qmult(qwu[uni], qconj(q_hu))
        y_w = qrotate(q_wh, Y_AXIS)
        x_w = qrotate(q_wh, X_AXIS)
        hang = (
            (y_w[:, 2] > math.cos(HANGING_MAX_RAD))
            & np.all(np.isfinite(x_w), axis=1)
            & (row_norm(gyr_u) < STATIC_GYR_MAX_RAD_S)
        )
        sel = x_w[hang] if hang.sum() >= 10 else x_w[np.all(np.isfinite(x_w), axis=1)]
        if len(sel):
            h = math.atan2(float(np.sum(sel[:, 1])), float(np.sum(sel[:, 0])))
            heading = h if side == "right" else -h
            quality["heading_source"] = (
                "humerus X while hanging still" if hang.sum() >= 10 else "humerus X, all samples"
            )
    return Calibration(q_hu, q_ff, heading, lengths.upper_arm_m, lengths.forearm_m, side, "auto", quality)
