"""Joint-centre position from two IMUs, and each sensor's acceleration moved to the joint centre.

Conventions: rates rad/s and accelerometer specific force m/s^2 in each sensor's own frame, ``(N, 3)``;
``r_upper`` / ``r_forearm`` (m) the joint centre's position relative to each sensor, in that sensor's
frame. For a point ``p`` on a rigid body carrying the sensor at ``s``, with ``r = p - s``:

    ``acc(p) = acc(s) + Gamma(r)``,  ``Gamma(r) = w x (w x r) + w_dot x r``

(gravity is uniform, so the same holds for the specific force the accelerometer measures).
The joint centre is one point of both segments, so its specific force has one magnitude seen from
both sides (Seel, Schauer, Raisch, "Joint axis and position estimation from inertial measurement data
by exploiting kinematic constraints", IEEE CCA 2012; Seel, Raisch, Schauer, Sensors 14(4), 2014):

    ``|a_u + Gamma_u(r_u)| = |a_f + Gamma_f(r_f)|``

which is heading- and orientation-free. :func:`estimate_joint_centre` minimises the robust (Cauchy) sum
of squared differences over ``(r_u, r_f)`` by Levenberg-Marquardt, with a weak prior towards the sensors
(:data:`PRIOR_STD_M`) and the result bounded to :data:`MAX_DISTANCE_M` (segments are shorter). For a
hinge any point on the axis is a joint centre: with the axes given, both positions are shifted along
their axes to the point nearest the two sensors (as in Seel 2014).

:func:`joint_centre_acceleration` returns ``a + Gamma(r)``: the joint centre's specific force in each
sensor frame. Fed to a 6D orientation filter instead of the sensor's own accelerometer, both filters
then see the *same* physical vector (the joint's), free of the sensors' own centripetal and tangential
accelerations, so the non-gravitational part that leaks into each inclination becomes common to both
and largely cancels in the relative orientation. ``w_dot`` is a central difference offline and a
backward difference causally (``causal=True``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.arrays import check_series as _check
from armtrack.core.quat import qrotate

FloatArray = NDArray[np.float64]

#: Cauchy scale of the magnitude residual (m/s^2): soft-tissue and impact accelerations count less.
CAUCHY_SCALE_M_S2 = 1.0
#: Prior standard deviation of each joint-centre position (m): arm segments are ~0.3 m long.
PRIOR_STD_M = 0.5
#: Largest accepted sensor-to-joint distance (m); beyond it the estimate is scaled back.
MAX_DISTANCE_M = 0.6
#: Samples with an angular rate above this (rad/s) enter the fit (below it Gamma carries no information).
MIN_RATE_RAD_S = 0.3
MAX_FIT_SAMPLES = 6000
ITERATIONS = 25


@dataclass
class JointCentre:
    """Result of :func:`estimate_joint_centre`: positions (m, sensor frames) and fit figures."""

    r_upper: FloatArray
    r_forearm: FloatArray
    residual_rms_m_s2: float
    n_samples: int
    message: str


def _times(t_s: ArrayLike | None, n: int) -> FloatArray | None:
    """``t_s`` as ``(n,)`` strictly increasing sample times (s), or None."""
    if t_s is None:
        return None
    t = np.asarray(t_s, dtype=float)
    if t.shape != (n,):
        raise ValueError(f"t_s must have shape ({n},), got {t.shape}")
    if n > 1 and not np.all(np.diff(t) > 0):
        raise ValueError(f"t_s must increase strictly (sample {int(np.argmax(np.diff(t) <= 0)) + 1})")
    return t


def angular_acceleration(
    gyr_rad_s: ArrayLike, dt_s: float, causal: bool = False, t_s: ArrayLike | None = None
) -> FloatArray:
    """``w_dot`` (rad/s^2, (N, 3)): central difference, or backward difference when ``causal``.

    ``t_s`` (N,) the sample times (s): the differences are over them, so a step across samples lost
    on the radio is divided by its own length; else every step is ``dt_s``."""
    w = np.asarray(gyr_rad_s, dtype=float)
    if w.ndim != 2 or w.shape[1] != 3:
        raise ValueError(f"gyr_rad_s must have shape (N, 3), got {w.shape}")
    if not dt_s > 0:
        raise ValueError(f"dt_s must be positive, got {dt_s}")
    t = _times(t_s, len(w))
    out = np.zeros_like(w)
    if len(w) < 2:
        return out
    step = np.full(len(w) - 1, float(dt_s)) if t is None else np.diff(t)
    if causal:
        out[1:] = (w[1:] - w[:-1]) / step[:, None]
    else:
        out[1:-1] = (w[2:] - w[:-2]) / (step[1:] + step[:-1])[:, None]
        out[0] = (w[1] - w[0]) / step[0]
        out[-1] = (w[-1] - w[-2]) / step[-1]
    return out


def _angular_acceleration_at(
    w: FloatArray, dt_s: float, idx: NDArray[np.intp], t: FloatArray | None = None
) -> FloatArray:
    """:func:`angular_acceleration` (central differences, one-sided at the ends) at the samples ``idx``
    (over the times ``t`` where given)."""
    n = len(w)
    out = np.zeros((len(idx), 3))
    if n < 2:
        return out

    def span(a, b):  # seconds from sample(s) a to b
        return (b - a) * dt_s if t is None else t[b] - t[a]

    inner = (idx > 0) & (idx < n - 1)
    k = idx[inner]
    out[inner] = (w[k + 1] - w[k - 1]) / span(k - 1, k + 1)[:, None]
    out[idx == 0] = (w[1] - w[0]) / span(0, 1)
    out[idx == n - 1] = (w[-1] - w[-2]) / span(n - 2, n - 1)
    return out


def gamma_matrix(w: FloatArray, w_dot: FloatArray) -> FloatArray:
    """``G`` (N, 3, 3) with ``Gamma(r) = G @ r = w x (w x r) + w_dot x r``."""
    n = len(w)

    def skew(v: FloatArray) -> FloatArray:
        S = np.zeros((n, 3, 3))
        S[:, 0, 1], S[:, 0, 2] = -v[:, 2], v[:, 1]
        S[:, 1, 0], S[:, 1, 2] = v[:, 2], -v[:, 0]
        S[:, 2, 0], S[:, 2, 1] = -v[:, 1], v[:, 0]
        return S

    Sw = skew(w)
    return Sw @ Sw + skew(w_dot)


def estimate_joint_centre(
    acc_upper_m_s2: ArrayLike,
    gyr_upper_rad_s: ArrayLike,
    acc_forearm_m_s2: ArrayLike,
    gyr_forearm_rad_s: ArrayLike,
    dt_s: float,
    j_upper: ArrayLike | None = None,
    j_forearm: ArrayLike | None = None,
    candidates: NDArray[np.intp] | None = None,
    t_s: ArrayLike | None = None,
) -> JointCentre:
    """Joint-centre positions ``r_upper``, ``r_forearm`` (m) from any motion (see module docstring).

    ``candidates``: sample indices the fit may use (default all); angular accelerations still come
    from each sample's neighbours in the full series, over the sample times ``t_s`` where given
    (:func:`angular_acceleration`).
    """
    a_u = _check("acc_upper_m_s2", acc_upper_m_s2)
    n = len(a_u)
    w_u = _check("gyr_upper_rad_s", gyr_upper_rad_s, n)
    a_f = _check("acc_forearm_m_s2", acc_forearm_m_s2, n)
    w_f = _check("gyr_forearm_rad_s", gyr_forearm_rad_s, n)
    if not dt_s > 0:
        raise ValueError(f"dt_s must be positive, got {dt_s}")
    t = _times(t_s, n)
    cand = np.arange(n) if candidates is None else np.asarray(candidates, dtype=np.intp)
    sel = cand[
        (np.linalg.norm(w_u[cand], axis=1) > MIN_RATE_RAD_S)
        | (np.linalg.norm(w_f[cand], axis=1) > MIN_RATE_RAD_S)
    ]
    if len(sel) < 50:
        z = np.zeros(3)
        return JointCentre(z, z.copy(), float("nan"), len(sel), f"too little rotation ({len(sel)} samples)")
    if len(sel) > MAX_FIT_SAMPLES:
        sel = sel[np.linspace(0, len(sel) - 1, MAX_FIT_SAMPLES).astype(int)]
    # Gamma only where the fit looks (the same differences as angular_acceleration, at those samples)
    G_u = gamma_matrix(w_u[sel], _angular_acceleration_at(w_u, dt_s, sel, t))
    G_f = gamma_matrix(w_f[sel], _angular_acceleration_at(w_f, dt_s, sel, t))
    a_u, a_f = a_u[sel], a_f[sel]
    x = np.zeros(6)
    s2 = CAUCHY_SCALE_M_S2**2
    prior = 1.0 / PRIOR_STD_M**2

    def evaluate(x: FloatArray):
        pu = a_u + G_u @ x[:3]
        pf = a_f + G_f @ x[3:]
        nu = np.linalg.norm(pu, axis=1)
        nf = np.linalg.norm(pf, axis=1)
        e = nu - nf
        J = np.concatenate(
            [
                np.einsum("ni,nij->nj", pu / np.maximum(nu, 1e-9)[:, None], G_u),
                -np.einsum("ni,nij->nj", pf / np.maximum(nf, 1e-9)[:, None], G_f),
            ],
            axis=1,
        )
        return e, J, float(np.sum(np.log1p(e * e / s2))) + prior * float(x @ x)

    e, J, cost = evaluate(x)
    lam = 1e-3
    done = False
    for _ in range(ITERATIONS):
        wts = 1.0 / (1.0 + e * e / s2)
        A = (J * wts[:, None]).T @ J / s2 + prior * np.eye(6)
        g = (J * wts[:, None]).T @ e / s2 + prior * x
        improved = False
        for _ in range(8):
            step = -np.linalg.solve(A + lam * np.diag(np.diag(A)), g)
            x_n = x + step
            e_n, J_n, cost_n = evaluate(x_n)
            if cost_n < cost:
                done = cost - cost_n < 1e-9 * max(cost, 1.0)
                x, e, J, cost = x_n, e_n, J_n, cost_n
                lam = max(lam / 3, 1e-7)
                improved = True
                break
            lam *= 5
        if not improved or done:
            break
    r_u, r_f = x[:3].copy(), x[3:].copy()
    if j_upper is not None and j_forearm is not None:
        ju = np.asarray(j_upper, float) / np.linalg.norm(j_upper)
        jf = np.asarray(j_forearm, float) / np.linalg.norm(j_forearm)
        shift = 0.5 * (r_u @ ju + r_f @ jf)
        r_u, r_f = r_u - shift * ju, r_f - shift * jf
    for r in (r_u, r_f):
        d = np.linalg.norm(r)
        if d > MAX_DISTANCE_M:
            r *= MAX_DISTANCE_M / d
    rms = float(np.sqrt(np.mean(e * e)))
    return JointCentre(r_u, r_f, rms, len(sel), "ok")


def joint_centre_acceleration(
    acc_m_s2: ArrayLike,
    gyr_rad_s: ArrayLike,
    r_m: ArrayLike,
    dt_s: float,
    causal: bool = False,
    t_s: ArrayLike | None = None,
) -> FloatArray:
    """The joint centre's specific force ``a + Gamma(r)`` (m/s^2) in the sensor frame, ``(N, 3)``
    (``w_dot`` over the sample times ``t_s`` where given)."""
    a = _check("acc_m_s2", acc_m_s2)
    w = _check("gyr_rad_s", gyr_rad_s, len(a))
    r = np.asarray(r_m, dtype=float)
    if r.shape != (3,) or not np.isfinite(r).all():
        raise ValueError(f"r_m must be a finite 3-vector (m), got {r!r}")
    return point_specific_force(a, w, angular_acceleration(w, dt_s, causal=causal, t_s=t_s), r)


def world_joint_forces(
    q_world_from_upper: ArrayLike,
    q_world_from_forearm: ArrayLike,
    acc_upper_m_s2: ArrayLike,
    gyr_upper_rad_s: ArrayLike,
    acc_forearm_m_s2: ArrayLike,
    gyr_forearm_rad_s: ArrayLike,
    jc: JointCentre,
    dt_s: float,
    causal: bool = False,
    t_s: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The joint centre's specific force (m/s^2) seen from each sensor, turned into the world by its
    ``q_world_from_*`` (N, 4): ``(b_upper, b_forearm)``, each ``(N, 3)``. With the two orientations on
    one heading the two agree (the joint centre is one point of both segments). ``t_s``: the sample
    times, for the angular accelerations (:func:`angular_acceleration`)."""
    b_u = qrotate(
        q_world_from_upper,
        joint_centre_acceleration(acc_upper_m_s2, gyr_upper_rad_s, jc.r_upper, dt_s, causal, t_s),
    )
    b_f = qrotate(
        q_world_from_forearm,
        joint_centre_acceleration(acc_forearm_m_s2, gyr_forearm_rad_s, jc.r_forearm, dt_s, causal, t_s),
    )
    return b_u, b_f


def point_specific_force(acc: FloatArray, w: FloatArray, w_dot: FloatArray, r: FloatArray) -> FloatArray:
    """``a + w x (w x r) + w_dot x r``: the specific force (m/s^2, sensor frame) at ``r`` (m) from the
    sensor, given its own specific force, rate (rad/s) and angular acceleration (rad/s^2), ``(N, 3)``."""
    return acc + np.cross(w, np.cross(w, r)) + np.cross(w_dot, r)
