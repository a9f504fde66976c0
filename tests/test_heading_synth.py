"""Synthetic two-sensor data with known hinge / 2-DoF elbow kinematics and heading drift (test helper).

The upper sensor turns smoothly about all axes (sums of sinusoids of random phase); the forearm
follows through a hinge (``dof=1``) or a flexion + pronation elbow (``dof=2``). Gyroscopes are the
exact body rates; each sensor's 6D orientation gets its own heading drift (a rate plus a slow
wander, about world z), as a 6D filter's heading would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtrack.core.quat import heading_quat, qconj, qmult, qrotate, quat_from_axis_angle, quat_from_rotvec


@dataclass
class Synth:
    t: np.ndarray
    q_u_true: np.ndarray
    q_f_true: np.ndarray
    q_u: np.ndarray  # with heading drift
    q_f: np.ndarray  # with heading drift
    gyr_u: np.ndarray
    gyr_f: np.ndarray
    j_u: np.ndarray  # hinge / flexion axis, upper frame
    j_f: np.ndarray  # hinge axis (dof=1) or pronation axis (dof=2), forearm frame
    c_axes: float


def body_rates(q: np.ndarray, dt: float) -> np.ndarray:
    """Body-frame angular rate (rad/s) from a quaternion series (finite differences, central-ish)."""
    dq = qmult(qconj(q[:-1]), q[1:])
    dq = dq * np.where(dq[:, :1] < 0, -1.0, 1.0)
    ang = 2 * np.arctan2(np.linalg.norm(dq[:, 1:], axis=1), dq[:, 0])
    axis = dq[:, 1:] / np.maximum(np.linalg.norm(dq[:, 1:], axis=1, keepdims=True), 1e-15)
    w = axis * (ang / dt)[:, None]
    return np.vstack([w, w[-1:]])


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def make(
    seed: int = 0,
    seconds: float = 60.0,
    dt: float = 0.01,
    dof: int = 1,
    upper_amp: float = 0.8,
    drift_deg_s: float = 0.5,
    j_u: np.ndarray | None = None,
    r0: np.ndarray | None = None,
) -> Synth:
    """Synthetic pair (module docstring); ``j_u`` (flexion axis, upper frame) and ``r0``
    (``q_upper_from_forearm`` at zero joint angles) are drawn at random unless given."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, dt)
    rv = np.zeros((len(t), 3))
    for k in range(3):
        for f in (0.11, 0.23, 0.37):
            rv[:, k] += (
                upper_amp / 3 * np.sin(2 * np.pi * f * t * rng.uniform(0.7, 1.3) + rng.uniform(0, 2 * np.pi))
            )
    q0 = quat_from_rotvec(rng.normal(size=3))
    q_u = qmult(q0, quat_from_rotvec(rv))
    j_u = _unit(rng.normal(size=3)) if j_u is None else _unit(j_u)
    R0 = quat_from_rotvec(rng.normal(size=3)) if r0 is None else np.asarray(r0, float)
    flex = 0.9 + 0.7 * np.sin(2 * np.pi * 0.29 * t + rng.uniform(0, 6))
    q_uf = qmult(quat_from_axis_angle(j_u, flex), R0)
    if dof == 1:
        j_f = qrotate(qconj(R0), j_u)
        c = 1.0
    else:
        # pronation axis about perpendicular to the flexion axis (carrying angle ~10 deg)
        jf1 = qrotate(qconj(R0), j_u)
        perp = _unit(np.cross(jf1, rng.normal(size=3)))
        j_f = _unit(perp + np.tan(np.deg2rad(10.0)) * jf1)
        pron = 0.8 * np.sin(2 * np.pi * 0.17 * t + rng.uniform(0, 6))
        q_uf = qmult(q_uf, quat_from_axis_angle(j_f, pron))
        c = float(j_u @ qrotate(R0, j_f))
    q_f = qmult(q_u, q_uf)
    gyr_u = body_rates(q_u, dt)
    gyr_f = body_rates(q_f, dt)
    d_u = np.deg2rad(rng.uniform(-180, 180)) + np.deg2rad(drift_deg_s) * t
    d_f = np.deg2rad(rng.uniform(-180, 180)) - np.deg2rad(drift_deg_s) * t + 0.05 * np.sin(2 * np.pi * t / 40)
    return Synth(
        t, q_u, q_f, qmult(heading_quat(d_u), q_u), qmult(heading_quat(d_f), q_f), gyr_u, gyr_f, j_u, j_f, c
    )


def rel_error_deg(q_u, q_f, q_u_true, q_f_true) -> np.ndarray:
    """Angle (deg) of the error between estimated and true relative orientation, per sample."""
    from armtrack.core.quat import rotation_angle

    est = qmult(qconj(q_u), q_f)
    true = qmult(qconj(q_u_true), q_f_true)
    return np.rad2deg(rotation_angle(qmult(qconj(true), est)))
