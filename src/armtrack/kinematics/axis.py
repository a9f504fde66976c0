"""Elbow axis estimation from natural motion (no magnetometer, no special movement needed).

Conventions: gyroscope rates in rad/s in each sensor's own frame, ``(N, 3)``; orientations
``q_world_from_<sensor>`` scalar first ``(N, 4)`` (world z up, heading arbitrary); axes are unit
vectors in the sensor frames.

**Hinge (1 DoF)** — Seel, Raisch, Schauer, "IMU-based joint angle measurement for gait analysis",
Sensors 14(4), 2014: for a hinge with axis ``j_upper`` (upper sensor frame) and ``j_forearm`` (forearm
sensor frame), the part of each sensor's angular rate perpendicular to the joint axis is the same
rotation seen from both sides, so at every sample ``|w_u x j_u| = |w_f x j_f|``. We minimise the
robust (Cauchy) sum of squared residuals ``e_t = |w_u x j_u| - |w_f x j_f|`` (rad/s) by Gauss-Newton
on the two spheres, from several starts. The residual does not depend on orientations, so it is
free of heading drift. The gyro constraint cannot tell the sign of an axis; we fix the relative sign
with the orientations (heading-free): the world directions ``q_world_from_upper j_u`` and
``q_world_from_forearm j_f`` of one physical axis must have the same vertical component.

**Quality and excitation.** ``residual_rms_rad_s`` is the rms of ``e_t`` over the moving samples;
``information_rad_s`` is ``sqrt`` of the smallest eigenvalue of the Gauss-Newton normal matrix divided
by the sample count: how strongly the data pin down the least constrained axis direction (a rate, rad/s).
The axes are ``excited`` when the recording holds at least :data:`MIN_MOVING_S` seconds of motion
and ``information_rad_s >= MIN_INFORMATION_RAD_S`` (motion of the upper arm about at least two
directions besides the joint axis — pure flexion with a still upper arm does not identify the axes).
``quality`` in ``[0, 1]`` is ``1 - residual_rms / rms(|w|)``; below :data:`MIN_QUALITY` the joint
does not behave like a hinge (soft mounting, a second DoF, or a wrong pairing of sensors).

**Elbow (2 DoF)** — flexion axis fixed in the upper-arm sensor, pronation axis fixed in the forearm
sensor (Laidig, Müller, Seel 2017; Laidig et al., EMBC 2019). :func:`estimate_elbow_axes` returns the
flexion axis from the hinge fit of the motion without pronation and the pronation axis as the forearm
band's long axis refined by the direction of the forearm's rotation relative to the upper arm; it is
meant as a starting guess that :func:`armtrack.kinematics.heading.correct_heading_offline` refines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.arrays import check_series as _check_rates
from armtrack.core.arrays import row_norm
from armtrack.core.quat import qrotate
from armtrack.kinematics.elbow_range import hinge_across_bands, range_verdict
from armtrack.kinematics.joint_centre import estimate_joint_centre, world_joint_forces

FloatArray = NDArray[np.float64]

#: Minimum cumulative time (s) with a noticeable angular rate for the axis estimate to be trusted.
MIN_MOVING_S = 5.0
#: Angular-rate magnitude (rad/s, ~6 deg/s) above which a sample counts as moving (well above gyro noise).
MOVING_RATE_RAD_S = 0.1
#: Minimum ``information_rad_s`` (rad/s) for ``excited``: ~3 deg/s of rms rate about the weakest direction.
MIN_INFORMATION_RAD_S = 0.05
#: Minimum ``quality`` for a joint to be called a hinge.
MIN_QUALITY = 0.6
#: Cauchy scale of the gyro residual (rad/s): residuals well above it (soft tissue, impacts) count less.
CAUCHY_SCALE_RAD_S = 0.3
#: At most this many samples enter the fit (evenly spaced selection of the moving samples).
MAX_FIT_SAMPLES = 4000


@dataclass
class HingeAxes:
    """A hinge's axis in both sensor frames (unit vectors) and how much to trust it (module docstring)."""

    j_upper: FloatArray
    j_forearm: FloatArray
    quality: float
    excited: bool
    message: str
    residual_rms_rad_s: float = float("nan")
    information_rad_s: float = float("nan")


