"""Relative sign of a near-horizontal hinge axis: the case the vertical test cannot decide.

A horizontal axis fits both signs, with headings 180 deg apart. When the two segments turn together
only about the vertical (a robot base, a person turning on the spot) the angular rates cannot tell
the two apart either; the joint centre's horizontal acceleration can (:func:`fix_axis_signs`).
"""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.core.quat import heading_quat, qmult
from armtrack.kinematics.axis import fix_axis_signs, horizontal_sign_evidence
from synth_hinge import hinge_pair


def _horizontal_hinge(seconds=20.0, dt=0.01, seed=0):
    """Upper segment yawing about the vertical and translating; forearm hinged about its x (horizontal)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, dt)
    yaw = 0.9 * np.sin(2 * np.pi * 0.21 * t + rng.uniform(0, 6)) + 0.4 * np.sin(2 * np.pi * 0.43 * t)
    theta = 0.8 * np.sin(2 * np.pi * 0.33 * t + rng.uniform(0, 6)) + 1.0
    p_u = np.stack([0.3 * np.sin(2 * np.pi * 0.3 * t), 0.2 * np.cos(2 * np.pi * 0.45 * t), 0 * t], axis=1)
    x = np.array([1.0, 0.0, 0.0])
    s = hinge_pair(t, yaw, theta, x, p_u, np.array([0.02, 0.25, 0.0]), np.array([0.03, -0.2, 0.01]))
    q_f_meas = qmult(heading_quat(np.deg2rad(25.0) + np.deg2rad(0.5) * s.t), s.q_f)  # arbitrary, drifting

    def noisy(v, std):
        return v + rng.normal(scale=std, size=v.shape)

    g_u, g_f = noisy(s.gyr_u, 0.01), noisy(s.gyr_f, 0.01)
    return dt, s.q_u, q_f_meas, g_u, g_f, noisy(s.acc_u, 0.05), noisy(s.acc_f, 0.05)


@pytest.mark.parametrize("start_sign", [1.0, -1.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_joint_centre_acceleration_tells_the_sign_of_a_horizontal_axis(seed, start_sign):
    dt, q_u, q_f, g_u, g_f, a_u, a_f = _horizontal_hinge(seed=seed)
    x = np.array([1.0, 0.0, 0.0])
    ju, jf = fix_axis_signs(x, start_sign * x, q_u, q_f, g_u, g_f, a_u, a_f, dt)
    assert ju @ x > 0.99 and jf @ x > 0.99  # one physical direction again, whichever sign it started with


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rates_alone_cannot_tell_it_here(seed):
    """Guard for the test above: this motion is the ambiguous case of the angular-rate test."""
    dt, q_u, q_f, g_u, g_f, a_u, a_f = _horizontal_hinge(seed=seed)
    x = np.array([1.0, 0.0, 0.0])
    rate_evidence, acc_evidence = horizontal_sign_evidence(x, x, q_u, q_f, g_u, g_f, a_u, a_f, dt)
    assert abs(rate_evidence) < np.log(1.2)  # the rates' two scores within 20 %: no decision
    assert acc_evidence < -np.log(3.0)  # the joint centre's acceleration: the right sign 3x better


def test_without_accelerometers_the_acceleration_evidence_is_neutral():
    _dt, q_u, q_f, g_u, g_f, _, _ = _horizontal_hinge(seed=0)
    x = np.array([1.0, 0.0, 0.0])
    assert horizontal_sign_evidence(x, x, q_u, q_f, g_u, g_f)[1] == 0.0
