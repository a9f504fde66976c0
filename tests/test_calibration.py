"""Sensor-to-segment calibration: static poses, functional movements, auto calibration, JSON files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from armtrack.core.anatomy import (
    Q_WORLD_FROM_REF,
    quat_humerus_from_forearm,
    quat_mounting,
    quat_ref_from_humerus,
)
from armtrack.core.quat import angle_between, heading_quat, normalize, qconj, qmult, qrotate, quat_from_rotvec
from armtrack.core.recording import GRAVITY_M_S2, Recording, SensorData
from armtrack.kinematics.calibration import (
    Calibration,
    auto_calibration,
    calibrate_functional,
    calibrate_static,
    calibrate_two_poses,
    hinge_axes_from_gyro,
    load_calibration,
    mirror_quat,
    mirror_vectors,
    save_calibration,
)

D = np.deg2rad
UP = np.array([0.0, 0.0, GRAVITY_M_S2])
quat = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.2)


def acc_of(q_world_from_sensor, rng=None, noise=0.0):
    a = qrotate(qconj(q_world_from_sensor), UP)
    return a if rng is None else a + rng.normal(0, noise, np.shape(a))


def err_deg(q1, q2):
    return float(np.degrees(angle_between(q1, q2)))


def q_wr(heading):
    return qmult(heading_quat(heading), Q_WORLD_FROM_REF)


@settings(max_examples=60, deadline=None)
@given(quat, quat, st.floats(-np.pi, np.pi), st.floats(0, np.pi / 2), st.integers(0, 2**31))
def test_two_static_poses_recover_random_mountings(mu, mf, heading, palm, seed):
    rng = np.random.default_rng(seed)
    m_u, m_f = normalize(mu), normalize(mf)  # any mounting: twist, either way round, tilted
    hang_h = q_wr(heading)
    hang_f = qmult(hang_h, quat_humerus_from_forearm(0.0, palm))  # palm forward .. facing the thigh
    t_h = qmult(q_wr(heading), quat_ref_from_humerus(0.0, np.pi / 2, 0.0))
    t_f = qmult(t_h, quat_humerus_from_forearm(0.0, np.pi / 2))  # palm down
    n = 50
    hanging = (
        acc_of(np.tile(qmult(hang_h, m_u), (n, 1)), rng, 0.04),
        acc_of(np.tile(qmult(hang_f, m_f), (n, 1)), rng, 0.04),
    )
    tpose = (
        acc_of(np.tile(qmult(t_h, m_u), (n, 1)), rng, 0.04),
        acc_of(np.tile(qmult(t_f, m_f), (n, 1)), rng, 0.04),
    )
    cal = calibrate_two_poses(hanging, tpose, np.tile(qmult(t_h, m_u), (n, 1)))
    assert err_deg(cal.q_humerus_from_upper_sensor, m_u) < 1.0
    assert err_deg(cal.q_forearm_from_forearm_sensor, m_f) < 1.0
    assert abs(np.remainder(cal.heading_ref_rad - heading + np.pi, 2 * np.pi) - np.pi) < D(1)


def test_static_single_pose_fixes_one_axis():
    m = quat_mounting(0.7)
    flipped = qmult(np.array([0.0, 0.0, 0.0, 1.0]), m)  # x pointing proximally
    base = Calibration()
    cal = calibrate_static(
        "hanging", acc_of(qmult(Q_WORLD_FROM_REF, flipped)), acc_of(qmult(Q_WORLD_FROM_REF, m)), base=base
    )
    y_u = qrotate(qconj(cal.q_humerus_from_upper_sensor), [0, 1, 0])
    np.testing.assert_allclose(y_u, qrotate(qconj(flipped), [0, 1, 0]), atol=1e-9)
    assert cal.method == "hanging"
    t_h = qmult(Q_WORLD_FROM_REF, quat_ref_from_humerus(0.0, np.pi / 2, 0.0))
    cal2 = calibrate_static("tpose", acc_of(qmult(t_h, m)), acc_of(qmult(t_h, m)), base=cal)
    z_u = qrotate(qconj(cal2.q_humerus_from_upper_sensor), [0, 0, 1])
    np.testing.assert_allclose(z_u, qrotate(qconj(m), [0, 0, 1]), atol=1e-9)
    with pytest.raises(ValueError, match="unknown static pose"):
        calibrate_static("sitting", UP, UP)
    with pytest.raises(ValueError, match="zero"):
        calibrate_static("hanging", np.zeros(3), UP)


def hinge_motion(m_u, m_f, heading=0.3, seconds=20.0, rate=100.0, seed=0, pronation=0.0):
    """Humerus moving about all axes, elbow flexing 5..125 deg, constant pronation, carrying 0."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, 1 / rate)
    f = rng.uniform(0.1, 0.4, 4)
    ph = rng.uniform(0, 2 * np.pi, 4)
    plane = D(40) + D(50) * np.sin(2 * np.pi * f[0] * t + ph[0])
    elev = D(45) + D(35) * np.sin(2 * np.pi * f[1] * t + ph[1])
    rot = D(30) * np.sin(2 * np.pi * f[2] * t + ph[2])
    flex = D(65) - D(60) * np.cos(2 * np.pi * 0.5 * t)
    q_wh = qmult(q_wr(heading), quat_ref_from_humerus(plane, elev, rot))
    q_wf = qmult(q_wh, quat_humerus_from_forearm(flex, np.full_like(t, pronation)))
    q_wu, q_wfs = qmult(q_wh, m_u), qmult(q_wf, m_f)

    def gyro(q):
        d = qmult(qconj(q[:-1]), q[1:])
        ang = 2 * np.arctan2(np.linalg.norm(d[:, 1:], axis=1), d[:, 0])
        axis = d[:, 1:] / np.maximum(np.linalg.norm(d[:, 1:], axis=1, keepdims=True), 1e-15)
        w = axis * (ang * rate)[:, None]
        return np.vstack([w, w[-1:]])

    return t, q_wu, q_wfs, gyro(q_wu), gyro(q_wfs)