@dataclass
class ElbowAxes:
    """The 2-DoF elbow: flexion axis in the upper sensor frame, pronation axis in the forearm sensor frame.

    ``carrying_cos`` is the cosine of the constant angle between the two axes' world directions
    (``cos(90 deg - carrying angle)``-like; 0 for perpendicular axes).
    """

    flexion_upper: FloatArray
    pronation_forearm: FloatArray
    quality: float
    excited: bool
    message: str
    carrying_cos: float = 0.0


def _unit(v: ArrayLike) -> FloatArray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("axis must not be the zero vector")
    return v / n


def _cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a x b`` for two 3-vectors (``np.cross``'s arithmetic without its per-call overhead)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _tangent_basis(j: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors perpendicular to ``j`` and to each other."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(j[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    c = _cross3(j, helper)
    b1 = c / math.sqrt(float(c @ c))
    return b1, _cross3(j, b1)


def _cross_norm_and_grad(w: FloatArray, j: FloatArray, b1: FloatArray, b2: FloatArray, ww: FloatArray):
    """``|w x j|`` (N,) and its derivative along the tangent directions b1, b2 (N, 2).

    ``j``, ``b1``, ``b2`` orthonormal, ``ww`` = ``|w|^2`` (N,). By Lagrange's identity
    ``|w x j|^2 = |w|^2 - (w.j)^2`` and ``(w x j).(w x b) = -(w.b)(w.j)`` for ``b`` perpendicular to
    ``j``, so ``d|w x j|/dj . b = -(w.b)(w.j) / |w x j|``: three dot products per sample, no cross
    products (the hinge fit's hot loop).
    """
    p = w @ np.stack([j, b1, b2], axis=1)
    wj = p[:, 0]
    n = np.sqrt(np.maximum(ww - wj * wj, 0.0))
    ns = np.maximum(n, 1e-9)
    return n, -(p[:, 1:] * (wj / ns)[:, None])


def _fit_from(w_u: FloatArray, w_f: FloatArray, ju: FloatArray, jf: FloatArray, iters: int = 30):
    """Gauss-Newton with Cauchy weights on the two spheres; returns (ju, jf, cost, JtJ/N, residuals)."""
    lam = 1e-3
    s2 = CAUCHY_SCALE_RAD_S**2
    ww_u = np.einsum("ij,ij->i", w_u, w_u)
    ww_f = np.einsum("ij,ij->i", w_f, w_f)

    def evaluate(ju: FloatArray, jf: FloatArray):
        bu1, bu2 = _tangent_basis(ju)
        bf1, bf2 = _tangent_basis(jf)
        nu, gu = _cross_norm_and_grad(w_u, ju, bu1, bu2, ww_u)
        nf, gf = _cross_norm_and_grad(w_f, jf, bf1, bf2, ww_f)
        e = nu - nf
        J = np.concatenate([gu, -gf], axis=1)
        cost = float(np.sum(np.log1p(e * e / s2)))
        return e, J, cost, (bu1, bu2, bf1, bf2)

    e, J, cost, basis = evaluate(ju, jf)
    for _ in range(iters):
        wts = 1.0 / (1.0 + e * e / s2)
        A = (J * wts[:, None]).T @ J
        g = (J * wts[:, None]).T @ e
        improved = False
        for _ in range(8):
            step = -np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-9), g)
            bu1, bu2, bf1, bf2 = basis
            ju_n = _unit(ju + step[0] * bu1 + step[1] * bu2)
            jf_n = _unit(jf + step[2] * bf1 + step[3] * bf2)
            e_n, J_n, cost_n, basis_n = evaluate(ju_n, jf_n)
            if cost_n < cost:
                ju, jf, e, J, basis = ju_n, jf_n, e_n, J_n, basis_n
                done = cost - cost_n < 1e-10 * max(cost, 1.0)
                cost = cost_n
                lam = max(lam / 3, 1e-7)
                improved = True
                break
            lam *= 5
        if not improved or done:
            break
    return ju, jf, cost, (J.T @ J) / len(e), e


