"""A band that slides round the limb during a long session: the simulator's slip, and the online
heading filters following it (windowed re-fits) and saying so (``axes_moves``, process notes).

Thresholds: the rigid, no-slip figures of the same motions (online elbow-angle error 0.1-0.3 deg
per 50 s after the first minute) plus margin; with the axes of before the slip kept (the filters
before windowed re-fits), the error over the last 50 s of these runs was 1-4 deg.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.anatomy import X_AXIS
from armtrack.core.quat import (
    angle_between,
    heading_quat,
    qconj,
    qmult,
    qrotate,
    quat_from_axis_angle,
)
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.heading import OnlineHeadingCorrector
from armtrack.pipeline.process import process_recording
from armtrack.sources.simulator import SimConfig, simulate
from armtrack.sources.simulator.sensor_model import SensorModel
from band_checks import assert_gyro_integrates_to_the_band

RATE = 50.0


def _slipping(upper_deg: float = 0.0, forearm_deg: float = 0.0, at_s: float = 0.0, ideal: bool = False):
    base = SimConfig.ideal() if ideal else SimConfig()
    return SimConfig(
        rate_hz=base.rate_hz,
        geometry=base.geometry,
        upper_sensor=base.upper_sensor.with_(slip_deg=upper_deg, slip_at_s=at_s),
        forearm_sensor=base.forearm_sensor.with_(slip_deg=forearm_deg, slip_at_s=at_s),
    )


# ------------------------------------------------------------------------------------------ simulator


def test_no_slip_by_default():
    assert not SensorModel().slips
    _, tr = simulate("random", 5.0, 1)
    for name in ("upper", "forearm"):
        assert np.all(tr.wobble_rad[name] == 0.0)


@pytest.mark.parametrize("bad", [{"slip_s": 0.0}, {"slip_s": -1.0}, {"slip_at_s": -1.0}])
def test_slip_parameters_are_checked(bad):
    with pytest.raises(ValueError, match="slip"):
        SensorModel(slip_deg=10.0, **bad)


@given(
    deg=st.floats(-60, 60).filter(lambda d: abs(d) > 1e-3),
    at=st.floats(0, 100),
    dur=st.floats(0.1, 10),
)
@settings(max_examples=50, deadline=None)
def test_slip_profile_goes_from_zero_to_the_slip_monotonically(deg, at, dur):
    m = SensorModel(slip_deg=deg, slip_at_s=at, slip_s=dur)
    t = np.linspace(at - 1.0, at + dur + 1.0, 400)
    s = m.slip_rad(t)
    assert np.all(s[t <= at] == 0.0)
    np.testing.assert_allclose(s[t >= at + dur], np.deg2rad(deg), rtol=1e-12)
    steps = np.diff(s) * np.sign(deg)
    assert np.all(steps >= -1e-15)


def test_slip_turns_the_band_about_its_long_axis_and_leaves_the_arm_alone():
    _, tr0 = simulate("random", 20.0, 2, SimConfig.ideal())
    _, tr1 = simulate("random", 20.0, 2, _slipping(25.0, -15.0, at_s=8.0, ideal=True))
    for name in ("q_world_from_humerus", "q_world_from_forearm", "elbow_flexion_rad", "elbow_angle_rad"):
        np.testing.assert_array_equal(getattr(tr0, name), getattr(tr1, name))
    t = tr1.t
    for name, q0, q1, deg in (
        ("upper", tr0.q_world_from_upper_sensor, tr1.q_world_from_upper_sensor, 25.0),
        ("forearm", tr0.q_world_from_forearm_sensor, tr1.q_world_from_forearm_sensor, -15.0),
    ):
        before, after = t < 8.0, t >= 10.0
        assert np.max(angle_between(q0[before], q1[before])) < 1e-12
        # after the slip: the band is turned by the slip about its own x, the segment's long axis
        expected = qmult(q0[after], quat_from_axis_angle(X_AXIS, np.deg2rad(deg)))
        assert np.max(angle_between(q1[after], expected)) < 1e-9
        # and the truth's band-motion rotation vector says so
        np.testing.assert_allclose(
            tr1.wobble_rad[name][after],
            np.broadcast_to(np.deg2rad(deg) * X_AXIS, (after.sum(), 3)),
            atol=1e-12,
        )


def test_gyro_integrates_through_the_slip():
    """Strapdown integration of the ideal gyroscope reproduces the slipping band (consistency)."""
    _, tr = simulate(
        "random", 12.0, 1, _slipping(30.0, -20.0, at_s=4.0, ideal=True).with_sensors(soft_tissue_deg=2.0)
    )
    assert_gyro_integrates_to_the_band(tr)


# ------------------------------------------------------------------------------------ online, 2 DoF


def _online_elbow_angle_error(config, seconds, seed=0):
    rec, truth = simulate("random", seconds, seed, config)
    for s in rec.sensors.values():
        s.quat_wxyz = None  # 6D: the Myo's onboard heading is not used
    res = process_recording(rec, "default", online=True)
    err = np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    return res.columns["t"], err, res.notes


def test_online_elbow_filter_follows_a_slid_upper_band_and_says_so():
    t, err, notes = _online_elbow_angle_error(_slipping(25.0, 0.0, at_s=110.0), 240.0)
    moved = [n for n in notes if "axes moved" in n]
    assert len(moved) == 1, notes  # one slide, one note
    assert "recalibrate" in moved[0]
    t_moved = float(moved[0].split(" deg in the bands' frames ")[1].split(" s after")[0])
    deg = float(moved[0].split("moved by ")[1].split(" deg")[0])
    assert 110.0 < t_moved < 190.0 and 15.0 <= deg <= 35.0
    # recovered: the last 50 s are as good as a band that stayed put
    assert np.mean(err[t >= 190.0]) < 0.8
    assert np.mean(err[(t >= 60.0) & (t < 110.0)]) < 0.8  # and before the slip


def test_online_elbow_filter_reports_no_move_when_the_bands_stay_put():
    t, err, notes = _online_elbow_angle_error(SimConfig(), 240.0)
    assert not [n for n in notes if "axes moved" in n], notes
    assert np.mean(err[t >= 60.0]) < 0.8


# ------------------------------------------------------------------------------------ online, 1 DoF


def _body_rate(q: np.ndarray, dt: float) -> np.ndarray:
    return 2 * qmult(qconj(q), np.gradient(q, dt, axis=0))[:, 1:]


def _slid_hinge(seconds: float, slip_at_s: float, slip_deg: float, dt: float = 1.0 / RATE):
    """A hinge pair whose upper sensor turns about all three axes (yaw, roll, pitch) while the
    forearm bends about a hinge along both sensors' x; at ``slip_at_s`` the forearm sensor turns by
    ``slip_deg`` about its own z over 2 s, so the hinge axis moves in its frame. Returns the sensors'
    orientations, rates (rad/s) and specific forces (m/s^2), and the hinge axis in the forearm
    sensor's frame after the slip."""
    t = np.arange(0, seconds, dt)
    w = 2 * np.pi
    yaw = 0.9 * np.sin(w * 0.21 * t) + 0.4 * np.sin(w * 0.43 * t)
    roll = 0.5 * np.sin(w * 0.17 * t + 1.0)
    pitch = 0.4 * np.sin(w * 0.27 * t + 2.0)
    q_u = qmult(
        quat_from_axis_angle([0, 0, 1.0], yaw),
        qmult(quat_from_axis_angle([1.0, 0, 0], roll), quat_from_axis_angle([0, 1.0, 0], pitch)),
    )
    x = np.array([1.0, 0.0, 0.0])
    theta = 0.8 * np.sin(w * 0.33 * t + 0.5) + 1.0
    q_seg_f = qmult(q_u, quat_from_axis_angle(x, theta))
    n = np.array([0.0, 0.0, 1.0])
    slip = SensorModel(slip_deg=slip_deg, slip_at_s=slip_at_s, slip_s=2.0).slip_rad(t)
    q_f = qmult(q_seg_f, quat_from_axis_angle(n, slip))  # the sensor on its forearm
    p_u = np.stack([0.3 * np.sin(w * 0.3 * t), 0.2 * np.cos(w * 0.45 * t), 0 * t], axis=1)
    p_f = p_u + qrotate(q_u, np.array([0.02, 0.25, 0.0])) - qrotate(q_seg_f, np.array([0.03, -0.2, 0.01]))
    g = np.array([0.0, 0.0, 9.81])

    def specific_force(p, q):
        return qrotate(qconj(q), np.gradient(np.gradient(p, dt, axis=0), dt, axis=0) + g)

    sl = slice(3, -3)
    out = (
        q_u,
        q_f,
        _body_rate(q_u, dt),
        _body_rate(q_f, dt),
        specific_force(p_u, q_u),
        specific_force(p_f, q_f),
    )
    j_f_after = qrotate(quat_from_axis_angle(n, -slip[-1]), x)
    return tuple(a[sl] for a in out), j_f_after


