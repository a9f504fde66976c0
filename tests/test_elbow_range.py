"""The elbow's range of motion tells a heading from its mirror twin (armtrack.kinematics.elbow_range)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.quat import qconj, qmult, qrotate, quat_from_axis_angle, quat_from_rotvec
from armtrack.kinematics import elbow_range as er
from armtrack.kinematics.axis import fix_axis_signs, range_sign
from armtrack.kinematics.elbow_twin import TwinCosts
from armtrack.pipeline.process import process_recording
from armtrack.sources.simulator import SimConfig, simulate
from armtrack.sources.simulator import motions as M

X, Y, Z = np.eye(3)


def _band_twist(twist):
    return quat_from_axis_angle(X, twist)


def _heading(h):
    return quat_from_axis_angle(Z, h)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    st.floats(-np.pi, np.pi),
    st.floats(-np.pi, np.pi),
    st.floats(-3.0, 3.0),
    st.floats(-0.4, 0.4),
    st.floats(-np.pi, np.pi),
)
def test_the_signed_flexion_is_the_turn_about_the_flexion_axis(rv, twist_u, twist_f, theta, carry, h):
    """Any upper band orientation, any band twists, a carrying angle (a turn towards the flexion
    axis, out of the flexion plane) and a heading error the correction removes: the measured flexion
    is the turn of the forearm band's x about the flexion axis."""
    q_u = quat_from_rotvec(np.array(rv))
    j1 = np.array([0.0, math.cos(twist_u), math.sin(twist_u)])  # across the upper band's x
    anterior = np.cross(X, j1)
    q_f = qmult(
        q_u,
        qmult(
            quat_from_axis_angle(j1, theta),
            qmult(quat_from_axis_angle(anterior, carry), _band_twist(twist_f)),
        ),
    )
    q_f_measured = qmult(_heading(-h), q_f)  # the forearm's heading drifted by -h
    got = er.signed_flexion_rad(q_u[None], q_f_measured[None], np.array([h]), j1)[0]
    assert math.remainder(got - theta, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def _planar_curl(elevation_deg, twist_u=0.7, twist_f=-1.9, n=500):
    """An upper arm held ``elevation_deg`` from hanging, the forearm curled 5 -> 140 -> 5 deg, every
    turn about world y; returns ``(q_u, q_f, j1)`` (bands x distal, twisted about it)."""
    theta = np.deg2rad(5.0 + 135.0 * np.sin(np.linspace(0.0, np.pi, n)))
    phi = np.full(n, np.deg2rad(elevation_deg))
    q_hang = quat_from_axis_angle(Y, np.pi / 2)  # band x straight down, band y along world y
    q_u = qmult(quat_from_axis_angle(Y, phi), qmult(q_hang, _band_twist(twist_u)))
    q_f = qmult(quat_from_axis_angle(Y, phi + theta), qmult(q_hang, _band_twist(twist_f)))
    j1 = np.array([0.0, math.cos(twist_u), -math.sin(twist_u)])  # world y in the upper band frame
    return q_u, q_f, j1


def test_the_twin_of_a_curl_under_a_raised_upper_arm_bends_past_the_upper_arm():
    """Upper arm raised 30 deg: the twin's flexion is 2 x 30 deg more, past 165 at the top of the curl."""
    q_u, q_f, j1 = _planar_curl(30.0)
    n = len(q_u)
    theta = np.rad2deg(er.signed_flexion_rad(q_u, q_f, np.zeros(n), j1))
    twin = np.rad2deg(er.signed_flexion_rad(q_u, q_f, np.full(n, np.pi), j1))
    assert theta.min() == pytest.approx(5.0, abs=1e-6) and theta.max() == pytest.approx(140.0, abs=0.01)
    folded = np.mod(-twin, 360.0)  # the twin bends the other way round, by 2 phi more
    assert folded.min() == pytest.approx(65.0, abs=1e-6) and folded.max() == pytest.approx(200.0, abs=0.01)
    assert er.outside_fraction(np.deg2rad(theta)) == 0.0
    assert er.outside_fraction(np.deg2rad(twin)) > 0.1
    assert er.range_verdict(10.0, q_u, q_f, np.zeros(n), j1) == 1
    assert er.range_verdict(10.0, q_u, q_f, np.full(n, np.pi), j1) == -1  # handed the twin: take its twin


def test_with_the_upper_arm_hanging_the_twin_is_a_mirror_and_there_is_no_verdict():
    """Upper arm hanging: the twin's flexion is the true one's mirror, inside the range (and the
    elbow angle is the same: nothing to decide)."""
    q_u, q_f, j1 = _planar_curl(0.0)
    n = len(q_u)
    twin = er.signed_flexion_rad(q_u, q_f, np.full(n, np.pi), j1)
    np.testing.assert_allclose(-twin, er.signed_flexion_rad(q_u, q_f, np.zeros(n), j1), atol=1e-9)
    assert er.range_verdict(10.0, q_u, q_f, np.zeros(n), j1) == 0


def test_the_prior_prefers_the_hypothesis_that_bends_the_elbow_less():
    """A tie-break: the twin bends the elbow 2 phi more (phi = 30 deg here); nothing with the upper
    arm hanging, where the two bend it alike."""
    q_u, q_f, j1 = _planar_curl(30.0)
    n = len(q_u)
    assert er.flexion_prior(q_u, q_f, np.zeros(n), j1) == 1
    assert er.flexion_prior(q_u, q_f, np.full(n, np.pi), j1) == -1
    assert er.flexion_prior(q_u, q_f, np.zeros(n), -j1) == 1  # the axis's sign is free
    q_u, q_f, j1 = _planar_curl(0.0)
    assert er.flexion_prior(q_u, q_f, np.zeros(n), j1) == 0
    q_u, q_f, j1 = _planar_curl(np.rad2deg(er.PRIOR_FLEXION_GAP_RAD) / 2 - 1.0)  # twin 2 deg within the gap
    assert er.flexion_prior(q_u, q_f, np.full(n, np.pi), j1) == 0


def test_online_with_twisted_bands_the_first_side_is_the_one_that_bends_the_elbow_less():
    """The report's sagittal lifts, the bands twisted -0.08 / 1.6 rad: the first re-fits, which no test
    decides yet, took the heading prior's side, the twin (elbow angle 49 deg off over the first 15 s,
    13.1 over the minute); the tie-break takes the side that bends the elbow less."""
    cfg = (
        SimConfig()
        .with_sensors(soft_tissue_deg=0.0)
        .with_geometry(upper_twist_rad=-0.08, forearm_twist_rad=1.6)
    )
    rec, truth = simulate("report_planar", 60.0, seed=1014, config=cfg)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    res = process_recording(rec, online=True)
    err = np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    assert np.mean(err[rec.t < 15.0]) < 10.0
    assert np.mean(err) < 3.0


def test_a_brief_excursion_decides_nothing():
    """Outside the range for less than MIN_OUTSIDE_S in all: no verdict."""
    q_u, q_f, j1 = _planar_curl(30.0)
    n = len(q_u)
    frac = er.outside_fraction(er.signed_flexion_rad(q_u, q_f, np.full(n, np.pi), j1))
    short = 0.9 * er.MIN_OUTSIDE_S / frac  # a recording this long has the twin outside < MIN_OUTSIDE_S
    assert er.range_verdict(short, q_u, q_f, np.zeros(n), j1) == 0
    assert er.range_verdict(1.2 * er.MIN_OUTSIDE_S / frac, q_u, q_f, np.zeros(n), j1) == 1


def test_the_flexion_axis_sign_is_free():
    """The fitted flexion axis's sign is arbitrary: the test takes the better sign."""
    q_u, q_f, j1 = _planar_curl(30.0)
    n = len(q_u)
    assert er.range_verdict(10.0, q_u, q_f, np.zeros(n), -j1) == 1


@pytest.mark.parametrize(
    ("j1", "j2", "along"),
    [
        ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], True),  # a Myo pair
        ([0.0, 0.6, -0.8], [-0.95, 0.3, 0.0], True),  # twisted bands; the pronation axis 18 deg off x
        ([0.6, 0.8, 0.0], [1.0, 0.0, 0.0], False),  # the flexion axis 37 deg from across the upper x
        ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], False),  # the pronation axis across the forearm band
    ],
)
def test_the_test_applies_only_to_bands_along_the_limb(j1, j2, along):
    assert er.bands_along_limb(np.array(j1), np.array(j2)) is along