def moving_mask(w_u: FloatArray, w_f: FloatArray) -> NDArray[np.bool_]:
    """Samples where either sensor turns faster than :data:`MOVING_RATE_RAD_S` (``(N, 3)`` rad/s each)."""
    return (row_norm(w_u) > MOVING_RATE_RAD_S) | (row_norm(w_f) > MOVING_RATE_RAD_S)


def fix_axis_signs(
    j_upper: FloatArray,
    j_forearm: FloatArray,
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    gyr_upper_rad_s: ArrayLike | None = None,
    gyr_forearm_rad_s: ArrayLike | None = None,
    acc_upper_m_s2: ArrayLike | None = None,
    acc_forearm_m_s2: ArrayLike | None = None,
    dt_s: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Flip ``j_forearm`` if needed so that both axes are one physical direction.

    First test (heading-free): the world directions ``q_world_from_upper j_u`` and
    ``q_world_from_forearm j_f`` must share their vertical component. It is decisive unless the
    axis stays near horizontal. A horizontal axis fits both signs, with headings 180 deg apart; then,
    with gyroscopes given, each sign's per-sample heading match (``Rz(d_t) a_f = a_u``) is scored by
    how far it leaves the world relative angular rate ``Rz(d_t) q_f w_f - q_u w_u`` from parallel to
    the axis, as a hinge requires. That test is weak when the two segments turn together mostly about
    the vertical (a turn about the vertical looks the same after a 180 deg heading flip). With
    accelerometers (and ``dt_s``) given, the joint centre's specific force, one physical vector seen
    from both sensors (:mod:`armtrack.kinematics.joint_centre`), is scored the same way on its
    horizontal part, which a heading flip reverses. The sign kept is the one with the smaller product
    of the scores' ratios (each test's evidence counted once, scale-free). Before those two, where the
    axis lies across both bands' x (an elbow with Myo-like bands) and ``dt_s`` is given, the elbow's
    range of motion decides when it can (:func:`range_sign`): the wrong sign bends the elbow past the
    upper arm when the arm is raised.
    """
    q_u = np.asarray(q_world_from_upper, dtype=float)
    q_f = np.asarray(q_world_from_forearm, dtype=float)
    decisive, zz_sum = _vertical_sign_test(j_upper, j_forearm, q_u, q_f)
    if decisive or gyr_upper_rad_s is None or gyr_forearm_rad_s is None:
        return (j_upper, -j_forearm) if zz_sum < 0 else (j_upper, j_forearm)
    by_range = range_sign(j_upper, j_forearm, q_u, q_f, dt_s)
    if by_range:
        return (j_upper, j_forearm) if by_range > 0 else (j_upper, -j_forearm)
    rates_accs = (gyr_upper_rad_s, gyr_forearm_rad_s, acc_upper_m_s2, acc_forearm_m_s2, dt_s)
    evidence = sum(horizontal_sign_evidence(j_upper, j_forearm, q_u, q_f, *rates_accs))
    return (j_upper, j_forearm) if evidence <= 0 else (j_upper, -j_forearm)


def _vertical_sign_test(
    j_upper: FloatArray, j_forearm: FloatArray, q_u: FloatArray, q_f: FloatArray
) -> tuple[bool, float]:
    """The heading-free sign test of :func:`fix_axis_signs`: whether the two world axes' shared
    vertical components decide the relative sign, and their summed product (negative: flip)."""
    zz = qrotate(q_u, j_upper)[:, 2] * qrotate(q_f, j_forearm)[:, 2]
    decisive = abs(float(np.sum(zz))) > 0.5 * float(np.sum(np.abs(zz))) and float(np.mean(np.abs(zz))) > 0.02
    return decisive, float(np.sum(zz))


def horizontal_sign_undecided(
    j_upper: FloatArray,
    j_forearm: FloatArray,
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    gyr_upper_rad_s: ArrayLike,
    gyr_forearm_rad_s: ArrayLike,
    acc_upper_m_s2: ArrayLike | None = None,
    acc_forearm_m_s2: ArrayLike | None = None,
    dt_s: float | None = None,
) -> bool:
    """Whether the relative sign of ``j_forearm`` is a horizontal axis's guess rather than a
    decision: the vertical test does not decide it and the two horizontal tests
    (:func:`horizontal_sign_evidence`) favour it by less than :data:`SIGN_DECIDED_RATIO` (the product
    of their score ratios), and the elbow's range of motion does not decide it (:func:`range_sign`)."""
    q_u = np.asarray(q_world_from_upper, dtype=float)
    q_f = np.asarray(q_world_from_forearm, dtype=float)
    if _vertical_sign_test(j_upper, j_forearm, q_u, q_f)[0] or range_sign(j_upper, j_forearm, q_u, q_f, dt_s):
        return False
    rates_accs = (gyr_upper_rad_s, gyr_forearm_rad_s, acc_upper_m_s2, acc_forearm_m_s2, dt_s)
    evidence = sum(horizontal_sign_evidence(j_upper, j_forearm, q_u, q_f, *rates_accs))
    return evidence > -math.log(SIGN_DECIDED_RATIO)