def test_online_hinge_filter_refits_on_its_window_after_a_slip():
    delta0 = np.deg2rad(30.0)  # the forearm's 6D heading starts 30 deg off the upper arm's
    (q_u, q_f, gyr_u, gyr_f, acc_u, acc_f), j_f_after = _slid_hinge(200.0, slip_at_s=110.0, slip_deg=25.0)
    corr = OnlineHeadingCorrector(1.0 / RATE, dof=1)
    corr.process(q_u, qmult(heading_quat(-delta0), q_f), gyr_u, gyr_f, acc_u, acc_f)
    assert corr.axes is not None
    # the forearm's axis estimate followed the sensor's turn on the forearm
    assert np.rad2deg(hm.axis_angle_signless(corr.axes.j_forearm, j_f_after)) < 3.0
    assert abs(np.rad2deg(hm.wrap(corr.delta_rad - delta0))) < 2.0
    # reported, once the re-fits' windows held more of the new mounting than of the old
    assert len(corr.axes_moves) == 1 and 110.0 < corr.axes_moves[0][0] < 200.0
    assert 15.0 < corr.axes_moves[0][1] < 35.0


def test_online_hinge_filter_reports_no_move_without_a_slip():
    (q_u, q_f, gyr_u, gyr_f, acc_u, acc_f), _ = _slid_hinge(200.0, slip_at_s=0.0, slip_deg=0.0)
    corr = OnlineHeadingCorrector(1.0 / RATE, dof=1)
    corr.process(q_u, q_f, gyr_u, gyr_f, acc_u, acc_f)
    assert corr.axes_moves == []
    assert abs(np.rad2deg(hm.wrap(corr.delta_rad))) < 2.0