def test_a_hinge_axis_across_both_bands_gets_its_sign_from_the_range():
    """The hinge model's twin is its axis's relative sign (``axis.fix_axis_signs``): on the curl
    under a raised upper arm, the range keeps the right sign and flips the wrong one."""
    twist_f = -1.9
    q_u, q_f, j_u = _planar_curl(30.0, twist_f=twist_f)
    j_f = np.array([0.0, math.cos(twist_f), -math.sin(twist_f)])  # world y in the forearm band frame
    assert er.hinge_across_bands(j_u, j_f)
    assert range_sign(j_u, j_f, q_u, q_f, 0.02) == 1
    assert range_sign(j_u, -j_f, q_u, q_f, 0.02) == -1
    np.testing.assert_allclose(fix_axis_signs(j_u, -j_f, q_u, q_f, *_rates(q_u, q_f))[1], j_f)
    assert range_sign(j_u, j_f, q_u, q_f, None) == 0  # no sample step: no durations
    assert not er.hinge_across_bands(j_u, np.array([1.0, 0.0, 0.0]))


def _rates(q_u, q_f, dt=0.02):
    """Each band's rate (its own frame) of the curl sampled at ``dt``, and ``dt`` (no accelerometers)."""

    def rate(q):
        dq = qmult(qconj(q[:-1]), q[1:])
        w = 2.0 * dq[:, 1:] * np.sign(dq[:, :1]) / dt
        return np.vstack([w, w[-1:]])

    return rate(q_u), rate(q_f), None, None, dt


