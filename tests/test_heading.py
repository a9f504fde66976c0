"""Heading-drift correction (offline and online) on synthetic hinge / 2-DoF elbow data with drift."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from armtrack.kinematics.axis import ElbowAxes, HingeAxes
from armtrack.kinematics.heading import OnlineHeadingCorrector, correct_heading_offline
from test_heading_synth import make, rel_error_deg


def _hinge(s):
    return HingeAxes(s.j_u, s.j_f, 1.0, True, "truth")


@settings(max_examples=3, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000))
def test_offline_hinge_removes_drift_with_estimated_axes(seed):
    s = make(seed=seed, seconds=40.0, dt=0.02)
    before = rel_error_deg(s.q_u, s.q_f, s.q_u_true, s.q_f_true)
    hc = correct_heading_offline(s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f, dof=1)
    after = rel_error_deg(s.q_u, hc.q_world_from_forearm, s.q_u_true, s.q_f_true)
    assert np.mean(before) > 10.0  # the drift was real
    assert np.mean(after) < 1.0
    assert hc.delta_rad.shape == s.t.shape and hc.q_world_from_forearm.shape == (len(s.t), 4)


def test_offline_hinge_robust_to_a_wrong_axis_guess_when_refined():
    s = make(seed=11, seconds=40.0, dt=0.02)
    rng = np.random.default_rng(0)
    ju = s.j_u + 0.15 * rng.normal(size=3)  # ~8 deg off
    wrong = HingeAxes(ju / np.linalg.norm(ju), s.j_f, 1.0, True, "guess")
    hc = correct_heading_offline(s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f, axes=wrong, dof=1)
    after = rel_error_deg(s.q_u, hc.q_world_from_forearm, s.q_u_true, s.q_f_true)
    assert np.mean(after) < 2.0
    assert np.rad2deg(np.arccos(abs(hc.axes.j_upper @ s.j_u))) < 2.0


def test_offline_2dof_with_known_axes():
    s = make(seed=4, seconds=60.0, dt=0.02, dof=2)
    axes = ElbowAxes(s.j_u, s.j_f, 1.0, True, "truth", carrying_cos=s.c_axes)
    hc = correct_heading_offline(s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f, axes=axes, dof=2)
    after = rel_error_deg(s.q_u, hc.q_world_from_forearm, s.q_u_true, s.q_f_true)
    assert np.mean(after[s.t > 5]) < 2.0


def test_online_hinge_converges_and_tracks_drift():
    s = make(seed=7, seconds=60.0, dt=0.02)
    corr = OnlineHeadingCorrector(0.02, dof=1, axes=_hinge(s))
    q = corr.process(s.q_u, s.q_f, s.gyr_u, s.gyr_f)
    err = rel_error_deg(s.q_u, q, s.q_u_true, s.q_f_true)
    assert corr.initialized
    assert np.mean(err[s.t > 10]) < 2.0


def test_online_estimates_axes_itself():
    s = make(seed=8, seconds=60.0, dt=0.02)
    corr = OnlineHeadingCorrector(0.02, dof=1)
    q = corr.process(s.q_u, s.q_f, s.gyr_u, s.gyr_f)
    err = rel_error_deg(s.q_u, q, s.q_u_true, s.q_f_true)
    assert corr.axes is not None
    assert np.mean(err[s.t > 20]) < 2.0


def test_process_equals_loop_of_update_also_split():
    s = make(seed=9, seconds=12.0, dt=0.02)
    args = (s.q_u, s.q_f, s.gyr_u, s.gyr_f)
    a = OnlineHeadingCorrector(0.02, dof=1, axes=_hinge(s))
    batch = a.process(*args)
    b = OnlineHeadingCorrector(0.02, dof=1, axes=_hinge(s))
    loop = np.array([b.update(*(x[i] for x in args)) for i in range(len(s.t))])
    np.testing.assert_allclose(batch, loop, atol=1e-12)
    c = OnlineHeadingCorrector(0.02, dof=1, axes=_hinge(s))
    k = 217
    split = np.vstack([c.process(*(x[:k] for x in args)), c.process(*(x[k:] for x in args))])
    np.testing.assert_allclose(batch, split, atol=1e-12)
    c.reset()
    np.testing.assert_allclose(c.process(*args), batch, atol=1e-12)


def test_process_equals_loop_without_axes_across_resolves():
    """Without axes the corrector re-solves on its history (schedule); batch, loop and split agree."""
    s = make(seed=12, seconds=14.0, dt=0.02)
    args = (s.q_u, s.q_f, s.gyr_u, s.gyr_f)
    batch = OnlineHeadingCorrector(0.02, dof=1).process(*args)
    b = OnlineHeadingCorrector(0.02, dof=1)
    loop = np.array([b.update(*(x[i] for x in args)) for i in range(len(s.t))])
    np.testing.assert_allclose(batch, loop, atol=1e-12)
    c = OnlineHeadingCorrector(0.02, dof=1)
    k = 301  # inside the motion between two scheduled re-solves
    split = np.vstack([c.process(*(x[:k] for x in args)), c.process(*(x[k:] for x in args))])
    np.testing.assert_allclose(batch, split, atol=1e-12)
    assert b.initialized and b.axes is not None


def test_online_recovers_from_a_wrong_start():
    """A filter started on a wrong heading is put right by the next scheduled re-solve."""
    s = make(seed=13, seconds=40.0, dt=0.02)
    corr = OnlineHeadingCorrector(0.02, dof=1, axes=_hinge(s))
    n0 = 25
    corr.process(*(x[:n0] for x in (s.q_u, s.q_f, s.gyr_u, s.gyr_f)))
    corr.initialized = True
    corr.delta_rad += np.deg2rad(120.0)  # force a wrong lock
    q = corr.process(*(x[n0:] for x in (s.q_u, s.q_f, s.gyr_u, s.gyr_f)))
    err = rel_error_deg(s.q_u[n0:], q, s.q_u_true[n0:], s.q_f_true[n0:])
    assert np.mean(err[s.t[n0:] > 20]) < 2.0


def _frozen_second_half(seed: int):
    """Synthetic hinge data whose second half is a rest: orientations constant, gyros zero."""
    s = make(seed=seed, seconds=40.0, dt=0.02)
    half = len(s.t) // 2
    out = {}
    for name in ("q_u", "q_f", "q_u_true", "q_f_true"):
        q = getattr(s, name).copy()
        q[half:] = q[half]
        out[name] = q
    for name in ("gyr_u", "gyr_f"):
        g = getattr(s, name).copy()
        g[half:] = 0.0
        out[name] = g
    return s, half, out


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_rest_holds_the_estimate(seed):
    """During a long rest the offline smoother holds delta (rest prior) instead of extrapolating the
    drift rate it saw before the rest (1 deg/s relative here: 10 deg over the rest without it)."""
    s, half, d = _frozen_second_half(seed)
    hc = correct_heading_offline(s.t, d["q_u"], d["q_f"], d["gyr_u"], d["gyr_f"], axes=_hinge(s), dof=1)
    err = rel_error_deg(d["q_u"], hc.q_world_from_forearm, d["q_u_true"], d["q_f_true"])
    assert np.mean(err[half:]) < 2.0


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_online_rest_holds_the_estimate(seed):
    """The causal filter stops extrapolating its drift rate once both sensors rest (>= 1.5 s)."""
    s, half, d = _frozen_second_half(seed)
    corr = OnlineHeadingCorrector(0.02, dof=1, axes=_hinge(s))
    q = corr.process(d["q_u"], d["q_f"], d["gyr_u"], d["gyr_f"])
    err = rel_error_deg(d["q_u"], q, d["q_u_true"], d["q_f_true"])
    assert np.mean(err[half:]) < 1.0
    assert corr._rest.at_rest


def test_rest_detection_needs_both_sensors_still_for_long_enough():
    from armtrack.kinematics import heading_model as hm

    t = np.arange(0.0, 6.0, 0.01)
    g_u = np.zeros((len(t), 3))
    g_f = np.zeros((len(t), 3))
    g_f[(t > 1.0) & (t < 1.1), 0] = 1.0  # forearm moves briefly at 1 s
    g_u[(t > 4.0) & (t < 4.05), 2] = 1.0  # upper arm at 4 s: still 1.1 .. 4.0 is a rest, 4.05 .. 6 too
    rest = hm.rest_mask(t, g_u, g_f)
    assert not rest[t < 1.0].any()  # only 1 s still at the start: too short
    assert rest[(t > 1.2) & (t < 3.9)].all()
    assert not rest[(t > 4.0) & (t < 4.05)].any()
    tracker = hm.RestTracker()
    flags = np.array([tracker.update(a, b, 0.01) for a, b in zip(g_u, g_f, strict=True)])
    assert (flags == 1).sum() == 2 and (flags == -1).sum() == 1  # causal: starts after 1.5 s still


def test_bad_input_is_named():
    s = make(seed=1, seconds=5.0, dt=0.02)
    with pytest.raises(ValueError, match="dof"):
        correct_heading_offline(s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f, dof=3)
    with pytest.raises(ValueError, match="q_world_from_forearm"):
        correct_heading_offline(s.t, s.q_u, s.q_f[:-1], s.gyr_u, s.gyr_f, dof=1)
    t = s.t.copy()
    t[10] = t[9]
    with pytest.raises(ValueError, match="sample 10"):
        correct_heading_offline(t, s.q_u, s.q_f, s.gyr_u, s.gyr_f, dof=1)
    with pytest.raises(ValueError, match="dt_s"):
        OnlineHeadingCorrector(0.0)