#: Samples where both world axes lie at least 30 deg from the vertical enter the range test (there
#: the heading that aligns them is well defined).
RANGE_MIN_HORIZONTAL = 0.5


def range_sign(
    j_upper: FloatArray, j_forearm: FloatArray, q_u: FloatArray, q_f: FloatArray, dt_s: float | None
) -> int:
    """The elbow's range of motion on a hinge axis's relative sign
    (:func:`armtrack.kinematics.elbow_range.range_verdict`): ``+1`` keeps ``j_forearm``, ``-1`` flips
    it, ``0`` cannot tell, or the test does not apply (the axis not across both bands' x:
    :func:`~armtrack.kinematics.elbow_range.hinge_across_bands`; no ``dt_s``). Each sample's heading
    is the one that aligns the two world axes (``q_*`` (N, 4), ``dt_s`` their step)."""
    if dt_s is None or not hinge_across_bands(j_upper, j_forearm):
        return 0
    a_u = qrotate(q_u, j_upper)
    a_f = qrotate(q_f, j_forearm)
    ok = (np.hypot(a_u[:, 0], a_u[:, 1]) > RANGE_MIN_HORIZONTAL) & (
        np.hypot(a_f[:, 0], a_f[:, 1]) > RANGE_MIN_HORIZONTAL
    )
    if not ok.any():
        return 0
    d = np.arctan2(a_u[ok, 1], a_u[ok, 0]) - np.arctan2(a_f[ok, 1], a_f[ok, 0])
    return range_verdict(float(ok.sum()) * dt_s, q_u[ok], q_f[ok], d, j_upper)


#: A horizontal axis's relative sign counts as decided when the sign tests' score ratios favour it by
#: at least this product: the scores are sums of residual sizes, the wrong sign's the right one's plus
#: twice the reversed signal, so 2 is that reversal as large as the residual (signal to noise 1, as
#: the 2-DoF twin test's ``elbow_twin.ACC_REVERSAL_RATIO``).
SIGN_DECIDED_RATIO = 2.0


