"""Joint-centre estimation (Seel et al. 2012, 2014) and joint-centre acceleration, synthetic 2-body chain."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.quat import qconj, qmult, qrotate, quat_from_rotvec
from armtrack.kinematics.joint_centre import (
    angular_acceleration,
    estimate_joint_centre,
    gamma_matrix,
    joint_centre_acceleration,
)

G = np.array([0.0, 0.0, 9.81])


def _smooth_rotation(t, rng):
    f = rng.uniform(0.2, 0.9, size=(3, 3))
    ph = rng.uniform(0, 2 * np.pi, size=(3, 3))
    a = rng.uniform(0.4, 1.0, size=(3, 3))
    rv = np.stack([np.sum(a[k] * np.sin(2 * np.pi * f[k] * t[:, None] + ph[k]), axis=1) for k in range(3)], 1)
    return quat_from_rotvec(rv)


def _rates(q, dt):
    dq = qmult(qconj(q[:-2]), q[2:])
    dq = dq * np.where(dq[:, :1] < 0, -1.0, 1.0)
    w = 2 * dq[:, 1:] / (2 * dt)  # small-angle, central
    return np.vstack([w[:1], w, w[-1:]])


def _chain(seed, r_u, r_f, seconds=20.0, dt=0.005):
    """Upper sensor, joint centre at ``r_u`` from it (upper frame) = ``r_f`` from the forearm sensor."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, dt)
    q_u = _smooth_rotation(t, rng)
    q_f = _smooth_rotation(t, rng)
    p_u = np.stack([0.2 * np.sin(2 * np.pi * 0.3 * t + k) for k in range(3)], axis=1)
    p_j = p_u + qrotate(q_u, r_u)
    p_f = p_j - qrotate(q_f, r_f)

    def specific_force(p, q):
        acc = np.gradient(np.gradient(p, dt, axis=0), dt, axis=0)
        return qrotate(qconj(q), acc + G)

    sl = slice(5, -5)  # drop the one-sided difference ends
    return (
        t[sl],
        q_u[sl],
        q_f[sl],
        specific_force(p_u, q_u)[sl],
        _rates(q_u, dt)[sl],
        specific_force(p_f, q_f)[sl],
        _rates(q_f, dt)[sl],
        dt,
    )


@settings(max_examples=20, deadline=None)
@given(
    w=st.lists(st.floats(-5, 5), min_size=3, max_size=3),
    wd=st.lists(st.floats(-20, 20), min_size=3, max_size=3),
    r=st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
)
def test_gamma_matrix_is_the_rigid_body_formula(w, wd, r):
    w, wd, r = np.array([w]), np.array([wd]), np.array(r)
    want = np.cross(w, np.cross(w, r)) + np.cross(wd, r)
    np.testing.assert_allclose(gamma_matrix(w, wd)[0] @ r, want[0], atol=1e-9)


def test_angular_acceleration_causal_uses_only_the_past():
    w = np.cumsum(np.ones((10, 3)), axis=0) ** 2
    a = angular_acceleration(w, 0.1, causal=True)
    w2 = w.copy()
    w2[6:] = 0.0
    np.testing.assert_allclose(angular_acceleration(w2, 0.1, causal=True)[:6], a[:6])


@settings(max_examples=40, deadline=None)
@given(
    slope=st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3),
    seed=st.integers(0, 2**31 - 1),
    causal=st.booleans(),
)
def test_angular_acceleration_over_the_sample_times_spans_lost_samples(slope, seed, causal):
    """A rate rising linearly in time, 10 % of its samples lost: over the sample times every
    difference is the slope, across the gaps too; with the nominal step those across a gap are k
    times too large."""
    rng = np.random.default_rng(seed)
    t = np.arange(200) * 0.02
    keep = rng.random(200) > 0.1
    keep[:2] = keep[-2:] = True
    t = t[keep]
    w = np.asarray(slope)[None, :] * t[:, None] + 0.3
    got = angular_acceleration(w, 0.02, causal=causal, t_s=t)
    np.testing.assert_allclose(got[1:], np.broadcast_to(slope, got[1:].shape), atol=1e-9)
    try:
        angular_acceleration(w, 0.02, t_s=t[::-1])
    except ValueError as e:
        assert "t_s must increase" in str(e)
    else:
        raise AssertionError("decreasing times not reported")


def test_the_joint_centre_fit_over_sample_times_ignores_lost_samples():
    """The spherical joint with 10 % of its samples lost: fitted over the sample times, the joint
    centre is where it is with all samples."""
    r_u, r_f = np.array([0.02, -0.03, 0.25]), np.array([-0.01, 0.04, -0.18])
    t, _q_u, _q_f, a_u, w_u, a_f, w_f, dt = _chain(3, r_u, r_f)
    keep = np.random.default_rng(1).random(len(t)) > 0.1
    args = (a_u[keep], w_u[keep], a_f[keep], w_f[keep], dt)
    jc = estimate_joint_centre(*args, t_s=t[keep])
    assert np.linalg.norm(jc.r_upper - r_u) < 0.001, jc
    assert np.linalg.norm(jc.r_forearm - r_f) < 0.001, jc
    assert jc.residual_rms_m_s2 < 0.1, jc  # measured 0.016 (all samples: 0.002)
    # the premise: over the nominal step the differences across the gaps are wrong (measured: 0.88
    # m/s^2 rms, positions 1-5 mm off)
    assert estimate_joint_centre(*args).residual_rms_m_s2 > 0.3


def test_recovers_the_joint_centre_of_a_spherical_joint():
    r_u, r_f = np.array([0.02, -0.03, 0.25]), np.array([-0.01, 0.04, -0.18])
    _t, q_u, q_f, a_u, w_u, a_f, w_f, dt = _chain(3, r_u, r_f)
    jc = estimate_joint_centre(a_u, w_u, a_f, w_f, dt)
    assert np.linalg.norm(jc.r_upper - r_u) < 0.01, jc
    assert np.linalg.norm(jc.r_forearm - r_f) < 0.01, jc
    # moved to the joint centre, both sensors see one world vector
    ju = qrotate(q_u, joint_centre_acceleration(a_u, w_u, jc.r_upper, dt))
    jf = qrotate(q_f, joint_centre_acceleration(a_f, w_f, jc.r_forearm, dt))
    raw = np.median(np.linalg.norm(qrotate(q_u, a_u) - qrotate(q_f, a_f), axis=1))
    assert np.median(np.linalg.norm(ju - jf, axis=1)) < 0.1 * raw


def test_bad_input_is_named():
    z = np.zeros((100, 3))
    bad = z.copy()
    bad[7, 1] = np.nan
    try:
        estimate_joint_centre(z, bad, z, z, 0.01)
    except ValueError as e:
        assert "gyr_upper_rad_s" in str(e) and "7" in str(e)
    else:
        raise AssertionError("NaN not reported")
    jc = estimate_joint_centre(z, z, z, z, 0.01)
    assert "too little rotation" in jc.message