def test_the_range_decides_before_the_accelerations_but_not_against_the_gyroscopes():
    # the accelerations lean to the twin (ratio 2.1) but the twin bends past the upper arm
    assert not TwinCosts(10.0, 10.0, 250.0, 120.0, by_range=1).twin_wins
    assert TwinCosts(10.0, 10.0, 250.0, 120.0, by_range=1).keep_wins
    # no joint-centre fit (too little rotation): the range alone decides
    assert TwinCosts(5.0, 6.0, float("nan"), float("nan"), by_range=-1).twin_wins
    # outside planar motion the gyroscopes decide alone
    assert not TwinCosts(10.0, 300.0, 0.0, 0.0, by_gyro=True, by_range=-1).twin_wins


@given(
    st.floats(0.0, 1e4),
    st.floats(0.0, 1e4),
    st.floats(0.0, 1e4),
    st.floats(0.0, 1e4),
    st.booleans(),
    st.sampled_from([-1, 0, 1]),
)
def test_the_test_never_decides_both_ways(gk, gt, ak, at, by_gyro, by_range):
    costs = TwinCosts(gk, gt, ak, at, by_gyro, by_range)
    assert not (costs.twin_wins and costs.keep_wins)
    if by_gyro or costs.keep_wins:  # decided on evidence: the same rule either way round
        assert costs.keep_wins == TwinCosts(gt, gk, at, ak, by_gyro, -by_range).twin_wins


def _curl_under_raised_arm(seconds, rng):
    """The review's ``planar_still``: upper arm still, raised forward 15-40 deg; the elbow curls
    5-120 deg with the forearm held at a random pronation."""
    start = {
        "shoulder_plane": 90.0,
        "shoulder_elevation": M._u(rng, 15.0, 40.0),
        "shoulder_axial": 0.0,
        "elbow_flexion": 10.0,
        "elbow_pronation": M._u(rng, 0.0, 90.0),
    }
    seq = M.PoseSequence(start).hold(M.REST_START_S)
    while seq.t < seconds:
        seq.move({"elbow_flexion": M._u(rng, 5.0, 120.0)}, M._u(rng, 1.0, 2.5))
        seq.hold(M._u(rng, 0.2, 1.0))
    return seq.build()


