"""A rigid hinge pair for tests: upper segment yawing about the vertical and translating, forearm hinged.

Truth by construction (no simulator): orientations, body rates and specific forces of both sensors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtrack.core.quat import qconj, qmult, qrotate, quat_from_axis_angle

G = np.array([0.0, 0.0, 9.81])


@dataclass
class HingePair:
    t: np.ndarray
    q_u: np.ndarray
    q_f: np.ndarray
    gyr_u: np.ndarray
    gyr_f: np.ndarray
    acc_u: np.ndarray
    acc_f: np.ndarray


def hinge_pair(
    t: np.ndarray,
    yaw: np.ndarray,
    theta: np.ndarray,
    axis: np.ndarray,
    p_u: np.ndarray,
    r_u: np.ndarray,
    r_f: np.ndarray,
) -> HingePair:
    """Upper sensor = upper segment, yaw ``yaw(t)`` about world z, position ``p_u`` (m); the forearm
    turns by ``theta(t)`` about ``axis`` (the same vector in both sensor frames); the joint centre sits
    at ``r_u`` / ``r_f`` from each sensor (sensor frames). Three samples are cut at each end (the
    second differences there are one-sided)."""
    dt = float(t[1] - t[0])
    z = np.array([0.0, 0.0, 1.0])
    q_u = quat_from_axis_angle(z, yaw)
    q_f = qmult(q_u, quat_from_axis_angle(axis, theta))
    p_f = p_u + qrotate(q_u, r_u) - qrotate(q_f, r_f)

    def specific_force(p, q):
        return qrotate(qconj(q), np.gradient(np.gradient(p, dt, axis=0), dt, axis=0) + G)

    gyr_u = np.outer(np.gradient(yaw, dt), z)
    gyr_f = qrotate(quat_from_axis_angle(axis, -theta), gyr_u) + np.outer(np.gradient(theta, dt), axis)
    sl = slice(3, -3)
    acc_u, acc_f = specific_force(p_u, q_u), specific_force(p_f, q_f)
    return HingePair(t[sl], q_u[sl], q_f[sl], gyr_u[sl], gyr_f[sl], acc_u[sl], acc_f[sl])
