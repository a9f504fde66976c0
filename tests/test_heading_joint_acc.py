"""Heading from the joint-centre acceleration: informative even where the hinge axis is vertical."""

from __future__ import annotations

import numpy as np

from armtrack.core.quat import heading_quat, qconj, qmult
from armtrack.kinematics import heading
from armtrack.kinematics.axis import HingeAxes
from synth_hinge import hinge_pair


def _vertical_hinge(seconds=30.0, dt=0.01, seed=0):
    """Upper segment yawing and translating horizontally, forearm hinged about the (vertical) z axis."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, dt)
    yaw = 0.8 * np.sin(2 * np.pi * 0.23 * t + rng.uniform(0, 6)) + 0.5 * np.sin(2 * np.pi * 0.41 * t)
    theta = 0.9 * np.sin(2 * np.pi * 0.37 * t + rng.uniform(0, 6)) + 1.0
    p_u = np.stack([0.3 * np.sin(2 * np.pi * 0.3 * t), 0.25 * np.cos(2 * np.pi * 0.45 * t), 0 * t], axis=1)
    z = np.array([0.0, 0.0, 1.0])
    s = hinge_pair(t, yaw, theta, z, p_u, np.array([0.25, 0.02, 0.0]), np.array([-0.2, 0.03, 0.0]))
    q_f_meas = qmult(heading_quat(np.deg2rad(0.6) * s.t), s.q_f)  # forearm filter's heading drifts away
    return s.t, s.q_u, s.q_f, q_f_meas, s.gyr_u, s.gyr_f, s.acc_u, s.acc_f


def _rel_heading_err_deg(q_u, q_f_corr, q_f_true):
    e = qmult(qconj(q_f_true), q_f_corr)  # forearm-frame error; here a rotation about z
    return np.rad2deg(np.abs(2 * np.arctan2(e[:, 3], e[:, 0])))


def test_joint_acceleration_gives_heading_for_a_vertical_hinge():
    t, q_u, q_f, q_fm, g_u, g_f, a_u, a_f = _vertical_hinge()
    ax = HingeAxes(np.array([0, 0, 1.0]), np.array([0, 0, 1.0]), 1.0, True, "truth")
    with_acc = heading.correct_heading_offline(t, q_u, q_fm, g_u, g_f, a_u, a_f, axes=ax, dof=1)
    without = heading.correct_heading_offline(t, q_u, q_fm, g_u, g_f, axes=ax, dof=1)
    e_with = _rel_heading_err_deg(q_u, with_acc.q_world_from_forearm, q_f)
    e_without = _rel_heading_err_deg(q_u, without.q_world_from_forearm, q_f)
    assert np.mean(e_with) < 1.0, np.mean(e_with)
    assert np.mean(e_without) > 3.0  # the hinge alone cannot see this heading


def test_process_equals_loop_with_accelerometers():
    t, q_u, _, q_fm, g_u, g_f, a_u, a_f = _vertical_hinge(seconds=12.0)
    args = (q_u, q_fm, g_u, g_f, a_u, a_f)
    batch = heading.OnlineHeadingCorrector(0.01, dof=1).process(*args)
    b = heading.OnlineHeadingCorrector(0.01, dof=1)
    loop = np.array([b.update(*(x[i] for x in args)) for i in range(len(t))])
    np.testing.assert_allclose(batch, loop, atol=1e-12)