@pytest.mark.parametrize(
    ("seed", "seconds", "carry_deg", "soft_deg", "online"),
    [
        (579, 30.0, None, None, False),
        (372, 60.0, 25.0, 0.0, False),
        (318, 60.0, 20.0, 0.0, True),
        (651, 120.0, 22.0, 4.0, True),
    ],
)
def test_a_curl_under_a_still_raised_upper_arm_gets_the_elbow_the_right_way_round(
    monkeypatch, seed, seconds, carry_deg, soft_deg, online
):
    """Neither the gyroscopes nor the joint-centre accelerations tell these twins apart (a still upper
    arm); before the range test they were 48 / 63 deg (offline) and 55 deg (online) off. The last
    one's early re-fits had wrong axes, leaving the running heading 90 deg off, where the running-side
    rule is a coin: the tie-break decides there (38.0 deg -> 2.9)."""
    monkeypatch.setitem(M.MOTIONS, "curl_under_raised_arm", _curl_under_raised_arm)
    cfg = SimConfig()
    if soft_deg is not None:
        cfg = cfg.with_sensors(soft_tissue_deg=soft_deg)
    if carry_deg is not None:
        cfg = cfg.with_geometry(carrying_rad=math.radians(carry_deg))
    rec, truth = simulate("curl_under_raised_arm", seconds, seed=seed, config=cfg)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    res = process_recording(rec, online=online)
    err = np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    assert np.mean(err) < (3.0 if online else 2.0)


@settings(max_examples=80, deadline=None)
@given(
    st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
)
def test_the_start_heading_is_the_turn_that_brings_the_forearm_band_closest_to_the_upper(rv_u, rv_f):
    """One sample, any orientations: no turn of the forearm about the vertical puts its band's x closer
    to the upper band's x than the start heading does."""
    q_u, q_f = quat_from_rotvec(np.array(rv_u)), quat_from_rotvec(np.array(rv_f))
    start = er.LeastFlexionHeading()
    start.update(q_u, q_f)
    xu = qrotate(q_u, X)

    def angle(h):
        return math.acos(np.clip(float(qrotate(qmult(_heading(h), q_f), X) @ xu), -1.0, 1.0))

    grid = np.linspace(-np.pi, np.pi, 721)
    assert angle(start.heading_rad) <= min(angle(h) for h in grid) + 1e-9


@settings(max_examples=50, deadline=None)
@given(st.lists(st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6), min_size=1, max_size=20))
def test_the_least_flexion_heading_of_a_batch_is_the_running_one_at_its_end(rows):
    """The batch form (the twist search's prior centre) and the sample-by-sample form (the online
    start heading) agree on any samples."""
    q_u = np.array([quat_from_rotvec(np.array(r[:3])) for r in rows])
    q_f = np.array([quat_from_rotvec(np.array(r[3:])) for r in rows])
    running = er.LeastFlexionHeading()
    for a, b in zip(q_u, q_f, strict=True):
        running.update(a, b)
    batch = er.least_flexion_heading(q_u, q_f)
    assert math.remainder(batch - running.heading_rad, 2 * math.pi) == pytest.approx(0.0, abs=1e-6)