def test_axes_move_watch_records_moves_beyond_the_threshold_only():
    w = hm.AxesMoveWatch()
    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    small = qrotate(quat_from_axis_angle([0, 0, 1.0], np.deg2rad(5.0)), x)
    big = qrotate(quat_from_axis_angle([0, 0, 1.0], np.deg2rad(20.0)), x)
    assert w.observe(0.0, x, y) is None  # the reference
    assert w.observe(1.0, small, y) is None
    assert w.observe(2.0, -x, -y) is None  # an axis has no sign
    assert w.observe(3.0, x, big) == pytest.approx(np.rad2deg(hm.axis_angle_signless(y, big)), abs=1e-9)
    assert w.observe(4.0, x, big) is None  # the new reference
    assert [m[0] for m in w.moves] == [3.0]
    # a further move within a minute extends the same move, its angle counted from before it
    bigger = qrotate(quat_from_axis_angle([1.0, 0, 0], np.deg2rad(40.0)), y)
    assert w.observe(30.0, x, bigger) == pytest.approx(40.0, abs=1e-9)
    assert w.moves == [(3.0, pytest.approx(40.0, abs=1e-9))]
    # one later is a move of its own
    assert w.observe(200.0, x, y) == pytest.approx(40.0, abs=1e-9)
    assert [m[0] for m in w.moves] == [3.0, 200.0]


def test_cli_simulates_a_slip_and_process_online_notes_it(tmp_path):
    from armtrack.cli.main import main
    from armtrack.core.recording_csv import read_table_csv

    rec, out = tmp_path / "rec.csv", tmp_path / "out.csv"
    args = ["simulate", "--seconds", "240", "--seed", "0", "--out", str(rec)]
    assert main([*args, "--slip-upper-deg", "25", "--slip-at-s", "110"]) == 0
    assert main(["process", str(rec), "--online", "--out", str(out), "--quiet"]) == 0
    _, meta = read_table_csv(out)
    notes = [v for k, v in meta.items() if k.startswith("note_")]
    assert any("axes moved" in n and "recalibrate" in n for n in notes), notes


@pytest.mark.parametrize("bad", [["--slip-at-s", "-1"], ["--slip-at-s", "30"]])
def test_cli_refuses_a_slip_outside_the_session(tmp_path, bad, capsys):
    from armtrack.cli.main import main

    code = main(
        ["simulate", "--seconds", "30", "--out", str(tmp_path / "r.csv"), "--slip-upper-deg", "10", *bad]
    )
    assert code != 0
    assert "--slip-at-s" in capsys.readouterr().err
