"""Joint-constraint projection of the relative orientation (hinge and 2-DoF elbow).

Conventions: quaternions Hamilton, unit, scalar first ``[w, x, y, z]``;
``q_upper_from_forearm = conj(q_world_from_upper) * q_world_from_forearm`` maps forearm-sensor vectors
into the upper-arm sensor frame; axes are unit 3-vectors in the named sensor frame; angles in rad.

**Hinge (1 DoF).** A hinge with axis ``j_forearm`` (forearm frame) = ``j_upper`` (upper frame) allows
only the one-parameter family ``q_upper_from_forearm(t) = s * Rot(j_forearm, theta(t))`` with a constant
``s``. Decomposing ``s`` into swing and twist about ``j_forearm``, its twist only offsets ``theta``, so
``s`` may be taken as a pure *swing* (rotation axis perpendicular to ``j_forearm``): the shortest
rotation taking ``j_forearm`` onto ``j_upper``. The estimated relative orientation (6D filters + heading
correction) also carries off-axis errors: the filters' inclination errors, the heading residual's
off-axis part and, for a soft mount, the wobble of the sensor on its segment. :func:`project_hinge`
replaces each sample by its closest member of the family (closest in rotation angle):
``theta = twist angle of conj(s) q about j_forearm``, ``q_proj = s Rot(j_forearm, theta)``, which
removes two of the three error degrees of freedom and keeps the joint angle. The constant swing is
estimated from the data, ``j_upper = robust mean of R(q(t)) j_forearm``:

* offline: Huber-weighted mean over the whole recording; optionally (``refine_axes``) the axis pair
  that makes ``R(q(t)) j_forearm`` most constant (top singular vectors of the weighted mean rotation
  matrix: the minimum-variance swing), when the joint moved enough to identify it;
* online: a causal, Huber-weighted exponential average of the deviation ``R(q(t)) j_forearm - j_upper``
  (time constant :data:`ONLINE_TIME_CONSTANT_S`), added to the given (possibly time-varying) axes.

**Quality gate.** ``residual_rad`` is the angle between each input sample and its projection. When the
median residual exceeds :data:`MAX_MEDIAN_RESIDUAL_RAD` the data do not behave like a hinge (a second
degree of freedom, wrong axes, wrong pairing): nothing is projected (``fits=False``) and ``message``
says why. Online the gate is applied per sample on a causal running median proxy (an exponential
average of the residual).

**Elbow (2 DoF).** Flexion axis ``j1`` fixed in the upper frame, pronation axis ``j2`` in the forearm
frame: ``q_upper_from_forearm = Rot(j1, alpha) * q0 * Rot(j2, beta)``. Only the angle between ``j1``
and ``q0 j2`` (the carrying angle, cosine ``c``) is identifiable; :func:`project_elbow_2dof` estimates
``c = j1 . R(q) j2`` robustly (whole recording, or causal exponential average), builds ``q0`` as the
shortest rotation taking ``j2`` to a vector at that angle from ``j1`` (unless ``q0`` is given), and
decomposes each sample into ``alpha, beta`` (offsets depend on the ``q0`` convention).

References: the hinge family and its use as a constraint follow Laidig, Müller, Seel, "Automatic
anatomical calibration for IMU-based elbow angle measurement in disturbed magnetic fields", CDBME 3(2),
2017 and Laidig, Lehmann, Bégin, Seel, "Magnetometer-free realtime inertial motion tracking by
exploitation of kinematic constraints in 2-DoF joints", EMBC 2019 (constraints used there for heading;
here the remaining degrees of freedom are projected out).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from armtrack.core.quat import angle_between, canonical, matrix_from_quat, qconj, qmult, quat_from_axis_angle

FloatArray = NDArray[np.float64]

#: Off-hinge scatter expected of a good fit (rad): 6D inclination errors plus soft-mount wobble, ~3 deg.
HINGE_NOISE_RAD = np.deg2rad(3.0)
#: Huber threshold in units of :data:`HINGE_NOISE_RAD`.
HUBER_K = 2.5
#: Median off-hinge residual (rad) above which nothing is projected. Two 6D filters' inclination errors
#: (VQF: 0.4-0.9 deg RMSE on BROAD) leave at most ~1.5 deg off-axis in their relative orientation; a
#: larger residual is real off-axis motion (a second DoF, joint play), which a projection would erase.
MAX_MEDIAN_RESIDUAL_RAD = np.deg2rad(1.5)
#: Time constant (s) of the online swing average: many movements long, short against mounting shifts.
ONLINE_TIME_CONSTANT_S = 30.0
#: Minimum rms twist spread (rad) for ``refine_axes`` to re-estimate ``j_forearm`` (below it, poorly posed).
MIN_TWIST_SPREAD_RAD = np.deg2rad(20.0)
IRLS_ITERATIONS = 4


@dataclass
class HingeProjection:
    """Result of :func:`project_hinge`.

    ``q_rel`` (N, 4) projected ``q_upper_from_forearm`` (the input where not projected);
    ``angle_rad`` (N,) the hinge angle ``theta`` (``q_rel = swing * Rot(j_forearm, theta)``);
    ``swing`` (4,) offline or (N, 4) online; ``residual_rad`` (N,) angle input -> projection;
    ``projected`` (N,) bool, which samples were replaced; ``fits`` whether the data fit a hinge
    (offline: whole recording; online: at the last sample); ``j_upper``/``j_forearm`` the axes used.
    """

    q_rel: FloatArray
    angle_rad: FloatArray
    swing: FloatArray
    residual_rad: FloatArray
    fits: bool
    message: str
    projected: NDArray[np.bool_]
    j_upper: FloatArray
    j_forearm: FloatArray


@dataclass
class Elbow2DofProjection:
    """Result of :func:`project_elbow_2dof`: ``q_rel = Rot(j1, alpha) q0 Rot(j2, beta)``.

    ``alpha_rad``/``beta_rad`` (N,) flexion / pronation angles (offsets set by ``q0``), ``q0`` (4,)
    offline or (N, 4) online, ``carrying_cos`` the cosine of the angle between ``j1`` and ``q0 j2``
    (float offline, (N,) online); other fields as :class:`HingeProjection`.
    """

    q_rel: FloatArray
    alpha_rad: FloatArray
    beta_rad: FloatArray
    q0: FloatArray
    carrying_cos: float | FloatArray
    residual_rad: FloatArray
    fits: bool
    message: str
    projected: NDArray[np.bool_]


# ------------------------------------------------------------------------------------------ helpers


def _unit(v: ArrayLike, name: str) -> FloatArray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if v.shape[-1] != 3 or np.any(~(n > 1e-9)):
        raise ValueError(f"{name} must be non-zero 3-vector(s), got shape {v.shape}")
    return v / n


def _quats(q: ArrayLike, name: str) -> FloatArray:
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4 or len(q) == 0:
        raise ValueError(f"{name} must have shape (N, 4), got {q.shape}")
    bad = ~np.isfinite(q).all(axis=1)
    if bad.any():
        raise ValueError(f"{name} has non-finite values at sample {int(np.argmax(bad))}")
    n = np.linalg.norm(q, axis=1)
    if np.any(np.abs(n - 1) > 1e-3):
        raise ValueError(
            f"{name} is not unit at sample {int(np.argmax(np.abs(n - 1) > 1e-3))} (norm {n.max():g})"
        )
    return q / n[:, None]


def _wrap(a: FloatArray) -> FloatArray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def shortest_rotation(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Shortest rotation(s) taking unit vector(s) ``a`` onto ``b`` (axis ``a x b``); ``(…, 4)``.

    Its rotation axis is perpendicular to ``a``, so it is a pure swing about ``a``. For ``b = -a`` an
    arbitrary axis perpendicular to ``a`` is used.
    """
    a = _unit(a, "a")
    b = _unit(b, "b")
    a, b = np.broadcast_arrays(a, b)
    v = np.cross(a, b)
    sin_t = np.linalg.norm(v, axis=-1, keepdims=True)
    # the angle from atan2(|a x b|, a . b): exact near pi too, where 1 + a . b (the textbook
    # normalize([1 + a.b, a x b])) rounds to 0 and the rotation overshoots by the gap to -a
    theta = np.arctan2(sin_t, np.sum(a * b, axis=-1, keepdims=True))
    axis = np.divide(v, sin_t, out=np.zeros_like(v), where=sin_t > 1e-300)
    anti = sin_t[..., 0] < 1e-12  # parallel or antiparallel to rounding: any axis perpendicular to a
    if np.any(anti):
        perp = np.cross(a, np.array([1.0, 0.0, 0.0]))
        perp2 = np.cross(a, np.array([0.0, 1.0, 0.0]))
        perp = np.where(np.linalg.norm(perp, axis=-1, keepdims=True) > 1e-6, perp, perp2)
        perp = perp / np.linalg.norm(perp, axis=-1, keepdims=True)
        axis = np.where(anti[..., None], perp, axis)
    q = np.concatenate([np.cos(theta / 2), np.sin(theta / 2) * axis], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def swing_twist(q: ArrayLike, axis: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Split ``q`` (N, 4) into ``swing * Rot(axis, twist)``; returns ``(swing (N, 4), twist_rad (N,))``.

    ``axis`` (3,) or (N, 3) is expressed in the frame ``q`` maps *from* (right factor). The swing's
    rotation axis is perpendicular to ``axis``; ``twist`` is wrapped to ``(-pi, pi]`` and is the same for
    ``q`` and ``-q``. Where the twist is undefined (a 180 deg swing), it is 0.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    a = _unit(axis, "axis")
    p = np.sum(q[:, 1:] * a, axis=-1)
    twist = _wrap(2.0 * np.arctan2(p, q[:, 0]))
    swing = qmult(q, qconj(quat_from_axis_angle(a, twist)))
    return canonical(swing), twist


def _huber(r: FloatArray, scale: float) -> FloatArray:
    k = HUBER_K * scale
    return np.where(r <= k, 1.0, k / np.maximum(r, 1e-300))


def _causal_ema(x: FloatArray, alpha: FloatArray | float, init: FloatArray) -> FloatArray:
    """``y_t = (1 - alpha) y_{t-1} + alpha x_t`` along axis 0, ``y_{-1} = init`` (vectorised)."""
    a = float(alpha)
    zi = ((1 - a) * init)[None, ...]
    y, _ = lfilter([a], [1.0, -(1 - a)], x, axis=0, zi=zi)
    return y


def _causal_mean(x: FloatArray, alpha: float, use: NDArray[np.bool_] | None = None) -> FloatArray:
    """Causal running mean of ``x[use]`` (N,): plain mean over the first ``~1/alpha`` used samples, then
    exponential; ``inf`` before the first used sample."""
    w = np.ones(len(x)) if use is None else use.astype(float)
    num = _causal_ema(w * x, alpha, np.zeros(()))
    den = _causal_ema(w, alpha, np.zeros(()))
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.inf)


def _online_alpha(dt_s: float | None, time_constant_s: float) -> float:
    if dt_s is None or not dt_s > 0:
        raise ValueError(f"online projection needs the sample period dt_s > 0, got {dt_s}")
    if not time_constant_s > 0:
        raise ValueError(f"time_constant_s must be positive, got {time_constant_s}")
    return float(1.0 - np.exp(-dt_s / time_constant_s))


# --------------------------------------------------------------------------------------------- hinge


def _refine_offline(R: FloatArray, j_u: FloatArray, j_f: FloatArray, refine: bool):
    """Huber-IRLS estimate of the constant swing: ``j_upper`` (and ``j_forearm`` if well posed)."""
    w = np.ones(len(R))
    for _ in range(IRLS_ITERATIONS):
        M = np.einsum("n,nij->ij", w, R) / np.sum(w)
        if refine:
            U, S, Vt = np.linalg.svd(M)
            jf_new, ju_new = Vt[0], U[:, 0]
            if jf_new @ j_f < 0:
                jf_new, ju_new = -jf_new, -ju_new
            # well posed only when the joint rotated enough (mean cos of the twist well below 1)
            if 1.0 - S[1] / S[0] >= 1.0 - np.cos(MIN_TWIST_SPREAD_RAD):
                j_f = jf_new
        j_u = M @ j_f
        j_u = j_u / np.linalg.norm(j_u)
        r = np.arccos(np.clip(np.einsum("nij,j->ni", R, j_f) @ j_u, -1.0, 1.0))
        w = _huber(r, HINGE_NOISE_RAD)
    return j_u, j_f


def project_hinge(
    q_upper_from_forearm: ArrayLike,
    j_upper: ArrayLike,
    j_forearm: ArrayLike,
    *,
    online: bool = False,
    dt_s: float | None = None,
    time_constant_s: float = ONLINE_TIME_CONSTANT_S,
    refine_axes: bool = False,
    max_median_residual_rad: float = MAX_MEDIAN_RESIDUAL_RAD,
) -> HingeProjection:
    """Project relative orientations onto the hinge family ``swing * Rot(j_forearm, theta)``.

    ``q_upper_from_forearm`` (N, 4) (heading-corrected); ``j_upper`` / ``j_forearm`` the hinge axis in
    the upper / forearm sensor frame, (3,) or, online, (N, 3) per sample (NaN rows = no axes yet: the
    sample passes through). Offline the swing is one robust estimate over all samples (``refine_axes``
    also re-fits ``j_forearm``); ``online=True`` is causal (sample ``t`` uses samples ``<= t`` only) with
    an exponential average of time constant ``time_constant_s`` and needs ``dt_s``. See module docstring.
    """
    q = _quats(q_upper_from_forearm, "q_upper_from_forearm")
    n = len(q)
    R = matrix_from_quat(q)
    if not online:
        j_u = _unit(j_upper, "j_upper")
        j_f = _unit(j_forearm, "j_forearm")
        if j_u.shape != (3,) or j_f.shape != (3,):
            raise ValueError("offline projection takes one axis pair, shapes (3,)")
        j_u, j_f = _refine_offline(R, j_u, j_f, refine_axes)
        swing = shortest_rotation(j_f, j_u)
        _, theta = swing_twist(qmult(qconj(swing), q), j_f)
        q_proj = qmult(swing, quat_from_axis_angle(j_f, theta))
        res = angle_between(q, q_proj)
        med = float(np.median(res))
        fits = med <= max_median_residual_rad
        if fits:
            msg = f"hinge fits: median off-axis residual {np.rad2deg(med):.1f} deg, projected"
            out, proj = q_proj, np.ones(n, bool)
        else:
            msg = (
                f"not a hinge: median off-axis residual {np.rad2deg(med):.1f} deg > "
                f"{np.rad2deg(max_median_residual_rad):.1f} deg; relative orientation left unprojected"
            )
            out, proj = q.copy(), np.zeros(n, bool)
        return HingeProjection(out, theta, swing, res, fits, msg, proj, j_u, j_f)

    alpha = _online_alpha(dt_s, time_constant_s)
    j_u = np.broadcast_to(np.asarray(j_upper, float), (n, 3)).copy()
    j_f = np.broadcast_to(np.asarray(j_forearm, float), (n, 3)).copy()
    have = np.isfinite(j_u).all(axis=1) & np.isfinite(j_f).all(axis=1)
    j_u[~have] = [0.0, 0.0, 1.0]
    j_f[~have] = [0.0, 0.0, 1.0]
    j_u, j_f = _unit(j_u, "j_upper"), _unit(j_f, "j_forearm")
    d = np.einsum("nij,nj->ni", R, j_f) - j_u  # deviation of the measured upper-frame axis
    d[~have] = 0.0
    # robust causal average: Huber weights against the plain average up to the previous sample
    plain = _causal_ema(d, alpha, np.zeros(3))
    prev = np.vstack([np.zeros((1, 3)), plain[:-1]])
    wts = _huber(np.linalg.norm(d - prev, axis=1), HINGE_NOISE_RAD) * have
    num = _causal_ema(wts[:, None] * d, alpha, np.zeros(3))
    den = _causal_ema(wts[:, None], alpha, np.ones(1) * 1.0)  # prior: the given axes, one time constant
    u = _unit(j_u + num / np.maximum(den, 1e-12), "upper axis estimate")
    swing = shortest_rotation(j_f, u)
    _, theta = swing_twist(qmult(qconj(swing), q), j_f)
    q_proj = qmult(swing, quat_from_axis_angle(j_f, theta))
    res = angle_between(q, q_proj)
    res_avg = _causal_mean(res, alpha, have)
    proj = have & (res_avg <= max_median_residual_rad)
    out = np.where(proj[:, None], q_proj, q)
    fits = bool(proj[-1])
    msg = (
        f"online hinge projection on {proj.mean() * 100:.0f}% of samples; running residual at the end "
        f"{np.rad2deg(res_avg[-1]):.1f} deg (gate {np.rad2deg(max_median_residual_rad):.1f} deg)"
    )
    return HingeProjection(out, theta, swing, res, fits, msg, proj, u, j_f)


# ------------------------------------------------------------------------------------------- 2 DoF


def _q0_from_carrying(j1: FloatArray, j2: FloatArray, c: FloatArray) -> FloatArray:
    """Shortest rotation taking ``j2`` onto the vector at cosine ``c`` from ``j1`` nearest ``j2``."""
    c = np.clip(np.asarray(c, float), -0.999999, 0.999999)
    j1, j2 = np.broadcast_arrays(j1, j2)
    e = j2 - np.sum(j2 * j1, axis=-1, keepdims=True) * j1
    fallback = np.cross(j1, np.array([1.0, 0.0, 0.0]))
    fallback = np.where(
        np.linalg.norm(fallback, axis=-1, keepdims=True) > 1e-6, fallback, np.cross(j1, [0, 1.0, 0])
    )
    e = np.where(np.linalg.norm(e, axis=-1, keepdims=True) > 1e-6, e, fallback)
    e = e / np.linalg.norm(e, axis=-1, keepdims=True)
    target = c[..., None] * j1 + np.sqrt(1 - c[..., None] ** 2) * e
    return shortest_rotation(j2, target)


def _decompose_2dof(q: FloatArray, j1: FloatArray, j2: FloatArray, q0: FloatArray):
    """``alpha, beta`` with ``q ~ Rot(j1, alpha) q0 Rot(j2, beta)``; closed form (exact on the family)."""
    p = np.broadcast_to(np.einsum("...ij,...j->...i", matrix_from_quat(q0), j2), q[:, 1:].shape)
    v = np.einsum("nij,j->ni", matrix_from_quat(q), j2)  # = Rot(j1, alpha) p on the family
    pp = p - np.sum(p * j1, axis=1, keepdims=True) * j1
    vp = v - np.sum(v * j1, axis=1, keepdims=True) * j1
    alpha = np.arctan2(np.sum(j1 * np.cross(pp, vp), axis=1), np.sum(pp * vp, axis=1))
    rest = qmult(qconj(qmult(quat_from_axis_angle(j1, alpha), q0)), q)  # ~ Rot(j2, beta)
    _, beta = swing_twist(rest, j2)
    return alpha, beta


def project_elbow_2dof(
    q_upper_from_forearm: ArrayLike,
    j_flexion_upper: ArrayLike,
    j_pronation_forearm: ArrayLike,
    *,
    online: bool = False,
    dt_s: float | None = None,
    q0: ArrayLike | None = None,
    time_constant_s: float = ONLINE_TIME_CONSTANT_S,
    max_median_residual_rad: float = MAX_MEDIAN_RESIDUAL_RAD,
) -> Elbow2DofProjection:
    """Project relative orientations onto ``Rot(j1, alpha) q0 Rot(j2, beta)`` (2-DoF elbow).

    ``j_flexion_upper`` (3,) in the upper frame, ``j_pronation_forearm`` (3,) in the forearm frame
    (not parallel after ``q0``). ``q0`` (4,) if known; otherwise from the robust carrying cosine
    (offline: whole recording; ``online=True``: causal exponential average, needs ``dt_s``).
    """
    q = _quats(q_upper_from_forearm, "q_upper_from_forearm")
    n = len(q)
    j1 = _unit(j_flexion_upper, "j_flexion_upper")
    j2 = _unit(j_pronation_forearm, "j_pronation_forearm")
    if j1.shape != (3,) or j2.shape != (3,):
        raise ValueError("project_elbow_2dof takes one axis pair, shapes (3,)")
    c_t = np.einsum("nij,j->ni", matrix_from_quat(q), j2) @ j1
    if q0 is not None:
        q0a = _quats(np.atleast_2d(q0), "q0")[0]
        c = float(j1 @ (matrix_from_quat(q0a) @ j2))
    elif not online:
        c = float(np.median(c_t))
        for _ in range(IRLS_ITERATIONS):  # Huber mean of the cosine (sine-scaled noise)
            w = _huber(np.abs(c_t - c), HINGE_NOISE_RAD)
            c = float(np.sum(w * c_t) / np.sum(w))
        q0a = _q0_from_carrying(j1, j2, np.array(c))
    else:
        alpha_f = _online_alpha(dt_s, time_constant_s)
        # causal: start at the first sample's value, then a robust exponential average
        plain = _causal_ema(c_t, alpha_f, np.array(c_t[0]))
        prev = np.concatenate([[c_t[0]], plain[:-1]])
        w = _huber(np.abs(c_t - prev), HINGE_NOISE_RAD)
        num = _causal_ema(w * c_t, alpha_f, np.array(c_t[0]))
        den = _causal_ema(w, alpha_f, np.array(1.0))
        c = num / den
        q0a = _q0_from_carrying(j1, j2, c)
    p = matrix_from_quat(q0a) @ j2 if q0a.ndim == 1 else None
    if p is not None and np.linalg.norm(np.cross(p, j1)) < 1e-3:
        raise ValueError("flexion and (rotated) pronation axes are parallel: the 2-DoF family is degenerate")
    alpha, beta = _decompose_2dof(q, j1, j2, q0a)
    q_proj = qmult(qmult(quat_from_axis_angle(j1, alpha), q0a), quat_from_axis_angle(j2, beta))
    res = angle_between(q, q_proj)
    if online:
        res_avg = _causal_mean(res, _online_alpha(dt_s, time_constant_s))
        proj = res_avg <= max_median_residual_rad
        fits = bool(proj[-1])
        msg = f"online 2-DoF projection on {proj.mean() * 100:.0f}% of samples"
    else:
        med = float(np.median(res))
        fits = med <= max_median_residual_rad
        proj = np.full(n, fits)
        msg = (
            f"2-DoF elbow fits: median residual {np.rad2deg(med):.1f} deg"
            if fits
            else f"not a 2-DoF elbow: median residual {np.rad2deg(med):.1f} deg; left unprojected"
        )
    out = np.where(proj[:, None], q_proj, q)
    return Elbow2DofProjection(out, alpha, beta, q0a, c, res, fits, msg, proj)