@given(st.floats(-np.pi, np.pi), st.floats(0.2, 1.5), st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi))
def test_a_straight_arm_off_the_vertical_gets_its_heading_back(h, elevation, twist_u, twist_f):
    """Arm straight and raised, bands twisted anyhow, the forearm's 6D heading ``-h`` off: the start
    heading is ``h``; a second, plumb sample does not move it."""
    q_arm = qmult(quat_from_axis_angle(Y, elevation), quat_from_axis_angle(Y, np.pi / 2))
    q_u = qmult(q_arm, _band_twist(twist_u))
    q_f = qmult(_heading(-h), qmult(q_arm, _band_twist(twist_f)))
    start = er.LeastFlexionHeading()
    assert start.heading_rad == 0.0  # nothing seen
    start.update(q_u, q_f)
    assert math.remainder(start.heading_rad - h, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    plumb = quat_from_axis_angle(Y, np.pi / 2)
    start.update(plumb, qmult(_heading(1.0), plumb))
    assert math.remainder(start.heading_rad - h, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_online_the_output_before_the_first_fit_bends_the_elbow_least():
    """Bands twisted -1.37 / 2.48 rad, the report's sagittal lifts: before the first fit (the first
    2 s are a rest, arm hanging) the 6D relative heading left the elbow angle 31 deg off; the start
    heading leaves it within a few degrees."""
    cfg = SimConfig().with_geometry(upper_twist_rad=-1.37, forearm_twist_rad=2.48)
    rec, truth = simulate("report_planar", 10.0, seed=183, config=cfg)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    res = process_recording(rec, online=True)
    err = np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    rest = rec.t - rec.t[0] < M.REST_START_S
    assert np.mean(err[rest]) < 5.0
    raw = process_recording(rec, online=True, heading_correction=False)
    assert np.mean(np.abs(raw.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))[rest]) > 15.0


def _offline_elbow_mae_deg(motion, seed, twists_rad, carrying_rad, soft_tissue_deg) -> float:
    """Elbow-angle MAE (deg) of ``process``'s default, offline, from accelerometer and gyroscope alone,
    on 60 s of a simulated ``motion`` with both bands twisted by ``twists_rad`` (upper, forearm)."""
    cfg = (
        SimConfig()
        .with_geometry(
            upper_twist_rad=twists_rad[0], forearm_twist_rad=twists_rad[1], carrying_rad=carrying_rad
        )
        .with_sensors(soft_tissue_deg=soft_tissue_deg)
    )
    rec, truth = simulate(motion, 60.0, seed=seed, config=cfg)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    res = process_recording(rec)
    return float(np.mean(np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))))


def test_a_forearm_curled_under_a_still_raised_upper_arm_is_not_taken_bent_the_other_way():
    """The upper arm still at 72 deg of elevation, the forearm flexing and turning under it, both bands
    twisted: the motion leaves the flexion axis' twist unidentified and the heading prior picked a
    twist whose heading is 150 deg off (not the mirror twin, so the twin test does not see it) and
    whose elbow bends 156 deg on average (elbow angle 81 deg off). Of the twists that fit alike, the
    one that bends the elbow least is the truth (mean flexion 59 deg)."""
    assert _offline_elbow_mae_deg("planar_pron", 240, (0.7521, 2.0162), 0.0947, 1.0) < 2.0


def test_curls_under_a_hanging_upper_arm_take_the_alike_twist_that_bends_the_elbow_less():
    """Biceps curls, the upper arm hanging still, both bands twisted: two separate twists fit the
    gyroscopes alike, bending the elbow 83 and 64 deg on average; the heading prior took the first
    (elbow angle 16.6 deg off), the smaller flexion (by more than ALIKE_FLEXION_GAP_RAD) the truth."""
    assert _offline_elbow_mae_deg("curl_nopron", 25, (-2.4414, -0.4836), 0.2549, 2.0) < 2.0


def test_twists_the_motion_cannot_separate_are_decided_by_the_heading_that_bends_the_elbow_least():
    """A still upper arm, both bands twisted: the flexion axis' twist and the relative heading trade
    off (hanging: round the whole circle within 8 of chi-square; raised: two exact solutions 0.25
    apart). The prior that decides is centred on the least-flexion heading over the fit's samples, no
    longer on zero (the 6D filters' start headings, which are arbitrary): before, 7.9 and 17.4 deg."""
    assert _offline_elbow_mae_deg("curl_nopron", 143, (-0.9998, 1.3272), 0.2073, 0.0) < 2.0
    assert _offline_elbow_mae_deg("planar_still", 21, (-0.1322, -3.1312), 0.2842, 2.0) < 2.0