twist = st.floats(-np.pi, np.pi)


@settings(max_examples=15, deadline=None)
@given(twist, twist, st.booleans(), st.integers(0, 1000))
@example(1.0, 0.0, False, 235)  # gyro-only fit once stuck in a local minimum near the prior twist
def test_functional_flexion_with_orientations_recovers_mounting(tw_u, tw_f, flip, seed):
    rz = np.array([0.0, 0.0, 0.0, 1.0])
    m_u = qmult(rz, quat_mounting(tw_u)) if flip else quat_mounting(tw_u)
    m_f = quat_mounting(tw_f)
    _t, q_wu, q_wf, g_u, g_f = hinge_motion(m_u, m_f, seed=seed)
    base = calibrate_static(
        "hanging", acc_of(qmult(Q_WORLD_FROM_REF, m_u)), acc_of(qmult(Q_WORLD_FROM_REF, m_f))
    )
    mv = {
        "gyr_upper": g_u,
        "gyr_forearm": g_f,
        "acc_upper": acc_of(q_wu),
        "acc_forearm": acc_of(q_wf),
        "q_world_from_upper": q_wu,
        "q_world_from_forearm": q_wf,
    }
    cal = calibrate_functional(flexion=mv, base=base)
    assert err_deg(cal.q_humerus_from_upper_sensor, m_u) < 1.0
    assert err_deg(cal.q_forearm_from_forearm_sensor, m_f) < 1.0
    # gyroscopes only (no orientations): the Seel hinge fit, same answer
    mv2 = {k: v for k, v in mv.items() if not k.startswith("q_")}
    cal2 = calibrate_functional(flexion=mv2, base=base)
    assert err_deg(cal2.q_humerus_from_upper_sensor, m_u) < 1.0
    assert err_deg(cal2.q_forearm_from_forearm_sensor, m_f) < 1.0


