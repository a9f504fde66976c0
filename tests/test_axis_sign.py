"""Relative sign of a near-horizontal hinge axis: the case the vertical test cannot decide.

A horizontal axis fits both signs, with headings 180 deg apart. When the two segments turn together
only about the vertical (a robot base, a person turning on the spot) the angular rates cannot tell
the two apart either; the joint centre's horizontal acceleration can (:func:`fix_axis_signs`).
"""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.core.quat import heading_quat, qmult
from armtrack.kinematics.axis import fix_axis_signs, horizontal_sign_evidence, horizontal_sign_undecided
from synth_hinge import hinge_pair


def _horizontal_hinge(seconds=20.0, dt=0.01, seed=0, axial_m=(0.02, 0.03)):
    """Upper segment yawing about the vertical and translating; forearm hinged about its x (horizontal).

    ``axial_m``: each sensor's offset from the joint centre along the hinge axis (m)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, dt)
    yaw = 0.9 * np.sin(2 * np.pi * 0.21 * t + rng.uniform(0, 6)) + 0.4 * np.sin(2 * np.pi * 0.43 * t)
    theta = 0.8 * np.sin(2 * np.pi * 0.33 * t + rng.uniform(0, 6)) + 1.0
    p_u = np.stack([0.3 * np.sin(2 * np.pi * 0.3 * t), 0.2 * np.cos(2 * np.pi * 0.45 * t), 0 * t], axis=1)
    x = np.array([1.0, 0.0, 0.0])
    r_u, r_f = np.array([axial_m[0], 0.25, 0.0]), np.array([axial_m[1], -0.2, 0.01])
    s = hinge_pair(t, yaw, theta, x, p_u, r_u, r_f)
    q_f_meas = qmult(heading_quat(np.deg2rad(25.0) + np.deg2rad(0.5) * s.t), s.q_f)  # arbitrary, drifting

    def noisy(v, std):
        return v + rng.normal(scale=std, size=v.shape)

    g_u, g_f = noisy(s.gyr_u, 0.01), noisy(s.gyr_f, 0.01)
    return dt, s.q_u, q_f_meas, g_u, g_f, noisy(s.acc_u, 0.05), noisy(s.acc_f, 0.05)


@pytest.mark.parametrize("axial_m", [(0.02, 0.03), (0.3, -0.3)])
@pytest.mark.parametrize("start_sign", [1.0, -1.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_joint_centre_acceleration_tells_the_sign_of_a_horizontal_axis(seed, start_sign, axial_m):
    """Also with the sensors far apart along the axis (the joint centre must be one point for both
    hypotheses, not shifted along an axis whose sign is the question)."""
    dt, q_u, q_f, g_u, g_f, a_u, a_f = _horizontal_hinge(seed=seed, axial_m=axial_m)
    x = np.array([1.0, 0.0, 0.0])
    ju, jf = fix_axis_signs(x, start_sign * x, q_u, q_f, g_u, g_f, a_u, a_f, dt)
    assert ju @ x > 0.99 and jf @ x > 0.99  # one physical direction again, whichever sign it started with


@pytest.mark.parametrize("axial_m", [(0.02, 0.03), (0.3, -0.3)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rates_alone_cannot_tell_it_here(seed, axial_m):
    """Guard for the test above: this motion is the ambiguous case of the angular-rate test, and the
    acceleration evidence is symmetric in the starting sign."""
    dt, q_u, q_f, g_u, g_f, a_u, a_f = _horizontal_hinge(seed=seed, axial_m=axial_m)
    x = np.array([1.0, 0.0, 0.0])
    rate_keep, acc_keep = horizontal_sign_evidence(x, x, q_u, q_f, g_u, g_f, a_u, a_f, dt)
    rate_flip, acc_flip = horizontal_sign_evidence(x, -x, q_u, q_f, g_u, g_f, a_u, a_f, dt)
    assert max(abs(rate_keep), abs(rate_flip)) < np.log(1.2)  # the rates' two scores within 20 %
    # the right sign scores at least 1.5x better, from both starts (measured: 2.1-5.2x)
    assert acc_keep < -np.log(1.5) and acc_flip > np.log(1.5)
    assert acc_keep == pytest.approx(-acc_flip, rel=0.05)


def test_no_acceleration_evidence_without_rotation_to_fit_the_joint_centre():
    dt, q_u, q_f, g_u, _g_f, a_u, a_f = _horizontal_hinge(seed=0)
    x = np.array([1.0, 0.0, 0.0])
    still = np.zeros_like(g_u)  # rates below the joint-centre fit's threshold: no fit, no evidence
    assert horizontal_sign_evidence(x, x, q_u, q_f, still, still, a_u, a_f, dt)[1] == 0.0


def test_non_finite_input_gives_no_evidence_and_keeps_the_sign():
    _dt, q_u, q_f, g_u, g_f, _a_u, _a_f = _horizontal_hinge(seed=0)
    x = np.array([1.0, 0.0, 0.0])
    g_f = g_f.copy()
    g_f[10] = np.nan
    assert horizontal_sign_evidence(x, x, q_u, q_f, g_u, g_f)[0] == 0.0
    assert fix_axis_signs(x, x, q_u, q_f, g_u, g_f)[1] @ x > 0.99


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_sign_is_undecided_only_without_evidence(seed):
    """The online hinge filter keeps its running side where a re-solve's sign is undecided
    (``horizontal_sign_undecided``): with the accelerations the right sign is decided here, and the
    wrong one is not; without accelerations (rates blind on this motion) neither is."""
    dt, q_u, q_f, g_u, g_f, a_u, a_f = _horizontal_hinge(seed=seed)
    x = np.array([1.0, 0.0, 0.0])
    assert not horizontal_sign_undecided(x, x, q_u, q_f, g_u, g_f, a_u, a_f, dt)
    assert horizontal_sign_undecided(x, -x, q_u, q_f, g_u, g_f, a_u, a_f, dt)
    assert horizontal_sign_undecided(x, x, q_u, q_f, g_u, g_f)
    z = np.array([0.0, 0.0, 1.0])  # a vertical axis: the heading-free test decides its sign
    assert not horizontal_sign_undecided(z, z, q_u, q_f, g_u, g_f)


def test_online_hinge_keeps_its_running_side_on_an_undecided_re_solve():
    """Simulated report motion (planar), ``--joint hinge --online``: a re-solve landed half a turn
    from the running heading on a sign neither test decided; it now keeps the running side (before:
    53 deg elbow-angle error over the recording; now 2.5)."""
    from armtrack.pipeline.process import process_recording
    from armtrack.sources.simulator import simulate

    rec, truth = simulate("report_planar", 60.0, seed=0)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    res = process_recording(rec, online=True, joint="hinge")
    err = np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    assert np.mean(err) < 5.0