def horizontal_sign_evidence(
    j_upper: FloatArray,
    j_forearm: FloatArray,
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    gyr_upper_rad_s: ArrayLike,
    gyr_forearm_rad_s: ArrayLike,
    acc_upper_m_s2: ArrayLike | None = None,
    acc_forearm_m_s2: ArrayLike | None = None,
    dt_s: float | None = None,
) -> tuple[float, float]:
    """``log(score(+) / score(-))`` of the rate test and of the acceleration test (:func:`fix_axis_signs`).

    ``+`` keeps ``j_forearm``, ``-`` flips it; a negative figure favours keeping it, near 0 means the
    test cannot tell. The acceleration figure is 0 without accelerometers or when the joint centre
    cannot be fitted (too little rotation); either figure is 0 for non-finite input and bounded by
    ``log(1e9)`` in size.
    """
    q_u = np.asarray(q_world_from_upper, dtype=float)
    q_f = np.asarray(q_world_from_forearm, dtype=float)
    g_u = np.asarray(gyr_upper_rad_s, dtype=float)
    g_f = np.asarray(gyr_forearm_rad_s, dtype=float)
    a_u = qrotate(q_u, j_upper)
    a_f = qrotate(q_f, j_forearm)
    w_u = qrotate(q_u, g_u)
    w_f = qrotate(q_f, g_f)
    hu = np.hypot(a_u[:, 0], a_u[:, 1])
    c_u = c_f = None
    if acc_upper_m_s2 is not None and acc_forearm_m_s2 is not None and dt_s is not None:
        # no axes given: their shift along the axis would use the very sign under test; the fit's
        # prior alone already puts both positions at one physical point of the axis line
        jc = estimate_joint_centre(acc_upper_m_s2, g_u, acc_forearm_m_s2, g_f, dt_s)
        if jc.message == "ok":  # else too little rotation: no acceleration evidence
            c_u, c_f = world_joint_forces(q_u, q_f, acc_upper_m_s2, g_u, acc_forearm_m_s2, g_f, jc, dt_s)
    scores: list[tuple[float, float]] = []
    for s in (1.0, -1.0):
        d = np.arctan2(a_u[:, 1], a_u[:, 0]) - np.arctan2(s * a_f[:, 1], s * a_f[:, 0])
        c, sn = np.cos(d), np.sin(d)
        wf = np.stack([c * w_f[:, 0] - sn * w_f[:, 1], sn * w_f[:, 0] + c * w_f[:, 1], w_f[:, 2]], axis=1)
        rate_score = float(np.sum(hu * np.linalg.norm(np.cross(wf - w_u, a_u), axis=1)))
        acc_score = 1.0
        if c_u is not None and c_f is not None:
            cf = np.stack([c * c_f[:, 0] - sn * c_f[:, 1], sn * c_f[:, 0] + c * c_f[:, 1]], axis=1)
            acc_score = float(np.sum(hu * np.linalg.norm(cf - c_u[:, :2], axis=1)))
        scores.append((rate_score, acc_score))

    def log_ratio(k: int) -> float:
        keep, flip = scores[0][k], scores[1][k]
        if not (np.isfinite(keep) and np.isfinite(flip)):
            return 0.0  # non-finite input: no evidence either way
        floor = 1e-9 * max(keep, flip, 1e-300)  # noise-free data: bounded, so one test cannot veto
        return float(np.log(max(keep, floor)) - np.log(max(flip, floor)))

    return log_ratio(0), log_ratio(1)


def estimate_hinge_axes(
    gyr_upper_rad_s: ArrayLike,
    gyr_forearm_rad_s: ArrayLike,
    q_world_from_upper: ArrayLike | None = None,
    q_world_from_forearm: ArrayLike | None = None,
    acc_upper_m_s2: ArrayLike | None = None,
    acc_forearm_m_s2: ArrayLike | None = None,
    dt_s: float = 0.02,
    j_init: tuple[ArrayLike, ArrayLike] | None = None,
) -> HingeAxes:
    """Estimate a hinge's axis in both sensor frames from any motion (see module docstring).

    The axes are fitted on the gyroscopes alone (heading-free and robust to the soft-tissue
    accelerations of armbands); ``acc_*``, when given, help only to tell the relative sign of a
    near-horizontal axis (:func:`fix_axis_signs`). ``dt_s`` converts the count
    of moving samples into seconds for the excitation check. ``j_init`` adds a starting guess.
    """
    w_u = _check_rates("gyr_upper_rad_s", gyr_upper_rad_s)
    w_f = _check_rates("gyr_forearm_rad_s", gyr_forearm_rad_s, len(w_u))
    moving = moving_mask(w_u, w_f)
    moving_s = float(moving.sum()) * dt_s
    idx = np.flatnonzero(moving)
    if len(idx) < 20:
        return HingeAxes(
            j_upper=np.array([0.0, 0.0, 1.0]),
            j_forearm=np.array([0.0, 0.0, 1.0]),
            quality=0.0,
            excited=False,
            message=f"no motion: only {len(idx)} samples above {MOVING_RATE_RAD_S} rad/s; axes not estimated",
        )
    if len(idx) > MAX_FIT_SAMPLES:
        idx = idx[np.linspace(0, len(idx) - 1, MAX_FIT_SAMPLES).astype(int)]
    wu, wf = w_u[idx], w_f[idx]
    starts: list[tuple[FloatArray, FloatArray]] = []
    if j_init is not None:
        starts.append((_unit(j_init[0]), _unit(j_init[1])))
    eye = np.eye(3)
    for a in range(3):
        for b in range(3):
            starts.append((eye[a] + 0.1 * eye[(a + 1) % 3], eye[b] + 0.1 * eye[(b + 2) % 3]))
    best = None
    for ju0, jf0 in starts:
        res = _fit_from(wu, wf, _unit(ju0), _unit(jf0))
        if best is None or res[2] < best[2]:
            best = res
    assert best is not None
    ju, jf, _, info, e = best
    if q_world_from_upper is not None and q_world_from_forearm is not None:
        ju, jf = fix_axis_signs(
            ju, jf, q_world_from_upper, q_world_from_forearm, w_u, w_f, acc_upper_m_s2, acc_forearm_m_s2, dt_s
        )
        sign_note = ""
    else:
        sign_note = "; relative axis sign not fixed (no orientations given)"
    resid = float(np.sqrt(np.mean(e * e)))
    rate = float(np.sqrt(np.mean(np.sum(wu * wu, axis=1) + np.sum(wf * wf, axis=1)) / 2))
    quality = float(np.clip(1.0 - resid / max(rate, 1e-9), 0.0, 1.0))
    information = float(np.sqrt(max(np.linalg.eigvalsh(info)[0], 0.0)))
    excited = moving_s >= MIN_MOVING_S and information >= MIN_INFORMATION_RAD_S
    problems = []
    if moving_s < MIN_MOVING_S:
        problems.append(f"only {moving_s:.1f} s of motion (need {MIN_MOVING_S:.0f} s)")
    if information < MIN_INFORMATION_RAD_S:
        problems.append(
            f"motion did not excite the axes (information {information:.3f} < {MIN_INFORMATION_RAD_S} rad/s:"
            " move the upper arm in several directions while bending the elbow)"
        )
    if quality < MIN_QUALITY:
        problems.append(f"poor hinge fit (quality {quality:.2f} < {MIN_QUALITY}): soft mounting or a 2nd DoF")
    msg = "ok" if not problems else "; ".join(problems)
    return HingeAxes(
        j_upper=ju,
        j_forearm=jf,
        quality=quality,
        excited=bool(excited),
        message=msg + sign_note,
        residual_rms_rad_s=resid,
        information_rad_s=information,
    )


