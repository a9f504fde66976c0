"""Calibration from functional movements: elbow flexion-extension and forearm pronation-supination.

* :func:`calibrate_functional`: elbow flexion-extension gives the flexion axis (humerus ``Z``) in both
  sensor frames; forearm pronation-supination gives the forearm ``Y`` in the forearm sensor frame.
  Combine with a static pose (``base``) or with the default mounting.
* :func:`hinge_axes_from_gyro`: the hinge axis in both sensor frames from the gyroscopes alone (Seel,
  Raisch, Schauer, Sensors 2014), used when no heading-consistent orientations are given; signs are
  left open.
* :func:`resolve_flexion_signs`: the signs of the hinge axes, from gravity on quasi-static samples
  (flexion inside the physiological range :data:`FLEXION_RANGE_RAD`) and the prior axes.

Movements are dicts of sensor-frame arrays in SI units (rad/s, m/s^2, scalar-first quaternions);
left-arm data are mirrored first (see :mod:`armtrack.kinematics.calibration.model`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from armtrack.core.anatomy import Y_AXIS, Z_AXIS
from armtrack.core.quat import qconj, qmult, qrotate
from armtrack.kinematics.calibration.model import (
    FLEXION_RANGE_RAD,
    Calibration,
    _check_side,
    _replace,
    _side_q,
    _side_v,
    _static_mask,
    _unit,
    align_axis,
    axis_in_sensor,
    quat_segment_from_axes,
)

FloatArray = NDArray[np.float64]

#: For the flexion sign test, gravity is trusted on samples with |acc| near g and |gyr| below this
#: (rad/s): at 1.5 rad/s the centripetal acceleration 10 cm off the axis is 0.2 m/s^2 (~1 deg).
SIGN_GYR_MAX_RAD_S = 1.5


def _principal_direction(w: FloatArray) -> tuple[FloatArray, float]:
    """Unit principal direction of angular velocities ``(N, 3)`` and the fraction of energy along it."""
    w = w[np.all(np.isfinite(w), axis=1)]
    if len(w) < 3:
        raise ValueError("need at least 3 finite angular-velocity samples for an axis")
    c = w.T @ w
    vals, vecs = np.linalg.eigh(c)
    total = float(vals.sum())
    if total <= 0:
        raise ValueError("no rotation in the movement: cannot estimate an axis")
    return vecs[:, -1], float(vals[-1] / total)


def _relative_angular_velocity(
    gyr_u: FloatArray, gyr_f: FloatArray, q_wu: FloatArray, q_wf: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Forearm-relative-to-upper angular velocity in the forearm and in the upper sensor frames."""
    q_fu = qmult(qconj(q_wf), q_wu)  # q_forearm_from_upper
    w_rel_f = gyr_f - qrotate(q_fu, gyr_u)
    w_rel_u = qrotate(qconj(q_fu), w_rel_f)
    return w_rel_f, w_rel_u


def _sph(a: FloatArray) -> FloatArray:
    return np.array([math.cos(a[0]) * math.cos(a[1]), math.cos(a[0]) * math.sin(a[1]), math.sin(a[0])])


def _hemisphere_directions(n: int) -> FloatArray:
    """``n`` nearly uniform unit vectors on the upper hemisphere ``z >= 0`` (Fibonacci lattice), ``(n, 3)``.

    Enough for sign-blind axis searches: ``j`` and ``-j`` are the same candidate."""
    k = np.arange(n) + 0.5
    z = k / n
    r = np.sqrt(1.0 - z * z)
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


#: Directions per sensor in the coarse global search of :func:`hinge_axes_from_gyro` (~11 deg apart).
HINGE_GRID_DIRECTIONS = 300
#: Best distinct grid cells refined by least squares (besides the prior start).
HINGE_GRID_STARTS = 4
#: Grid cells closer than this (rad) to an already chosen start count as the same basin.
HINGE_GRID_SEPARATION_RAD = math.radians(20.0)