@pytest.mark.parametrize("tw_u,tw_f", [(1.0, 0.0), (-1.6, 2.4)])
def test_gyro_hinge_fit_is_global_not_stuck_at_the_prior(tw_u, tw_f):
    """The Seel cost is non-convex: from the default-twist prior, a local search alone stopped ~55 deg
    off for a 1 rad band twist. The fit must find the true axes (up to sign) from a wrong prior."""
    m_u, m_f = quat_mounting(tw_u), quat_mounting(tw_f)
    _, _, _, g_u, g_f = hinge_motion(m_u, m_f, seed=235)
    j_u, j_f, rms = hinge_axes_from_gyro(g_u, g_f, [0.0, 0.0, 1.0], [0.0, 0.0, 1.0])
    for j, m in ((j_u, m_u), (j_f, m_f)):
        true = qrotate(qconj(m), [0.0, 0.0, 1.0])
        assert np.degrees(np.arccos(min(1.0, abs(float(j @ true))))) < 0.5
    assert rms < 1e-3


def test_functional_flexion_done_thumb_up():
    m_u, m_f = quat_mounting(0.4), quat_mounting(-1.0)
    _, q_wu, q_wf, g_u, g_f = hinge_motion(m_u, m_f, pronation=D(90))
    mv = {"gyr_upper": g_u, "gyr_forearm": g_f, "acc_upper": acc_of(q_wu), "acc_forearm": acc_of(q_wf)}
    cal = calibrate_functional(flexion=mv, flexion_pronation_rad=D(90))
    assert err_deg(cal.q_forearm_from_forearm_sensor, m_f) < 1.0
    assert err_deg(cal.q_humerus_from_upper_sensor, m_u) < 1.0


def test_functional_pronation_gives_forearm_long_axis():
    m_f = qmult(quat_from_rotvec([0.2, 0.0, -0.1]), quat_mounting(2.0))  # band tilted on the forearm
    t = np.arange(0, 5, 0.01)
    pron = D(45) * np.sin(2 * np.pi * 0.5 * t)
    w_seg = np.stack([np.zeros_like(t), np.gradient(pron, t), np.zeros_like(t)], axis=1)  # about forearm Y
    g_f = qrotate(qconj(m_f), w_seg)
    cal = calibrate_functional(pronation={"gyr_upper": np.zeros_like(g_f), "gyr_forearm": g_f})
    y_est = qrotate(qconj(cal.q_forearm_from_forearm_sensor), [0, 1, 0])
    np.testing.assert_allclose(y_est, qrotate(qconj(m_f), [0, 1, 0]), atol=1e-9)
    with pytest.raises(ValueError, match="gyr_forearm"):
        calibrate_functional(pronation={"gyr_upper": g_f})


def _recording(t, q_wu, q_wf, g_u, g_f):
    return Recording(t, {"upper": SensorData(acc_of(q_wu), g_u), "forearm": SensorData(acc_of(q_wf), g_f)})


@pytest.mark.parametrize("flip_u,flip_f", [(False, False), (True, False), (False, True)])
def test_auto_calibration_detects_band_direction_and_twist(flip_u, flip_f):
    rz = np.array([0.0, 0.0, 0.0, 1.0])
    m_u = quat_mounting(1.3)
    m_f = quat_mounting(0.0)
    if flip_u:
        m_u = qmult(rz, m_u)
    if flip_f:
        m_f = qmult(rz, m_f)
    _t, q_wu, q_wf, g_u, g_f = hinge_motion(m_u, m_f, heading=0.0)
    # 10 s hanging still first (arms spend most time below horizontal)
    n0 = 1000
    hang_u, hang_f = qmult(Q_WORLD_FROM_REF, m_u), qmult(Q_WORLD_FROM_REF, m_f)
    qu = np.vstack([np.tile(hang_u, (n0, 1)), q_wu])
    qf = np.vstack([np.tile(hang_f, (n0, 1)), q_wf])
    gu = np.vstack([np.zeros((n0, 3)), g_u])
    gf = np.vstack([np.zeros((n0, 3)), g_f])
    tt = np.arange(len(qu)) / 100.0
    cal = auto_calibration(_recording(tt, qu, qf, gu, gf), qu, qf)
    assert cal.quality["x_proximal_upper"] is flip_u
    assert cal.quality["x_proximal_forearm"] is flip_f
    assert cal.quality["flexion_excited"]
    assert err_deg(cal.q_humerus_from_upper_sensor, m_u) < 1.0
    assert err_deg(cal.q_forearm_from_forearm_sensor, m_f) < 1.0  # default twist 0 is the truth here
    assert abs(cal.heading_ref_rad) < D(1)
    assert cal.method == "auto"


