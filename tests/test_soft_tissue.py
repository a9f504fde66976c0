"""Soft-tissue wobble in the simulator, and the default pipeline's robustness to it.

The wobble (``SensorModel.soft_tissue_deg``, :mod:`armtrack.sources.simulator.soft_tissue`) turns
each band on its segment; the truth keeps the segments, the bands' orientation and ideal signals
wobble. Pipeline thresholds: the rigid figures' margin plus the wobble itself (an orientation error
of about its RMS amplitude cannot be removed by any per-sensor filter).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.quat import angle_between, inclination_heading_error, qmult, qrotate, quat_from_rotvec
from armtrack.sources.simulator import SimConfig, simulate
from armtrack.sources.simulator.motions import get_motion
from armtrack.sources.simulator.sensor_model import MyoSensorState, SensorModel
from armtrack.sources.simulator.simulate import seed_streams, simulate_trajectory
from armtrack.sources.simulator.soft_tissue import SoftTissueState, spring_filter, spring_gain
from band_checks import assert_gyro_integrates_to_the_band

RATE = 50.0


def _rms_deg(theta: np.ndarray) -> float:
    return float(np.rad2deg(np.sqrt(np.mean(np.sum(theta**2, axis=1)))))


def _mean_mounted(truth) -> dict[str, np.ndarray]:
    return {
        "upper": qmult(truth.q_world_from_humerus, truth.q_humerus_from_upper_sensor),
        "forearm": qmult(truth.q_world_from_forearm, truth.q_forearm_from_forearm_sensor),
    }


def test_default_is_rigid_and_unchanged():
    _, tr0 = simulate("random", 10.0, 3)
    assert SensorModel().soft_tissue_deg == 0.0
    assert MyoSensorState(SensorModel(), RATE, np.random.default_rng(0)).soft_tissue is None
    for name in ("upper", "forearm"):
        assert np.all(tr0.wobble_rad[name] == 0.0)
    q = _mean_mounted(tr0)
    assert np.array_equal(q["upper"], tr0.q_world_from_upper_sensor)
    assert np.array_equal(q["forearm"], tr0.q_world_from_forearm_sensor)


def test_wobble_changes_sensors_but_not_segments_or_joint_angles():
    rec0, tr0 = simulate("random", 20.0, 2, SimConfig.ideal())
    rec1, tr1 = simulate("random", 20.0, 2, SimConfig.ideal().with_sensors(soft_tissue_deg=3.0))
    for name in ("q_world_from_humerus", "q_world_from_forearm", "elbow_flexion_rad", "elbow_angle_rad"):
        np.testing.assert_array_equal(getattr(tr0, name), getattr(tr1, name))
    q_mean = _mean_mounted(tr1)
    for name, q in (("upper", tr1.q_world_from_upper_sensor), ("forearm", tr1.q_world_from_forearm_sensor)):
        # the band's orientation is the mean mounting times exp(wobble)
        expected = qmult(q_mean[name], quat_from_rotvec(tr1.wobble_rad[name]))
        assert np.max(angle_between(q, expected)) < 1e-9
        dev = np.rad2deg(angle_between(q, q_mean[name]))
        assert 0.5 < np.sqrt(np.mean(dev**2)) < 10.0
        assert not np.allclose(rec0.sensors[name].gyr_rad_s, rec1.sensors[name].gyr_rad_s)


@pytest.mark.parametrize("motion", ["random", "reach_forward"])
def test_gyro_integrates_to_the_wobbling_orientation(motion):
    """Strapdown integration of the ideal gyroscope reproduces the wobbling band (consistency)."""
    _, tr = simulate(motion, 30.0, 1, SimConfig.ideal().with_sensors(soft_tissue_deg=5.0))
    assert_gyro_integrates_to_the_band(tr)


def test_accelerometer_is_the_mounting_force_in_the_wobbling_frame():
    _, tr0 = simulate("random", 20.0, 4, SimConfig.ideal())
    _, tr1 = simulate("random", 20.0, 4, SimConfig.ideal().with_sensors(soft_tissue_deg=3.0))
    for name, q0, q1 in (
        ("upper", tr0.q_world_from_upper_sensor, tr1.q_world_from_upper_sensor),
        ("forearm", tr0.q_world_from_forearm_sensor, tr1.q_world_from_forearm_sensor),
    ):
        f0 = qrotate(q0, tr0.acc_ideal_m_s2[name])
        f1 = qrotate(q1, tr1.acc_ideal_m_s2[name])
        np.testing.assert_allclose(f1, f0, atol=1e-9)  # same world specific force (same position)


def test_rms_wobble_matches_amplitude_at_brisk_motion_and_scales_linearly():
    w = {}
    for amp in (2.0, 4.0):
        _, tr = simulate("random", 60.0, 0, SimConfig.ideal().with_sensors(soft_tissue_deg=amp))
        w[amp] = np.array([_rms_deg(tr.wobble_rad[n]) for n in ("upper", "forearm")])
        assert np.all((w[amp] > 0.6 * amp) & (w[amp] < 1.6 * amp)), w[amp]
    np.testing.assert_allclose(w[4.0], 2.0 * w[2.0], rtol=1e-9)


def test_chunks_continue_the_spring():
    """Two chunks with the state carried equal one simulation (the live twin's path)."""
    cfg = SimConfig.ideal().with_sensors(soft_tissue_deg=3.0)
    traj = get_motion("random")(20.0, seed_streams(7)[0])

    def states():
        rng = np.random.default_rng(0)
        return (MyoSensorState(cfg.upper_sensor, RATE, rng), MyoSensorState(cfg.forearm_sensor, RATE, rng))

    whole, _ = simulate_trajectory(traj, 20.0, cfg, *states())
    u, f = states()
    a, _ = simulate_trajectory(traj, 7.0, cfg, u, f)
    b, _ = simulate_trajectory(traj, 13.0, cfg, u, f, t_start_s=7.0)
    for name in ("upper", "forearm"):
        joined = np.vstack([a.wobble_rad[name], b.wobble_rad[name]])
        np.testing.assert_allclose(joined, whole.wobble_rad[name], atol=1e-12)
        gyr = np.vstack([a.gyr_ideal_rad_s[name], b.gyr_ideal_rad_s[name]])
        np.testing.assert_allclose(gyr, whole.gyr_ideal_rad_s[name], atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(
    f0=st.floats(3.0, 12.0),
    zeta=st.floats(0.2, 0.8),
    amp_deg=st.floats(0.5, 10.0),
    alpha=st.floats(-50.0, 50.0),
)
def test_spring_static_response_and_split_filtering(f0, zeta, amp_deg, alpha):
    """A constant angular acceleration settles at -k alpha / w0^2; split filtering equals one pass."""
    gain = spring_gain(np.deg2rad(amp_deg), f0, zeta)
    b, a = spring_filter(f0, zeta, gain, RATE)
    w0 = 2 * np.pi * f0
    np.testing.assert_allclose(b.sum() / a.sum(), -gain / w0**2, rtol=1e-9)
    x = np.zeros((400, 3))
    x[10:] = alpha * np.array([1.0, -0.5, 0.25])
    one = SoftTissueState(amp_deg, f0, zeta, RATE).wobble(x)
    s = SoftTissueState(amp_deg, f0, zeta, RATE)
    two = np.vstack([s.wobble(x[:123]), s.wobble(x[123:])])
    np.testing.assert_allclose(two, one, atol=1e-12)
    np.testing.assert_allclose(one[-1], -gain / w0**2 * x[-1], rtol=1e-6, atol=1e-12)


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="soft_tissue_deg"):
        SensorModel(soft_tissue_deg=-1.0)
    with pytest.raises(ValueError, match="soft_tissue_hz"):
        SensorModel(soft_tissue_hz=0.0)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        SoftTissueState(3.0, 7.0, 0.4, RATE).wobble(np.zeros(5))


@pytest.mark.parametrize("motion,seed", [("drinking", 0), ("random", 1), ("reach_forward", 0)])
def test_default_pipeline_is_robust_to_soft_tissue(motion, seed):
    """3 deg wobble: ISB elbow flexion within the rigid margin plus the wobble, offline and online.

    Measured (seeds 0/1, 60 s; see docs/elbow-2dof.md "Soft mounting"): flexion MAE offline
    0.3-1.3 deg, online 1.5-2.5 deg (rigid: 0.1-0.7 / 1.1-2.1); band inclination vs the mean-mounted
    orientation 0.15-2.3 deg for an RMS wobble of 0.2-3.7 deg.
    """
    from armtrack.pipeline.process import process_recording

    rec, tr = simulate(motion, 60.0, seed, SimConfig().with_sensors(soft_tissue_deg=3.0))
    wob = {n: _rms_deg(tr.wobble_rad[n]) for n in ("upper", "forearm")}
    wob_joint = float(np.hypot(wob["upper"], wob["forearm"]))
    q_mean = _mean_mounted(tr)
    for online, rigid_margin in ((False, 1.0), (True, 3.0)):
        cols = process_recording(rec, "default", online).columns
        flex_err = np.abs(cols["elbow_flexion_deg"] - np.rad2deg(tr.elbow_flexion_rad))
        assert np.mean(flex_err) < rigid_margin + wob_joint, (online, np.mean(flex_err), wob)
        for name in ("upper", "forearm"):
            q_est = np.stack([cols[f"{name}_quat_{c}"] for c in "wxyz"], axis=1)
            incl, _ = inclination_heading_error(q_est, q_mean[name])
            assert np.rad2deg(np.mean(incl)) < 0.5 + wob[name], (online, name, wob[name])