def hinge_axes_from_gyro(
    gyr_upper: ArrayLike, gyr_forearm: ArrayLike, j_upper0: ArrayLike, j_forearm0: ArrayLike
) -> tuple[FloatArray, FloatArray, float]:
    """Hinge axis in both sensor frames from gyroscopes alone (Seel, Raisch, Schauer, Sensors 2014).

    Least squares on ``|w_u x j_u| - |w_f x j_f| = 0`` (the angular velocity perpendicular to a hinge
    axis is the same for both segments). The cost is not convex: started from a prior that is far from
    the truth (a band twisted by ~1 rad), a local search stops in a wrong minimum whose residual still
    looks small. So a coarse global search comes first: the cost of every pair of
    :data:`HINGE_GRID_DIRECTIONS` hemisphere directions (the cost is blind to the signs of ``j``) is
    one matrix product; the :data:`HINGE_GRID_STARTS` best distinct pairs and the prior axes
    ``(j_upper0, j_forearm0)`` are refined by Levenberg-Marquardt and the lowest cost wins. Returns
    ``(j_u, j_f, rms)`` with ``rms`` the residual in rad/s. Signs are not determined (see
    :func:`resolve_flexion_signs`).
    """
    wu = np.asarray(gyr_upper, float)
    wf = np.asarray(gyr_forearm, float)
    ok = np.all(np.isfinite(wu), axis=1) & np.all(np.isfinite(wf), axis=1)
    wu, wf = wu[ok], wf[ok]
    move = (np.linalg.norm(wu, axis=1) + np.linalg.norm(wf, axis=1)) > 0.1
    wu, wf = wu[move], wf[move]
    if len(wu) < 20:
        raise ValueError("too little rotation to estimate the elbow axis (need >= 20 moving samples)")
    step = max(1, len(wu) // 3000)
    wu, wf = wu[::step], wf[::step]

    def res(p: FloatArray) -> FloatArray:
        ju, jf = _sph(p[:2]), _sph(p[2:])
        return np.linalg.norm(np.cross(wu, ju), axis=1) - np.linalg.norm(np.cross(wf, jf), axis=1)

    def ang(j: ArrayLike) -> list[float]:
        j = _unit(j, "prior axis")
        return [math.asin(float(np.clip(j[2], -1, 1))), math.atan2(float(j[1]), float(j[0]))]

    # coarse global search: cost[a, b] = sum_i (|w_u,i x d_a| - |w_f,i x d_b|)^2
    d = _hemisphere_directions(HINGE_GRID_DIRECTIONS)
    su = np.sqrt(np.maximum(np.sum(wu * wu, axis=1)[:, None] - (wu @ d.T) ** 2, 0.0))  # (N, G)
    sf = np.sqrt(np.maximum(np.sum(wf * wf, axis=1)[:, None] - (wf @ d.T) ** 2, 0.0))
    cost = np.sum(su * su, axis=0)[:, None] + np.sum(sf * sf, axis=0)[None, :] - 2.0 * (su.T @ sf)
    starts = [np.array(ang(j_upper0) + ang(j_forearm0))]
    chosen: list[tuple[int, int]] = []
    cos_sep = math.cos(HINGE_GRID_SEPARATION_RAD)
    for flat in np.argsort(cost, axis=None):
        a, b = np.unravel_index(flat, cost.shape)
        if any(abs(d[a] @ d[a2]) > cos_sep and abs(d[b] @ d[b2]) > cos_sep for a2, b2 in chosen):
            continue
        chosen.append((int(a), int(b)))
        starts.append(np.array(ang(d[a]) + ang(d[b])))
        if len(chosen) >= HINGE_GRID_STARTS:
            break
    best = None
    for p0 in starts:
        sol = least_squares(res, p0, method="lm")
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    rms = float(np.sqrt(2 * best.cost / len(wu)))
    return _sph(best.x[:2]), _sph(best.x[2:]), rms


def _flexion_from_gravity(
    acc_u: FloatArray, acc_f: FloatArray, q_hu: FloatArray, q_ff: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Elbow flexion (rad) from gravity alone, assuming a hinge about Z, and the Z-component mismatch."""
    up_h = qrotate(q_hu, acc_u / np.linalg.norm(acc_u, axis=1, keepdims=True))
    up_fa = qrotate(q_ff, acc_f / np.linalg.norm(acc_f, axis=1, keepdims=True))
    # up_h = Rz(flexion) up_fa: flexion = angle(up_h) - angle(up_fa) in the XY plane
    theta = np.arctan2(up_h[:, 1], up_h[:, 0]) - np.arctan2(up_fa[:, 1], up_fa[:, 0])
    theta = np.remainder(theta + np.pi, 2 * np.pi) - np.pi
    return theta, np.abs(up_h[:, 2] - up_fa[:, 2])


def resolve_flexion_signs(
    j_u: FloatArray,
    j_f: FloatArray,
    y_u: FloatArray,
    y_f: FloatArray,
    acc_u: FloatArray | None,
    acc_f: FloatArray | None,
    gyr_u: FloatArray | None,
    gyr_f: FloatArray | None,
    prior_z_u: FloatArray,
    prior_z_f: FloatArray,
    *,
    relative_sign_known: bool = False,
) -> tuple[FloatArray, FloatArray, str]:
    """Choose the signs of the hinge axes so that flexion is positive (hand moves anteriorly).

    Candidates (sign of ``j_u``, sign of ``j_f``; only joint flips when ``relative_sign_known``) are
    scored on quasi-static samples by the fraction of gravity-derived flexion angles inside the
    physiological range :data:`FLEXION_RANGE_RAD` minus the mismatch of the gravity component along
    the axis. Ties (e.g. the upper arm hanging still, where the humerus' anterior side is not
    observable) go to the candidate closest to the prior axes. Returns ``(j_u, j_f, how)``.
    """
    combos = [(1, 1), (-1, -1)] if relative_sign_known else [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    prior = [float(np.dot(su * j_u, prior_z_u) + np.dot(sf * j_f, prior_z_f)) for su, sf in combos]
    scores = np.zeros(len(combos))
    how = "prior"
    if acc_u is not None and acc_f is not None and gyr_u is not None and gyr_f is not None:
        m = _static_mask(acc_u, gyr_u, SIGN_GYR_MAX_RAD_S) & _static_mask(acc_f, gyr_f, SIGN_GYR_MAX_RAD_S)
        if m.sum() >= 10:
            for k, (su, sf) in enumerate(combos):
                q_hu = quat_segment_from_axes(y_u, z_s=su * j_u)
                q_ff = quat_segment_from_axes(y_f, z_s=sf * j_f)
                theta, dz = _flexion_from_gravity(acc_u[m], acc_f[m], q_hu, q_ff)
                inside = (theta > FLEXION_RANGE_RAD[0]) & (theta < FLEXION_RANGE_RAD[1])
                scores[k] = float(inside.mean()) - float(dz.mean())
            how = "gravity"
    order = sorted(range(len(combos)), key=lambda k: (round(scores[k], 2), prior[k]), reverse=True)
    if how == "gravity" and round(scores[order[0]], 2) == round(scores[order[1]], 2):
        how = "gravity+prior"
    su, sf = combos[order[0]]
    return su * j_u, sf * j_f, how


def calibrate_functional(
    *,
    flexion: dict[str, ArrayLike] | None = None,
    pronation: dict[str, ArrayLike] | None = None,
    base: Calibration | None = None,
    side: str = "right",
    flexion_pronation_rad: float = 0.0,
) -> Calibration:
    """Refine ``base`` from functional movements (elbow flexion-extension, forearm pronation-supination).

    Each movement is a dict of arrays (sensor frames, SI): ``gyr_upper``, ``gyr_forearm`` ``(N, 3)``
    rad/s, optionally ``acc_upper``, ``acc_forearm`` (m/s^2, for the sign test) and
    ``q_world_from_upper``, ``q_world_from_forearm`` ``(N, 4)``. With orientations the axis is the
    principal direction of the *relative* angular velocity (least squares; the orientations must
    share one heading, e.g. 9D / onboard quaternions or heading-corrected); without, the gyro-only
    hinge fit :func:`hinge_axes_from_gyro`.

    * flexion: humerus ``Z`` = flexion axis in the upper sensor frame; forearm: ``Z`` is set so that
      the flexion axis is ``Ry(-flexion_pronation_rad) Z`` (the forearm's pronation during the
      movement, 0 = palm up / supinated). Long axes ``Y`` come from ``base`` (a hanging pose or the
      default mounting) and the pronation axis if given; ``Z`` is orthogonalised to ``Y``.
    * pronation: forearm ``Y`` = principal direction of the forearm's (relative) angular velocity,
      signed to agree with ``base``'s forearm long axis.
    """
    _check_side(side)
    base = base if base is not None else Calibration(side=side)
    q_hu, q_ff = base.q_humerus_from_upper_sensor, base.q_forearm_from_forearm_sensor
    y_u, y_f = axis_in_sensor(q_hu, Y_AXIS), axis_in_sensor(q_ff, Y_AXIS)
    quality = dict(base.quality)
    parts = [] if base.method == "default" else [base.method]
    if pronation is not None:
        mv = _movement(pronation, side)
        if mv["q_wu"] is not None and mv["q_wf"] is not None:
            w, _ = _relative_angular_velocity(mv["gyr_u"], mv["gyr_f"], mv["q_wu"], mv["q_wf"])
        else:
            w = mv["gyr_f"]
        axis, frac = _principal_direction(w)
        y_f = axis if np.dot(axis, y_f) >= 0 else -axis
        quality["pronation_axis_energy_fraction"] = frac
        q_ff = align_axis(q_ff, Y_AXIS, y_f)
        parts.append("pronation")
    if flexion is not None:
        mv = _movement(flexion, side)
        prior_zu, prior_zf = axis_in_sensor(q_hu, Z_AXIS), axis_in_sensor(q_ff, Z_AXIS)
        rel_known = False
        if mv["q_wu"] is not None and mv["q_wf"] is not None:
            w_f, w_u = _relative_angular_velocity(mv["gyr_u"], mv["gyr_f"], mv["q_wu"], mv["q_wf"])
            j_f, frac_f = _principal_direction(w_f)
            j_u, frac_u = _principal_direction(w_u)
            # same physical axis: w_rel_u = R_uf w_rel_f, so the projections share their sign
            if np.sum((w_u @ j_u) * (w_f @ j_f)) < 0:
                j_f = -j_f
            rel_known = True
            quality["flexion_axis_energy_fraction"] = min(frac_f, frac_u)
        else:
            j_u, j_f, rms = hinge_axes_from_gyro(mv["gyr_u"], mv["gyr_f"], prior_zu, prior_zf)
            quality["flexion_axis_rms_rad_s"] = rms
            scale = float(np.sqrt(np.nanmean(np.sum(mv["gyr_u"] ** 2 + mv["gyr_f"] ** 2, axis=1) / 2)))
            quality["flexion_hinge_quality"] = max(0.0, 1.0 - rms / scale) if scale > 0 else 0.0
        j_u, j_f, how = resolve_flexion_signs(
            j_u,
            j_f,
            y_u,
            y_f,
            mv["acc_u"],
            mv["acc_f"],
            mv["gyr_u"],
            mv["gyr_f"],
            prior_zu,
            prior_zf,
            relative_sign_known=rel_known,
        )
        quality["flexion_sign_from"] = how
        q_hu = quat_segment_from_axes(y_u, z_s=j_u)
        # flexion axis in forearm coordinates is Ry(-p) Z: build the frame that makes it so
        q_tmp = quat_segment_from_axes(y_f, z_s=j_f)  # frame whose Z is the axis: pronated by p
        q_ff = qmult(_ry(-flexion_pronation_rad), q_tmp)
        parts.append("flexion")
    return _replace(
        base,
        q_humerus_from_upper_sensor=q_hu,
        q_forearm_from_forearm_sensor=q_ff,
        method="+".join(parts) if parts else base.method,
        quality=quality,
    )


def _ry(a: float) -> FloatArray:
    return np.array([math.cos(a / 2), 0.0, math.sin(a / 2), 0.0])


def _movement(mv: dict[str, ArrayLike], side: str) -> dict[str, FloatArray | None]:
    for key in ("gyr_upper", "gyr_forearm"):
        if key not in mv:
            raise ValueError(f"functional movement data must contain {key!r} (rad/s, (N, 3))")
    out: dict[str, FloatArray | None] = {
        "gyr_u": _side_v(mv["gyr_upper"], side, axial=True),
        "gyr_f": _side_v(mv["gyr_forearm"], side, axial=True),
        "acc_u": _side_v(mv.get("acc_upper"), side),
        "acc_f": _side_v(mv.get("acc_forearm"), side),
        "q_wu": _side_q(mv.get("q_world_from_upper"), side),
        "q_wf": _side_q(mv.get("q_world_from_forearm"), side),
    }
    n = len(out["gyr_u"])  # type: ignore[arg-type]
    for k, v in out.items():
        if v is not None and (v.ndim != 2 or len(v) != n):
            raise ValueError(f"functional movement array {k!r} must have {n} rows, got shape {v.shape}")
    return out