def estimate_elbow_axes(
    gyr_upper_rad_s: ArrayLike,
    gyr_forearm_rad_s: ArrayLike,
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    acc_upper_m_s2: ArrayLike | None = None,
    acc_forearm_m_s2: ArrayLike | None = None,
    dt_s: float = 0.02,
    pronation_guess_forearm: ArrayLike = (1.0, 0.0, 0.0),
) -> ElbowAxes:
    """Starting guess of the 2-DoF elbow axes (flexion in the upper frame, pronation in the forearm frame).

    The pronation axis is the forearm's long axis; for a Myo it is close to sensor x
    (``pronation_guess_forearm``). The forearm's angular rate along that axis, minus the upper arm's
    contribution, is the pronation rate; the flexion axis is the hinge fit of the remaining rates.
    ``acc_*`` are not used: the 2-DoF constraint ``a1 . Rz(delta) a2 = c`` is blind to the flexion
    axis's sign (a flip flips the fitted ``c``, not ``delta``), and the joint centre's acceleration
    would need the true forearm rates, not the pronation-free ones fitted here.
    Returns the axes with the hinge fit's quality figures; the heading correction refines both axes.
    """
    w_u = _check_rates("gyr_upper_rad_s", gyr_upper_rad_s)
    w_f = _check_rates("gyr_forearm_rad_s", gyr_forearm_rad_s, len(w_u))
    j2 = _unit(pronation_guess_forearm)
    # Remove the pronation rate (component along the long axis) from the forearm's rate: what remains
    # is the rate the hinge fit can explain (the upper arm's rate plus flexion), approximately.
    w_f_noprono = w_f - np.outer(w_f @ j2, j2)
    hinge = estimate_hinge_axes(w_u, w_f_noprono, q_world_from_upper, q_world_from_forearm, dt_s=dt_s)
    j1 = hinge.j_upper
    return ElbowAxes(
        flexion_upper=j1,
        pronation_forearm=j2,
        quality=hinge.quality,
        excited=hinge.excited,
        message=hinge.message,
        carrying_cos=0.0,
    )
