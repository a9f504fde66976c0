"""Elbow-model selection: the 2-DoF elbow where the motion identifies it, the hinge where it is one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from armtrack.core.quat import quat_from_axis_angle
from armtrack.kinematics import axis as axis_module
from armtrack.kinematics import elbow2dof_model as em
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.elbow2dof import correct_heading_elbow_offline
from armtrack.kinematics.joint_model import (
    HINGE_RATIO,
    HINGE_UNOBSERVED_INFORMATION_RAD_S,
    PARALLEL_AXES_COS,
    correct_heading_elbow_or_hinge,
    hinge_explains,
    offline_hinge_fits,
)
from armtrack.pipeline.process import _orientations, process_recording
from armtrack.sources.simulator import SimConfig, simulate
from armtrack.sources.simulator import motions as M
from test_heading_synth import make, rel_error_deg


def test_a_hinge_the_2dof_fit_cannot_resolve_takes_the_hinge_model():
    """Hinge data with a random axis and little upper-arm motion: the 2-DoF twist search is ambiguous
    (axes not identified) and its result leaves more of the relative rate unexplained than the hinge's,
    whose correction removes the drift."""
    s = make(seed=0, seconds=60.0, dt=0.02, dof=1, upper_amp=0.05)
    r = correct_heading_elbow_or_hinge(s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f)
    err = rel_error_deg(s.q_u, r.q_world_from_forearm, s.q_u_true, s.q_f_true)
    before = rel_error_deg(s.q_u, s.q_f, s.q_u_true, s.q_f_true)
    assert not r.elbow_axes.excited
    assert r.model == "hinge", r.note
    assert "hinge heading correction used" in r.note and "unexplained relative rate" in r.note
    assert np.mean(err[s.t > 10]) < 2.0 < np.mean(before[s.t > 10])


def test_no_motion_keeps_the_2dof_result_and_says_why():
    s = make(seed=1, seconds=20.0, dt=0.02, dof=1)
    still = np.zeros_like(s.gyr_u)
    q_u = np.repeat(s.q_u[:1], len(s.t), axis=0)
    q_f = np.repeat(s.q_f[:1], len(s.t), axis=0)
    r = correct_heading_elbow_or_hinge(s.t, q_u, q_f, still, still)
    assert r.model == "elbow"
    assert "2-DoF result kept" in r.note


def test_a_real_elbow_keeps_the_2dof_model():
    rec, truth = simulate("drinking", 40.0, seed=1)
    res = process_recording(rec)
    assert not any("hinge heading correction used" in n for n in res.notes), res.notes
    assert res.meta["heading_correction"] == "elbow"
    err = np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    assert np.mean(err[rec.t > 5]) < 2.0


def test_unexplained_rate_of_the_right_model_is_zero():
    """On exact hinge data the hinge residual is ~0; a 2-DoF plane containing the hinge axis too."""
    from armtrack.kinematics.joint_model import unexplained_rate_rms

    s = make(seed=2, seconds=20.0, dt=0.02, dof=1)
    r_h = unexplained_rate_rms(s.q_u_true, s.q_f_true, s.gyr_u, s.gyr_f, s.j_u, None)
    assert r_h < 0.02
    perp = np.cross(s.j_f, [0.3, -0.5, 0.8])
    r_2 = unexplained_rate_rms(s.q_u_true, s.q_f_true, s.gyr_u, s.gyr_f, s.j_u, perp)
    assert r_2 < 0.02
    wrong = unexplained_rate_rms(s.q_u_true, s.q_f_true, s.gyr_u, s.gyr_f, perp, None)
    assert wrong > 0.1


def test_identified_2dof_axes_that_are_confidently_wrong_give_way_to_the_hinge():
    """A hinge with a random axis, plenty of upper-arm motion: the 2-DoF twist search finds
    'identified' axes whose heading is far off (its priors assume Myo mounting); the check on the
    most informative minute sees the hinge explain the motion better, and the whole recording is
    corrected as a hinge. 150 s: the check runs on a one-minute block at the check rate."""
    from armtrack.kinematics.elbow2dof import correct_heading_elbow_offline

    for seconds in (60.0, 150.0):
        s = make(seed=6, seconds=seconds, dt=0.02, dof=1)
        elbow = correct_heading_elbow_offline(s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f)
        r = correct_heading_elbow_or_hinge(s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f)
        late = s.t > 10
        err_elbow = np.mean(rel_error_deg(s.q_u, elbow.q_world_from_forearm, s.q_u_true, s.q_f_true)[late])
        err = np.mean(rel_error_deg(s.q_u, r.q_world_from_forearm, s.q_u_true, s.q_f_true)[late])
        assert elbow.axes.excited and err_elbow > 10.0
        assert r.model == "hinge" and "elbow axes: ok; the motion is a hinge" in r.note
        assert err < 1.5


def test_the_check_block_is_the_most_moving_minute():
    from armtrack.kinematics.joint_model import CHECK_BLOCK_S, _check_block

    t = np.arange(0.0, 300.0, 0.02)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    w_u = np.zeros((len(t), 3))
    w_f = np.zeros((len(t), 3))
    busy = (t >= 170.0) & (t < 230.0)
    w_f[busy, 1] = 2.0 * np.sin(t[busy])
    block = _check_block(t, q, q, w_u, w_f)
    assert (
        abs(t[block.start] - 170.0) < 0.5 and abs((t[block.stop - 1] - t[block.start]) - CHECK_BLOCK_S) < 0.1
    )
    assert _check_block(t[:1000], q[:1000], q[:1000], w_u[:1000], w_f[:1000]) == range(1000)


#: A hinge whose axis is the upper sensor's y and the forearm sensor's x (``q_upper_from_forearm`` at
#: zero angle: a quarter turn about z): both 2-DoF band priors (flexion axis perpendicular to the upper
#: band's x, pronation axis along the forearm band's x) hold for the hinge axis itself, as on the
#: DIODEM rig's s2-s3 joint.
PARALLEL_R0 = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.pi / 2)


def test_a_2dof_fit_with_parallel_axes_is_corrected_as_the_hinge_it_is():
    """The 2-DoF fit puts both axes on the hinge axis (carrying cosine ~1): its constraint
    ``a1 . Rz(delta) a2 = c`` then hardly depends on the heading (3.7-9.3 deg off), while the hinge
    correction gets it (< 1 deg). Seed 4 with little upper-arm motion kept the 2-DoF result before
    (its residual comparison said 2-DoF)."""
    for seed in (0, 4):
        s = make(
            seed=seed, seconds=60.0, dt=0.02, dof=1, upper_amp=0.3, j_u=np.array([0.0, 1, 0]), r0=PARALLEL_R0
        )
        elbow = correct_heading_elbow_offline(s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f)
        r = correct_heading_elbow_or_hinge(s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f)
        late = s.t > 10
        err_elbow = np.mean(rel_error_deg(s.q_u, elbow.q_world_from_forearm, s.q_u_true, s.q_f_true)[late])
        err = np.mean(rel_error_deg(s.q_u, r.q_world_from_forearm, s.q_u_true, s.q_f_true)[late])
        assert abs(elbow.axes.carrying_cos) > PARALLEL_AXES_COS and err_elbow > 3.0
        assert r.model == "hinge" and "from parallel, a hinge" in r.note, r.note
        assert err < 1.0


def test_identified_2dof_axes_whose_second_axis_never_turns_are_compared_with_the_hinge():
    """A hinge about both sensors' y: the 2-DoF fit is identified and explains the motion (its plane
    contains the hinge axis), but the forearm never turns about its pronation axis, so the check
    does not stop there: the hinge is compared and taken (before: the 2-DoF result, 0.85 deg)."""
    s = make(
        seed=0,
        seconds=60.0,
        dt=0.02,
        dof=1,
        upper_amp=0.3,
        j_u=np.array([0.0, 1, 0]),
        r0=np.array([1.0, 0, 0, 0]),
    )
    elbow = correct_heading_elbow_offline(s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f)
    j1, j2 = elbow.axes.flexion_upper, elbow.axes.pronation_forearm
    flex, pron = em.normalised_axis_rates(s.q_u, elbow.q_world_from_forearm, s.gyr_u, s.gyr_f, j1, j2)
    assert elbow.axes.excited and flex > 10.0 and pron < 1.0
    assert em.normalised_residual(s.q_u, elbow.q_world_from_forearm, s.gyr_u, s.gyr_f, j1, j2) <= 1.0
    r = correct_heading_elbow_or_hinge(s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f)
    late = s.t > 10
    err_elbow = np.mean(rel_error_deg(s.q_u, elbow.q_world_from_forearm, s.q_u_true, s.q_f_true)[late])
    err = np.mean(rel_error_deg(s.q_u, r.q_world_from_forearm, s.q_u_true, s.q_f_true)[late])
    assert r.model == "hinge" and "elbow axes: ok; the motion is a hinge" in r.note, r.note
    assert r.elbow_axes_hold  # the 2-DoF axes explained the motion: the calibration keeps them
    assert err < err_elbow


#: The bands twisted a quarter turn on the arm (sensor y along the flexion axis, as the 2017 report wore
#: them), with 4 deg of soft tissue.
TWISTED_BANDS = (
    SimConfig()
    .with_sensors(soft_tissue_deg=4.0)
    .with_geometry(upper_twist_rad=np.pi / 2, forearm_twist_rad=np.pi / 2)
)


def _mae(res, name, truth_rad):
    return float(np.mean(np.abs(res.columns[name] - np.degrees(truth_rad))))


@pytest.mark.parametrize("range_test", [True, False])
def test_a_real_elbow_without_pronation_is_not_turned_half_round_by_the_hinge(monkeypatch, range_test):
    """A real elbow flexed in the sagittal plane without pronation (``report_planar``): the 2-DoF axes
    are identified and explain the motion, the pronation axis never turns, so the hinge is compared;
    its horizontal axis also fits the heading 180 deg away. The elbow's range of motion now gives the
    hinge its sign (``axis.range_sign``); without it the hinge took the mirror here (elbow angle
    92.5 deg off), and the 2-DoF result is kept where the hinge heading disagrees with it (0.58 deg):
    the guard for motions the range test cannot decide (an upper arm raised little)."""
    if not range_test:
        monkeypatch.setattr(axis_module, "range_sign", lambda *args: 0)
    rec, truth = simulate("report_planar", 60.0, seed=4, config=TWISTED_BANDS)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    res = process_recording(rec, "default")
    assert _mae(res, "elbow_angle_deg", truth.elbow_angle_rad) < 2.0
    assert res.meta["heading_correction"] == "elbow"
    assert any("deg from it" in n for n in res.notes) is not range_test, res.notes


def _reach_without_pronation(seconds, rng):
    """Reaching in varied planes with the elbow bending, the forearm never turning about its axis."""
    start = M.rest_pose(rng)
    seq = M.PoseSequence(start).hold(M.REST_START_S)
    while seq.t < seconds:
        seq.move(
            {
                "shoulder_plane": M._u(rng, 0.0, 100.0),
                "shoulder_elevation": M._u(rng, 20.0, 100.0),
                "shoulder_axial": M._u(rng, -30.0, 40.0),
                "elbow_flexion": M._u(rng, 10.0, 120.0),
            },
            M._u(rng, 1.0, 2.0),
        )
        seq.hold(M._u(rng, 0.1, 0.6))
    return seq.build()


def test_the_hinge_refining_a_2dof_result_keeps_its_axes_for_the_calibration(monkeypatch):
    """Where the hinge only refines identified 2-DoF axes whose pronation axis never turned, the
    calibration keeps those axes: fitted afresh on the hinge-corrected motion it found the flexion axis
    unidentified and assumed the default band twist (flexion 92 deg off, the elbow angle right)."""
    monkeypatch.setitem(M.MOTIONS, "reach_without_pronation", _reach_without_pronation)
    rec, truth = simulate("reach_without_pronation", 60.0, seed=203, config=TWISTED_BANDS)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    res = process_recording(rec, "default")
    assert res.meta["heading_correction"] == "hinge"
    assert res.calibration.quality["axes_source"].startswith("heading corrector")
    assert _mae(res, "elbow_angle_deg", truth.elbow_angle_rad) < 1.0
    assert _mae(res, "elbow_flexion_deg", truth.elbow_flexion_rad) < 1.0


def _biceps_curls(seconds, rng):
    """Curls with the upper arm hanging still: the elbow 90-140 deg and back to 0-15, no pronation."""
    start = M.rest_pose(rng)
    seq = M.PoseSequence(start).hold(M.REST_START_S)
    while seq.t < seconds:
        seq.move({"elbow_flexion": M._u(rng, 90.0, 140.0)}, M._u(rng, 0.8, 1.6))
        seq.hold(M._u(rng, 0.05, 0.4))
        seq.move({"elbow_flexion": M._u(rng, 0.0, 15.0)}, M._u(rng, 0.8, 1.6))
        seq.hold(M._u(rng, 0.05, 0.4))
    return seq.build()


@pytest.mark.parametrize(
    ("seed", "seconds", "config"),
    [
        (419, 60.0, SimConfig().with_geometry(upper_twist_rad=0.4, forearm_twist_rad=0.4)),
        (
            594,
            30.0,
            SimConfig().with_sensors(soft_tissue_deg=4.0).with_geometry(carrying_rad=np.deg2rad(22.0)),
        ),
    ],
)
def test_biceps_curls_with_a_still_upper_arm_keep_the_2dof_result(monkeypatch, seed, seconds, config):
    """The upper arm does not turn, so the hinge's axis in its frame is not observed (information
    below ``HINGE_UNOBSERVED_INFORMATION_RAD_S``) and the hinge heading that aligns it is arbitrary
    (145-161 deg off here, the elbow angle 20.1 / 21.2 deg off): it is not taken on its residual."""
    monkeypatch.setitem(M.MOTIONS, "biceps_curls", _biceps_curls)
    rec, truth = simulate("biceps_curls", seconds, seed=seed, config=config)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    quats, _ = _orientations(rec, "default", False, "vqf")
    r = correct_heading_elbow_or_hinge(
        rec.t, quats["upper"], quats["forearm"], su.gyr_rad_s, sf.gyr_rad_s, su.acc_m_s2, sf.acc_m_s2
    )
    assert r.hinge_axes is not None and r.hinge_axes.information_rad_s < HINGE_UNOBSERVED_INFORMATION_RAD_S
    assert r.model == "elbow" and "the hinge's axis is not observed" in r.note, r.note
    res = process_recording(rec, "default")
    assert _mae(res, "elbow_angle_deg", truth.elbow_angle_rad) < 2.0


def _noise_residuals(rng, n_indep: int, extra_rms: float = 0.0) -> tuple[float, float]:
    """``(r_hinge, r_2dof)`` (rad/s) of ``n_indep`` independent samples of isotropic relative-rate
    noise (0.05 rad/s per component): the hinge leaves two components, the 2-DoF plane one; plus,
    for the hinge, a rate ``extra_rms`` it does not allow (a pronation)."""
    e = rng.normal(0.0, 0.05, size=(n_indep, 3))
    r_h2 = np.mean(e[:, 0] ** 2 + e[:, 1] ** 2) + extra_rms**2
    return float(np.sqrt(r_h2)), float(np.sqrt(np.mean(e[:, 0] ** 2)))


@pytest.mark.parametrize("moving_s", [10.0, 60.0])
def test_a_true_hinge_is_rejected_at_most_at_the_tests_level(moving_s):
    """Isotropic noise alone leaves the hinge twice the 2-DoF model's squared residual in expectation;
    the choice rejects a true hinge at about :data:`HINGE_REJECT_LEVEL`'s complement (1 %), where
    comparing at the mean (the rule before round 16) rejected it about half the time."""
    rng = np.random.default_rng(0)
    n = round(moving_s / hm.CORRELATION_TIME_S)
    pairs = [_noise_residuals(rng, n) for _ in range(2000)]
    rejected = np.mean([not hinge_explains(r_h, r_e, moving_s) for r_h, r_e in pairs])
    at_mean = np.mean([r_h**2 > HINGE_RATIO * r_e**2 for r_h, r_e in pairs])
    assert rejected <= 0.025
    assert 0.3 < at_mean < 0.7


@pytest.mark.parametrize("moving_s", [10.0, 60.0])
def test_a_pronating_forearm_rejects_the_hinge(moving_s):
    """A forearm turning about its own axis at 0.3 rad/s rms (less than a Myo arm's; simulated Myo
    motions: ratios 23-1400) leaves the hinge a residual the noise cannot explain."""
    rng = np.random.default_rng(1)
    n = round(moving_s / hm.CORRELATION_TIME_S)
    pairs = [_noise_residuals(rng, n, extra_rms=0.3) for _ in range(200)]
    assert not any(hinge_explains(r_h, r_e, moving_s) for r_h, r_e in pairs)


@given(
    st.floats(0.01, 1.0),
    st.floats(0.5, 20.0),
    st.floats(1.0, 600.0),
    st.floats(1.0, 600.0),
)
def test_more_motion_never_lets_a_rejected_hinge_stand(r_e, ratio, s_short, s_long):
    """The threshold tightens as the motion grows (more samples, a sharper test): a hinge rejected on
    less motion is rejected on more at the same ratio; and a hinge at the mean ratio always stands."""
    s_short, s_long = sorted((s_short, s_long))
    r_h = math.sqrt(ratio) * r_e
    if not hinge_explains(r_h, r_e, s_short):
        assert not hinge_explains(r_h, r_e, s_long)
    assert hinge_explains(math.sqrt(HINGE_RATIO) * r_e, r_e, s_short)


def test_no_motion_leaves_nothing_to_compare():
    assert not hinge_explains(float("nan"), 0.1, 30.0)
    assert not hinge_explains(0.1, float("nan"), 30.0)


@given(st.floats(0.005, 1.0), st.floats(0.1, 50.0), st.floats(1.0, 600.0))
def test_offline_a_hinge_stands_against_unidentified_2dof_axes_unless_rejected(r_e, ratio, moving_s):
    """Identified 2-DoF axes: the hinge must fit at the ratio's mean. Unidentified ones: it stands
    unless the relative rate rejects it (:func:`hinge_explains`); never on a residual the mean
    comparison would not let through where the axes are identified but the test rejects."""
    r_h = math.sqrt(ratio) * r_e
    at_mean = r_h**2 <= HINGE_RATIO * r_e**2
    assert offline_hinge_fits(r_h, r_e, True, moving_s) == at_mean
    assert offline_hinge_fits(r_h, r_e, False, moving_s) == (at_mean or hinge_explains(r_h, r_e, moving_s))
    if offline_hinge_fits(r_h, r_e, True, moving_s):
        assert offline_hinge_fits(r_h, r_e, False, moving_s)


def test_offline_unidentified_axes_give_the_hinge_the_noises_spread():
    """A minute of motion: a ratio of 2.25 (OpenAXES circle-250 with a gyroscope scale error) lets the
    hinge stand against unidentified axes, not against identified ones; a pronating forearm's 23 does
    not (simulated Myo motions: 23-1400)."""
    r_e = 0.018
    assert offline_hinge_fits(math.sqrt(2.25) * r_e, r_e, False, 60.0)
    assert not offline_hinge_fits(math.sqrt(2.25) * r_e, r_e, True, 60.0)
    assert not offline_hinge_fits(math.sqrt(23.0) * r_e, r_e, False, 60.0)
