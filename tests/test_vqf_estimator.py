"""The default per-sensor estimator: VQF 6D, streaming and batch with the same numbers."""

import numpy as np
import pytest

from armtrack.core.quat import inclination_heading_error, qrotate, quat_from_roll_pitch_yaw
from armtrack.estimation.vqf_estimator import OnboardEstimator, VqfEstimator, offline_orientation

G = 9.80665


def _random_data(n=400, seed=0):
    rng = np.random.default_rng(seed)
    acc = rng.normal([0, 0, G], 0.5, (n, 3))
    gyr = rng.normal(0, 0.3, (n, 3))
    t = np.cumsum(rng.uniform(0.018, 0.022, n))
    return acc, gyr, t


@pytest.mark.parametrize("gaps", [False, True])
def test_batch_equals_loop_also_split(gaps):
    acc, gyr, t = _random_data()
    if gaps:  # samples lost: gaps of 2-25 periods, one where the batch is split
        steps = np.full(len(t), 0.02)
        steps[[40, 150, 151, 300]] = [0.06, 0.04, 0.1, 0.5]
        t = np.cumsum(steps)
    loop = VqfEstimator(0.02)
    looped = np.array(
        [loop.update(acc[i], gyr[i], None, None if i == 0 else t[i] - t[i - 1]) for i in range(len(t))]
    )
    np.testing.assert_allclose(VqfEstimator(0.02).process(acc, gyr, None, t), looped, atol=1e-12)
    split = VqfEstimator(0.02)
    halves = np.vstack(
        [
            split.process(acc[:150], gyr[:150], None, t[:150]),
            split.process(acc[150:], gyr[150:], None, t[150:]),
        ]
    )
    np.testing.assert_allclose(halves, looped, atol=1e-12)
    assert split.rest_detected.shape == (len(t) - 150,)
    split.reset()
    np.testing.assert_allclose(split.process(acc, gyr, None, t), looped, atol=1e-12)


@pytest.mark.parametrize("roll,pitch", [(0.3, -0.4), (2.8, 0.2), (0.1, 1.45), (-1.0, -1.5)])
def test_static_inclination_any_pose_no_singularity(roll, pitch):
    q_true = quat_from_roll_pitch_yaw(roll, pitch, 0.7)
    g_sensor = qrotate(q_true * np.array([1, -1, -1, -1]), [0, 0, G])
    n = 500
    acc = np.tile(g_sensor, (n, 1))
    gyr = np.zeros((n, 3))
    for q in (VqfEstimator(0.02).process(acc, gyr)[-1], offline_orientation(acc, gyr, 0.02)[-1]):
        incl, _ = inclination_heading_error(q, q_true)
        assert np.degrees(incl) < 0.1


def test_gap_integrates_over_the_real_interval():
    """A dropped packet: the gyro sample after the gap rotates by rate * real interval."""
    n = 200
    acc = np.tile([0, 0, G], (n, 1))
    gyr = np.zeros((n, 3))
    gyr[100:, 2] = 1.0  # rotation about z (heading) at 1 rad/s from sample 100
    t_regular = np.arange(n) * 0.02
    t_gap = t_regular.copy()
    t_gap[150:] += 0.04  # two samples lost before sample 150
    from armtrack.core.quat import qconj, qmult, rotation_angle

    q_reg = VqfEstimator(0.02).process(acc, gyr, None, t_regular)
    q_gap = VqfEstimator(0.02).process(acc, gyr, None, t_gap)
    extra = rotation_angle(qmult(qconj(q_reg[-1]), q_gap[-1]))
    np.testing.assert_allclose(extra, 0.04, atol=2e-3)


def _ramp(n=300):
    """Still, then turning about the vertical at a rate that grows linearly (rad/s) from sample 50."""
    acc = np.tile([0.0, 0.0, G], (n, 1))
    gyr = np.zeros((n, 3))
    gyr[50:, 2] = np.linspace(0.0, 3.0, n - 50)
    return acc, gyr, np.arange(n) * 0.02


def test_a_gap_is_integrated_through_the_samples_interpolated_across_it():
    """Lost samples of a rate that changes linearly: filling the gap loses nothing (the old rule,
    the sample after the gap scaled by the periods, turned the gap at that sample's rate)."""
    from armtrack.core.quat import qconj, qmult, rotation_angle

    acc, gyr, t = _ramp()
    keep = np.ones(len(t), dtype=bool)
    keep[150:156] = False  # six samples (120 ms) lost in the ramp
    q_all = VqfEstimator(0.02).process(acc, gyr, None, t)
    q_off = offline_orientation(acc, gyr, 0.02, t)
    looped = VqfEstimator(0.02)
    tk = t[keep]
    q_loop = np.array(
        [
            looped.update(acc[keep][i], gyr[keep][i], None, None if i == 0 else tk[i] - tk[i - 1])
            for i in range(len(tk))
        ]
    )
    for q_gap, q_ref in (
        (VqfEstimator(0.02).process(acc[keep], gyr[keep], None, tk), q_all[keep]),
        (q_loop, q_all[keep]),
        (offline_orientation(acc[keep], gyr[keep], 0.02, tk), q_off[keep]),
    ):
        assert np.max(rotation_angle(qmult(qconj(q_ref), q_gap))) < 1e-6
    # the rotation the old rule would have made across the gap differs by ~ half the rate change x gap
    scaled = gyr[keep].copy()
    scaled[150, 2] *= 7
    q_scaled = VqfEstimator(0.02).process(acc[keep], scaled)
    assert rotation_angle(qmult(qconj(q_all[-1]), q_scaled[-1])) > 1e-3


def test_onboard_estimator_needs_quaternions():
    acc, gyr, _ = _random_data(10)
    with pytest.raises(ValueError, match="onboard quaternion"):
        OnboardEstimator(0.02).process(acc, gyr)
    q = np.tile([2.0, 0, 0, 0], (10, 1))
    np.testing.assert_allclose(OnboardEstimator(0.02).process(acc, gyr, q)[:, 0], 1.0)


def test_rest_detection_is_reported_per_sample_of_a_batch():
    rng = np.random.default_rng(2)
    n = 400  # 8 s at 50 Hz: 2 s moving, then still
    acc = np.tile([0.0, 0.0, G], (n, 1)) + rng.normal(0, 0.02, (n, 3))
    gyr = rng.normal(0, 0.002, (n, 3))
    gyr[:100] += [0.0, 0.0, 1.5]  # turning about the vertical at 1.5 rad/s
    est = VqfEstimator(0.02)
    est.process(acc, gyr)
    rest = est.rest_detected
    assert rest.shape == (n,) and rest.dtype == bool
    assert not rest[:100].any()  # moving
    first = int(np.argmax(rest))
    # once VQF's filtered rates have settled (time constant 0.5 s, from 1.5 rad/s) and 1.5 s have passed
    assert rest[first:].all() and 1.5 < 0.02 * (first - 100) < 4.0