def test_auto_calibration_still_recording_keeps_default():
    q = np.tile(Q_WORLD_FROM_REF, (200, 1))
    q_s = qmult(q, quat_mounting(0.0))
    cal = auto_calibration(_recording(np.arange(200) / 50, q_s, q_s, np.zeros((200, 3)), np.zeros((200, 3))))
    assert not cal.quality["flexion_excited"]
    assert err_deg(cal.q_humerus_from_upper_sensor, quat_mounting(0.0)) < 1e-6
    assert "default" in cal.quality["message"]


def test_auto_calibration_left_arm_mirror():
    m_u, m_f = quat_mounting(-0.8), quat_mounting(0.0)
    t, q_wu, q_wf, g_u, g_f = hinge_motion(m_u, m_f, heading=0.0)
    # the same motion seen on a left arm: mirror orientations and sensor signals
    lu, lf = mirror_quat(q_wu), mirror_quat(q_wf)
    rec = Recording(
        t,
        {
            "upper": SensorData(mirror_vectors(acc_of(q_wu)), mirror_vectors(g_u, axial=True)),
            "forearm": SensorData(mirror_vectors(acc_of(q_wf)), mirror_vectors(g_f, axial=True)),
        },
    )
    np.testing.assert_allclose(rec.sensors["upper"].acc_m_s2, acc_of(lu), atol=1e-9)  # mirror is consistent
    cal = auto_calibration(rec, lu, lf, side="left")
    assert err_deg(cal.q_humerus_from_upper_sensor, m_u) < 1.0


def test_auto_calibration_on_simulator():
    sim = pytest.importorskip("armtrack.sources.simulator")
    cfg = sim.SimConfig.ideal().with_geometry(upper_twist_rad=0.0, forearm_twist_rad=0.0)
    rec, tr = sim.simulate("reach_forward", 20.0, 2, cfg)
    cal = auto_calibration(rec, tr.q_world_from_upper_sensor, tr.q_world_from_forearm_sensor)
    assert not cal.quality["x_proximal_upper"] and not cal.quality["x_proximal_forearm"]
    # whatever the fit decided, it must not invent a large twist for a band sitting at the default
    assert abs(cal.quality["twist_upper_deg"]) < 20.0


def test_json_round_trip(tmp_path):
    cal = Calibration(
        quat_mounting(0.3),
        quat_mounting(-1.2),
        0.7,
        0.31,
        0.26,
        "left",
        "hanging+tpose",
        {"a": 1.5, "ok": True, "v": np.array([1.0, 2.0])},
    )
    p = tmp_path / "cal.json"
    save_calibration(cal, p)
    d = json.loads(p.read_text())
    assert d["version"] == 1 and d["side"] == "left"
    back = load_calibration(p)
    assert err_deg(back.q_humerus_from_upper_sensor, cal.q_humerus_from_upper_sensor) < 1e-6
    assert err_deg(back.q_forearm_from_forearm_sensor, cal.q_forearm_from_forearm_sensor) < 1e-6
    assert back.heading_ref_rad == pytest.approx(0.7, abs=1e-8)
    assert (back.upper_arm_length_m, back.forearm_length_m, back.side, back.method) == (
        0.31,
        0.26,
        "left",
        "hanging+tpose",
    )
    assert back.quality == {"a": 1.5, "ok": True, "v": [1.0, 2.0]}


