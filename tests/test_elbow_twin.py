"""The 2-DoF elbow's mirror twin (delta + pi) in planar motion, resolved by the joint-centre accelerations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.quat import qconj, qmult, qrotate, quat_from_axis_angle, quat_from_rotvec
from armtrack.kinematics import elbow2dof_model as em
from armtrack.kinematics.elbow2dof import OnlineElbowHeadingCorrector, correct_heading_elbow_offline
from armtrack.kinematics.elbow_twin import TwinCosts, hypothesis_costs
from armtrack.pipeline.process import _orientations, process_recording
from armtrack.sources.simulator import simulate
from sim_pair import sim_pair


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


@settings(max_examples=30, deadline=None)
@given(
    st.floats(-np.pi, np.pi),
    st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6),
    st.floats(-0.3, 0.3),
)
def test_in_planar_motion_the_twin_fits_the_gyroscopes_exactly_as_well(heading, rv, tilt):
    """Both segments turning about one horizontal world axis: the 2-DoF residuals of ``(delta, c)``
    and ``(delta + pi, -c)`` are equal, whatever the mounting and heading (the twin is exact)."""
    t = np.linspace(0.0, 10.0, 400)
    a = np.array([np.cos(heading), np.sin(heading), 0.0])  # the horizontal axis of every rotation
    phi_u = 0.6 * np.sin(1.1 * t)
    phi_f = phi_u + 0.8 + 0.5 * np.sin(0.7 * t)
    mount_u, mount_f = quat_from_rotvec(rv[:3]), quat_from_rotvec(rv[3:])
    q_u = qmult(quat_from_axis_angle(a, phi_u), mount_u)
    q_f = qmult(quat_from_axis_angle(a, phi_f), mount_f)
    dt = t[1] - t[0]
    w_u = np.gradient(phi_u, dt)[:, None] * qrotate(qconj(mount_u), a)[None, :]
    w_f = np.gradient(phi_f, dt)[:, None] * qrotate(qconj(mount_f), a)[None, :]
    j1 = qrotate(qconj(mount_u), a)  # flexion axis in the upper frame
    j2 = _unit(np.cross(qrotate(qconj(mount_f), a), [0.3, -0.2, 0.9]) + tilt * qrotate(qconj(mount_f), a))
    c = float(np.mean(np.sum(qrotate(q_u, j1) * qrotate(q_f, j2), axis=1)))
    delta = np.zeros_like(t)
    r_keep, _ = em.evaluate(em.coefficients(*em.world_vectors(q_u, q_f, w_u, w_f, j1, j2), c), delta)
    r_twin, _ = em.evaluate(em.coefficients(*em.world_vectors(q_u, q_f, w_u, w_f, j1, j2), -c), delta + np.pi)
    np.testing.assert_allclose(np.abs(r_twin), np.abs(r_keep), atol=1e-9)
    assert np.max(np.abs(r_keep)) < 1e-6


def _offline_inputs(motion, seconds, seed):
    rec, truth = simulate(motion, seconds, seed=seed)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    quats, _ = _orientations(rec, "default", False, "vqf")
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    args = (rec.t, quats["upper"], quats["forearm"], su.gyr_rad_s, sf.gyr_rad_s)
    return rec, truth, args, (su.acc_m_s2, sf.acc_m_s2)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_reports_planar_motion_gets_the_elbow_the_right_way_round(seed):
    """The 2017 report's own motion (arm lifted forward, elbow flexed, all in the sagittal plane):
    without the accelerometers these recordings land on the twin (elbow angle 75-100 deg off); with
    them ``process`` is within a degree."""
    rec, truth, args, acc = _offline_inputs("report_planar", 60.0, seed)
    q_true_rel = qmult(qconj(truth.q_world_from_upper_sensor), truth.q_world_from_forearm_sensor)

    def rel_err(q_f):
        e = qmult(qconj(q_true_rel), qmult(qconj(args[1]), q_f))
        return np.degrees(np.mean(2 * np.arccos(np.clip(np.abs(e[:, 0]), 0, 1))))

    gyro_only = correct_heading_elbow_offline(*args)
    with_acc = correct_heading_elbow_offline(*args, *acc)
    assert rel_err(gyro_only.q_world_from_forearm) > 150.0  # the twin: the same gyro fit, half a turn off
    assert rel_err(with_acc.q_world_from_forearm) < 5.0
    assert with_acc.carrying_cos == pytest.approx(-gyro_only.carrying_cos)
    res = process_recording(rec)
    err = np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    assert np.mean(err) < 2.0


def test_outside_planar_motion_the_twin_is_far_worse_and_is_kept_out():
    _, _, args, acc = _offline_inputs("drinking", 40.0, 1)
    r = correct_heading_elbow_offline(*args, *acc)
    ax = r.axes
    axes = (ax.flexion_upper, ax.pronation_forearm, ax.carrying_cos)
    costs = hypothesis_costs(*args, *acc, r.delta_rad, *axes)
    assert costs.decided and costs.twin > 10 * costs.keep
    assert costs.gyro_twin > 10 * costs.gyro_keep  # the gyroscopes alone rule the twin out here
    assert not costs.twin_wins
    np.testing.assert_allclose(r.delta_rad, correct_heading_elbow_offline(*args).delta_rad)


def test_without_enough_motion_there_is_no_verdict():
    _, _, args, acc = _offline_inputs("rest", 10.0, 0)
    n = len(args[0])
    costs = hypothesis_costs(*args, *acc, np.zeros(n), np.array([0, 0, 1.0]), np.array([1.0, 0, 0]), 0.1)
    assert not costs.decided and np.isnan(costs.keep) and np.isnan(costs.twin)
    assert not costs.twin_wins


def test_a_tie_keeps_the_fit():
    """Both hypotheses explaining the accelerations equally (badly): no flip on a coin toss."""
    assert not TwinCosts(0.4, 3.7, 313.1, 308.3).twin_wins  # a real one (OpenAXES, 7 s into a re-fit)
    assert TwinCosts(10.0, 10.0, 250.0, 120.0).twin_wins
    assert not TwinCosts(10.0, 10.0, 250.0, float("nan")).twin_wins


def test_outside_the_gyroscope_regime_the_accelerations_decide():
    """Where the gyroscope costs cannot decide alone they are not counted: they are taken at the
    parameters fitted for "keep" and favour it whichever is right. Costs from simulated report motion,
    online re-fits (gyro keep / twin, acc keep / twin)."""
    # the twin was right: the gyroscopes favoured the fit by 34, the accelerations the twin 5.4x
    # (summed as before: keep 61.7, twin 57.9, no flip)
    assert TwinCosts(15.3, 49.3, 46.4, 8.6).twin_wins
    # the twin was wrong: the joint-centre fit had 2.7 s of fast motion, both costs high, ratio 1.65
    # (summed as before: a flip by 11.1)
    assert not TwinCosts(4.3, 12.8, 49.7, 30.1).twin_wins
    # a decision by the gyroscopes alone (outside planar motion) is theirs, either way round
    assert TwinCosts(300.0, 10.0, 0.0, 0.0, by_gyro=True).twin_wins
    assert not TwinCosts(10.0, 300.0, 0.0, 0.0, by_gyro=True).twin_wins
    assert TwinCosts(10.0, 300.0, 0.0, 0.0, by_gyro=True).keep_wins


@given(st.floats(0.0, 1e4), st.floats(0.0, 1e4), st.floats(0.0, 1e4), st.floats(0.0, 1e4), st.booleans())
def test_the_test_never_decides_both_ways(gk, gt, ak, at, by_gyro):
    costs = TwinCosts(gk, gt, ak, at, by_gyro)
    assert not (costs.twin_wins and costs.keep_wins)
    if by_gyro or costs.keep_wins:  # decided on evidence: the same rule either way round
        assert costs.keep_wins == TwinCosts(gt, gk, at, ak, by_gyro).twin_wins


def test_a_gyroscope_preference_counts_only_against_the_fit():
    """Where the joint-centre costs do not decide and do not lean to the fit, a gyroscope preference
    for the twin by the gap decides (against their bias towards the fit: a review's recording with
    the upper arm held still, costs as measured there); one for the fit is no evidence (the online
    running-side rule may still mirror it)."""
    assert TwinCosts(81.3, 71.6, 36.5, 35.8).twin_wins
    assert not TwinCosts(71.6, 81.3, 35.8, 36.5).keep_wins
    assert not TwinCosts(71.6, 81.3, 35.8, 36.5).twin_wins
    # ... and not where the accelerations lean to the fit, however weakly (a noisy online re-fit, the
    # fit right)
    assert not TwinCosts(83.4, 70.7, 143.8, 248.2).twin_wins


@pytest.mark.parametrize("seed", [6, 23, 27, 38])
def test_online_a_refit_without_a_verdict_stays_on_the_running_side(seed):
    """Simulated report motion: re-fits that land half a turn from the running heading, where the
    joint-centre test cannot tell (ratio below ACC_REVERSAL_RATIO), keep the running side; and the
    gyroscope costs no longer outvote the accelerations. Before: 63-95 deg of relative-orientation
    error over these recordings (the twin for 20-45 s of each); now 4-7."""
    sp = sim_pair("report_planar", 60.0, seed)
    q_u, q_true_rel = sp.args[0], sp.q_true_rel
    q_c = OnlineElbowHeadingCorrector(sp.rec.dt_s).process(*sp.args, t=sp.rec.t)
    e = qmult(qconj(q_true_rel), qmult(qconj(q_u), q_c))
    assert np.degrees(np.mean(2 * np.arccos(np.clip(np.abs(e[:, 0]), 0, 1)))) < 10.0


def test_online_the_report_motion_stays_the_right_way_round():
    """Causal: each re-fit of the online filter is checked against its twin on the buffered past,
    with the inclinations of VQF's offline variant over that buffer. Without accelerometers this
    recording's later re-fits land on the twin; with them it stays the right way round."""
    rec, truth = simulate("report_planar", 60.0, seed=17)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    quats, _ = _orientations(rec, "default", True, "vqf")
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    args = (quats["upper"], quats["forearm"], su.gyr_rad_s, sf.gyr_rad_s)
    q_true_rel = qmult(qconj(truth.q_world_from_upper_sensor), truth.q_world_from_forearm_sensor)

    def rel_err(q_f):
        e = qmult(qconj(q_true_rel), qmult(qconj(args[0]), q_f))
        return np.degrees(np.mean(2 * np.arccos(np.clip(np.abs(e[:, 0]), 0, 1))))

    gyro_only = OnlineElbowHeadingCorrector(rec.dt_s).process(*args, t=rec.t)
    with_acc = OnlineElbowHeadingCorrector(rec.dt_s).process(*args, su.acc_m_s2, sf.acc_m_s2, t=rec.t)
    assert rel_err(gyro_only) > 30.0
    assert rel_err(with_acc) < 10.0  # the causal filters carry ~2 deg of inclination error here
    res = process_recording(rec, online=True)
    err = np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    assert np.mean(err) < 3.0