@pytest.mark.parametrize(
    "mutate,match",
    [
        (lambda d: d.pop("forearm_length_m"), "missing key 'forearm_length_m'"),
        (lambda d: d.update(version=2), "'version' must be 1"),
        (
            lambda d: d.update(q_humerus_from_upper_sensor_wxyz=[1, 0, 0]),
            "'q_humerus_from_upper_sensor_wxyz'",
        ),
        (lambda d: d.update(side="middle"), "'side'"),
        (lambda d: d.update(heading_ref_deg="north"), "'heading_ref_deg' must be a number"),
        (lambda d: d.update(upper_arm_length_m=30.0), "upper_arm_length_m"),
    ],
)
def test_bad_files_name_file_and_key(tmp_path, mutate, match):
    p = tmp_path / "bad.json"
    save_calibration(Calibration(), p)
    d = json.loads(p.read_text())
    mutate(d)
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=match) as exc:
        load_calibration(p)
    assert str(p) in str(exc.value)


def test_unreadable_files(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("{ not json")
    with pytest.raises(ValueError, match=r"x.json: not valid JSON \(line 1"):
        load_calibration(p)
    with pytest.raises(ValueError, match="cannot read"):
        load_calibration(tmp_path / "missing.json")
    p.write_text("[1, 2]")
    with pytest.raises(ValueError, match="JSON object"):
        load_calibration(p)


@pytest.mark.parametrize("seed", [3, 4])
def test_auto_calibration_2dof_axes_give_isb_elbow_flexion_for_any_twist(seed):
    """Simulator, random band twists: the 2-DoF axes fix the upper band's twist and the forearm's long
    axis, so the ISB elbow flexion (after the 2-DoF heading correction) matches the truth."""
    from armtrack.estimation.vqf_estimator import offline_orientation
    from armtrack.kinematics.angles import joint_angles
    from armtrack.kinematics.elbow2dof import correct_heading_elbow_offline
    from armtrack.sources.simulator import SimConfig, simulate

    rng = np.random.default_rng(seed)
    tu, tf = rng.uniform(-np.pi, np.pi, 2)
    rec, tr = simulate(
        "random", 60, seed=seed, config=SimConfig().with_geometry(upper_twist_rad=tu, forearm_twist_rad=tf)
    )
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    qu = offline_orientation(su.acc_m_s2, su.gyr_rad_s, 0.02, rec.t)
    qf = offline_orientation(sf.acc_m_s2, sf.gyr_rad_s, 0.02, rec.t)
    qfc = correct_heading_elbow_offline(rec.t, qu, qf, su.gyr_rad_s, sf.gyr_rad_s).q_world_from_forearm
    cal = auto_calibration(rec, qu, qfc)  # heading-consistent orientations, as the pipeline passes
    assert cal.quality["flexion_excited"], cal.quality["message"]
    twist_err = np.rad2deg(np.angle(np.exp(1j * (np.deg2rad(cal.quality["twist_upper_deg"]) - tu))))
    assert abs(twist_err) < 5.0
    flex = joint_angles(qu, qfc, cal).elbow_flexion
    assert np.mean(np.abs(np.rad2deg(flex - tr.elbow_flexion_rad))) < 3.0


def _sim_offline(motion, seed, tu, tf=0.0, seconds=60.0):
    from armtrack.estimation.vqf_estimator import offline_orientation
    from armtrack.kinematics.elbow2dof import correct_heading_elbow_offline
    from armtrack.sources.simulator import SimConfig, simulate

    cfg = SimConfig().with_geometry(upper_twist_rad=tu, forearm_twist_rad=tf)
    rec, tr = simulate(motion, seconds, seed=seed, config=cfg)
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    qu = offline_orientation(su.acc_m_s2, su.gyr_rad_s, rec.dt_s, rec.t)
    qf = offline_orientation(sf.acc_m_s2, sf.gyr_rad_s, rec.dt_s, rec.t)
    qfc = correct_heading_elbow_offline(rec.t, qu, qf, su.gyr_rad_s, sf.gyr_rad_s).q_world_from_forearm
    return rec, tr, qu, qfc


def _mae_deg(a, b):
    return float(np.mean(np.abs(np.rad2deg(np.angle(np.exp(1j * (a - b)))))))


#: Known weak cases (measured, see docs/conventions.md): arm_raise barely flexes the elbow (5-25 deg).
#: (elbow_flexion seed 3, the upper arm hanging still, was one until round 15: its twist trades off
#: against the heading, and the heading prior about the least-flexion heading now takes the right one.)
WEAK_CASES = {("arm_raise", 2), ("arm_raise", 3)}
WEAK = pytest.mark.xfail(strict=True, reason="flexion axis weakly identified by this motion (known limit)")


@pytest.mark.parametrize("motion", ["drinking", "random", "reach_forward", "arm_raise", "elbow_flexion"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_auto_calibration_isb_elbow_angles_any_upper_twist(motion, seed, request):
    if (motion, seed) in WEAK_CASES:
        request.applymarker(WEAK)
    """Offline, random upper band twist (the forearm's twist only shifts the pronation zero, kept as
    the prior): ISB flexion MAE < 3 deg and pronation MAE < 5 deg; flexion sign right (drinking)."""
    from armtrack.kinematics.angles import joint_angles

    tu = float(np.random.default_rng(1000 + seed).uniform(-np.pi, np.pi))
    rec, tr, qu, qfc = _sim_offline(motion, seed, tu)
    cal = auto_calibration(rec, qu, qfc)
    ja = joint_angles(qu, qfc, cal)
    assert _mae_deg(ja.elbow_flexion, tr.elbow_flexion_rad) < 3.0, cal.quality
    assert _mae_deg(ja.elbow_pronation, tr.elbow_pronation_rad) < 5.0, cal.quality
    assert np.median(np.rad2deg(ja.elbow_carrying)) == pytest.approx(10.0, abs=3.0)  # sim: 10 deg valgus


def test_auto_calibration_unexcited_falls_back_to_default():
    rec, _tr, qu, qfc = _sim_offline("rest", 3, 0.0, seconds=20.0)
    cal = auto_calibration(rec, qu, qfc)
    assert not cal.quality["flexion_excited"]
    assert "default mounting" in cal.quality["message"]
    assert err_deg(cal.q_humerus_from_upper_sensor, quat_mounting(0.0)) < 1e-6
    assert err_deg(cal.q_forearm_from_forearm_sensor, quat_mounting(0.0)) < 1e-6


def _twist_err_deg(cal, tu):
    return abs(np.rad2deg(np.angle(np.exp(1j * (np.deg2rad(cal.quality["twist_upper_deg"]) - tu)))))


@pytest.mark.parametrize("side", ["right", "left"])
def test_auto_calibration_prefers_identified_corrector_axes(side):
    """Identified corrector axes set the upper band's twist (a deliberately rotated axis moves it by
    that angle, either sign, on either arm); unidentified ones are ignored in favour of the fit."""
    from dataclasses import replace

    from armtrack.estimation.vqf_estimator import offline_orientation
    from armtrack.kinematics.elbow2dof import correct_heading_elbow_offline
    from armtrack.sources.simulator import SimConfig, simulate

    tu = 0.7
    rec, _tr = simulate("random", 30, seed=1, config=SimConfig().with_geometry(upper_twist_rad=tu))
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    qu = offline_orientation(su.acc_m_s2, su.gyr_rad_s, rec.dt_s, rec.t)
    qf = offline_orientation(sf.acc_m_s2, sf.gyr_rad_s, rec.dt_s, rec.t)
    res = correct_heading_elbow_offline(rec.t, qu, qf, su.gyr_rad_s, sf.gyr_rad_s)
    qfc = res.q_world_from_forearm
    assert res.axes.excited, res.axes.message
    if side == "left":  # the same motion on a left arm: mirrored signals, axes and orientations
        rec = Recording(
            rec.t,
            {
                n: SensorData(mirror_vectors(s.acc_m_s2), mirror_vectors(s.gyr_rad_s, axial=True))
                for n, s in rec.sensors.items()
            },
        )
        qu, qfc = mirror_quat(qu), mirror_quat(qfc)
        res.axes = replace(
            res.axes,
            flexion_upper=mirror_vectors(res.axes.flexion_upper),
            pronation_forearm=-mirror_vectors(res.axes.pronation_forearm),  # signs are free
        )
    good = auto_calibration(rec, qu, qfc, side=side, axes=res.axes)
    assert good.quality["flexion_excited"], good.quality["message"]
    assert good.quality["axes_source"].startswith("heading corrector")
    assert _twist_err_deg(good, tu) < 2.0
    # rotate the corrector's flexion axis about the upper band's x by 8 deg: the twist follows it
    rot = quat_from_rotvec(np.array([D(8), 0.0, 0.0]))
    off = replace(res.axes, flexion_upper=-qrotate(rot, res.axes.flexion_upper))
    moved = auto_calibration(rec, qu, qfc, side=side, axes=off)
    shift = np.angle(
        np.exp(1j * np.deg2rad(moved.quality["twist_upper_deg"] - good.quality["twist_upper_deg"]))
    )
    assert abs(abs(np.rad2deg(shift)) - 8.0) < 0.5
    # the same wrong axes flagged as not identified: the relative-motion fit decides
    ignored = auto_calibration(rec, qu, qfc, side=side, axes=replace(off, excited=False, message="weak"))
    assert ignored.quality["axes_source"].startswith("relative-motion fit")
    assert "weak" in ignored.quality["axes_source"]
    assert _twist_err_deg(ignored, tu) < 2.0


def test_auto_calibration_rejects_malformed_axes():
    from armtrack.kinematics.elbow2dof import Elbow2DofAxes

    rec, _tr, qu, qfc = _sim_offline("drinking", 2, 0.3, seconds=20.0)
    bad = Elbow2DofAxes(np.zeros(2), np.array([1.0, 0, 0]), 0.98, 0.9, True, "ok")
    with pytest.raises(ValueError, match="3-vectors"):
        auto_calibration(rec, qu, qfc, axes=bad)


def test_process_recording_passes_the_corrector_axes_to_the_calibration():
    from armtrack.pipeline.process import process_recording
    from armtrack.sources.simulator import SimConfig, simulate

    tu = -1.9
    rec, tr = simulate("random", 30, seed=5, config=SimConfig().with_geometry(upper_twist_rad=tu))
    out = process_recording(rec)
    q = out.calibration.quality
    assert q["flexion_excited"], q["message"]
    assert q["axes_source"].startswith("heading corrector"), q["axes_source"]
    assert _twist_err_deg(out.calibration, tu) < 3.0
    flex = np.deg2rad(out.columns["elbow_flexion_deg"])
    assert _mae_deg(flex, tr.elbow_flexion_rad) < 3.0


@pytest.mark.parametrize("side", ["right", "left"])
def test_auto_calibration_with_the_callers_rate_norms_is_the_same(side):
    from armtrack.core.arrays import row_norm

    sim = pytest.importorskip("armtrack.sources.simulator")
    rec, tr = sim.simulate("random", 60.0, 3)
    qu, qf = tr.q_world_from_upper_sensor, tr.q_world_from_forearm_sensor
    ref = auto_calibration(rec, qu, qf, side=side)
    norms = (row_norm(rec.sensors["upper"].gyr_rad_s), row_norm(rec.sensors["forearm"].gyr_rad_s))
    got = auto_calibration(rec, qu, qf, side=side, gyr_norms=norms)
    assert np.array_equal(got.q_humerus_from_upper_sensor, ref.q_humerus_from_upper_sensor)
    assert np.array_equal(got.q_forearm_from_forearm_sensor, ref.q_forearm_from_forearm_sensor)
    assert got.heading_ref_rad == ref.heading_ref_rad and repr(got.quality) == repr(ref.quality)
