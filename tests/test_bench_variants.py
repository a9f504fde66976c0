"""The benchmark's held-out variants are the same physical motion re-measured (synthetic trials; no
../shared/data needed)."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

pytest.importorskip("pandas")
from bench.accuracy import data, metrics, variants  # noqa: E402

from armtrack.core.quat import qmult, qrotate  # noqa: E402


def _trial(metric: str, name: str = "synthetic pair", n: int = 50, seed: int = 0) -> data.PairTrial:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(2, n, 4))
    q /= np.linalg.norm(q, axis=2, keepdims=True)
    return data.PairTrial(
        name=name,
        t=np.arange(n) * 0.01,
        upper=data.Imu(rng.normal(size=(n, 3)), rng.normal(size=(n, 3))),
        forearm=data.Imu(rng.normal(size=(n, 3)), rng.normal(size=(n, 3))),
        q_true_upper=q[0],
        q_true_forearm=q[1],
        valid=np.ones(n, dtype=bool),
        metric=metric,
    )


def _frame_turn(before: data.Imu, after: data.Imu) -> np.ndarray:
    return np.linalg.lstsq(before.gyr, after.gyr, rcond=None)[0]


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), metric=st.sampled_from(["relative", "joint_angle"]))
def test_a_remounted_imu_measures_the_same_world_vectors(seed, metric):
    tr = _trial(metric)
    rm = variants.remounted(tr, seed)
    for side in ("upper", "forearm"):
        q0, q1 = getattr(tr, f"q_true_{side}"), getattr(rm, f"q_true_{side}")
        for kind in ("acc", "gyr"):
            v0, v1 = getattr(getattr(tr, side), kind), getattr(getattr(rm, side), kind)
            np.testing.assert_allclose(qrotate(q1, v1), qrotate(q0, v0), atol=1e-12)
            assert not np.allclose(v1, v0)  # the sensor frame did turn
    # the truth as an estimate still scores 0
    f = metrics.relative_error_deg if metric == "relative" else metrics.joint_angle_error_deg
    args = (rm.t, rm.q_true_upper, rm.q_true_forearm, rm.q_true_upper, rm.q_true_forearm, rm.valid, 0.0)
    assert f(*args) == pytest.approx(0.0, abs=1e-6)


def test_joint_angle_trials_are_remounted_alike_and_relative_ones_independently():
    """The rotation-angle metric is invariant only under one rotation conjugating the relative
    orientation: a joint-angle trial's two IMUs turn alike, so that an estimate carrying the same
    mounting offset on both sides (OpenAXES: its truth is not in the IMU frames), which scores 0
    there, still scores 0 remounted."""
    tr = _trial("joint_angle")
    mount = np.array([np.cos(0.2), np.sin(0.2), 0.0, 0.0])  # 23 deg about x, on both IMUs
    mounted = replace(
        tr, q_true_upper=qmult(tr.q_true_upper, mount), q_true_forearm=qmult(tr.q_true_forearm, mount)
    )
    rm, est = variants.remounted(tr, 3), variants.remounted(mounted, 3)
    for t, e in ((tr, mounted), (rm, est)):
        err = metrics.joint_angle_error_deg(
            t.t, e.q_true_upper, e.q_true_forearm, t.q_true_upper, t.q_true_forearm, t.valid, 0.0
        )
        assert err == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(
        _frame_turn(tr.upper, rm.upper), _frame_turn(tr.forearm, rm.forearm), atol=1e-9
    )
    rel = variants.remounted(_trial("relative"), 3)
    assert not np.allclose(_frame_turn(tr.upper, rel.upper), _frame_turn(tr.forearm, rel.forearm), atol=1e-3)


def test_the_remounting_is_drawn_from_the_recordings_name():
    a, b = variants.remounted(_trial("relative", "pair a")), variants.remounted(_trial("relative", "pair a"))
    c = variants.remounted(_trial("relative", "pair b"))
    np.testing.assert_array_equal(a.upper.gyr, b.upper.gyr)
    assert not np.allclose(a.upper.gyr, c.upper.gyr)
    assert a.name == "pair a remounted"


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_a_biased_gyroscope_adds_a_bounded_slowly_varying_offset_and_nothing_else(seed):
    tr = _trial("relative", n=400)
    b = variants.gyro_biased(tr, seed)
    assert b.name == "synthetic pair gyro bias"
    for truth in ("q_true_upper", "q_true_forearm"):
        np.testing.assert_array_equal(getattr(b, truth), getattr(tr, truth))
    offsets = []
    for side in ("upper", "forearm"):
        before, after = getattr(tr, side), getattr(b, side)
        np.testing.assert_array_equal(after.acc, before.acc)
        off = np.rad2deg(after.gyr - before.gyr)
        # constant within +-1 deg/s per axis, plus a random walk of 0.01 deg/s/sqrt(s) over 4 s
        assert np.abs(off[0]).max() <= variants.GYR_BIAS_INIT_DEG_S + 1e-9
        assert np.abs(off - off[0]).max() < 0.1
        assert np.abs(off[0]).max() > 0.0
        offsets.append(off[0])
    assert not np.allclose(offsets[0], offsets[1])  # each IMU its own bias


def test_the_gyro_bias_is_drawn_from_the_recordings_name():
    a, b = (
        variants.gyro_biased(_trial("relative", "pair a")),
        variants.gyro_biased(_trial("relative", "pair a")),
    )
    c = variants.gyro_biased(_trial("relative", "pair b"))
    np.testing.assert_array_equal(a.upper.gyr, b.upper.gyr)
    assert not np.allclose(a.upper.gyr - c.upper.gyr, 0.0)


@settings(max_examples=20, deadline=None)
@given(lag_ms=st.floats(1.0, 60.0), f_hz=st.floats(0.2, 2.0))
def test_a_desynchronised_forearm_reads_its_signal_lag_late(lag_ms, f_hz):
    n = 500
    t = np.arange(n) * 0.01
    sig = np.sin(2 * np.pi * f_hz * t)
    tr = replace(
        _trial("relative", n=n), forearm=data.Imu(np.stack([sig] * 3, 1), np.stack([sig, -sig, sig], 1))
    )
    d = variants.desynchronised(tr, lag_ms / 1e3)
    assert d.name == f"synthetic pair forearm {lag_ms:.0f} ms late"
    late = t >= lag_ms / 1e3
    expected = np.sin(2 * np.pi * f_hz * (t - lag_ms / 1e3))
    # linear interpolation of a sampled sine: within (w dt)^2 / 8 of the true value
    tol = (2 * np.pi * f_hz * 0.01) ** 2 / 8 + 1e-12
    np.testing.assert_allclose(d.forearm.acc[late, 0], expected[late], atol=tol)
    np.testing.assert_allclose(d.forearm.gyr[late, 1], -expected[late], atol=tol)
    np.testing.assert_allclose(d.forearm.acc[~late], sig[0])  # before the first sample: held
    for kept in ("upper", "q_true_upper", "q_true_forearm", "t"):
        np.testing.assert_array_equal(
            np.asarray(getattr(d, kept) if kept != "upper" else d.upper.gyr),
            np.asarray(getattr(tr, kept) if kept != "upper" else tr.upper.gyr),
        )


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_myo_noise_is_small_white_and_on_the_myos_int16_grid(seed):
    """Per axis: gyroscope 0.06 deg/s, accelerometer 4 mg rms (the simulator's Myo), each value a
    whole number of the Myo's least significant bits; the truth and the clock untouched."""
    tr = _trial("relative", n=4000, seed=seed % 1000)
    tr = replace(tr, upper=data.Imu(tr.upper.acc * 9.8, tr.upper.gyr))
    m = variants.myo_noise(tr, seed)
    gyr_lsb, acc_lsb = np.deg2rad(1 / 16), 9.80665 / 2048
    for side in ("upper", "forearm"):
        a, b = getattr(tr, side), getattr(m, side)
        np.testing.assert_allclose(b.gyr / gyr_lsb, np.round(b.gyr / gyr_lsb), atol=1e-6)
        np.testing.assert_allclose(b.acc / acc_lsb, np.round(b.acc / acc_lsb), atol=1e-6)
        dg, da = np.rad2deg(b.gyr - a.gyr), (b.acc - a.acc) / 9.80665
        assert 0.055 < dg.std() < 0.075 and abs(dg.mean()) < 0.01  # 0.06 and the rounding's 0.018
        assert 0.0037 < da.std() < 0.0044
        assert abs(np.corrcoef(dg[:-1, 0], dg[1:, 0])[0, 1]) < 0.1  # white
    for kept in ("t", "q_true_upper", "q_true_forearm", "valid"):
        np.testing.assert_array_equal(getattr(m, kept), getattr(tr, kept))


def test_as_a_myo_is_the_bias_and_the_noise_at_50_hz_seeded_by_name():
    tr = replace(_trial("relative", "pair at 50 Hz", n=1000), t=np.arange(1000) * 0.02)
    m = variants.as_a_myo(tr)
    assert m.name == "pair as a Myo (50 Hz, bias, noise)"
    again = variants.as_a_myo(tr)
    np.testing.assert_array_equal(m.upper.gyr, again.upper.gyr)
    offset = np.rad2deg(m.forearm.gyr - tr.forearm.gyr).mean(axis=0)
    assert np.all(np.abs(offset) < 1.2) and np.any(np.abs(offset) > 0.05)  # the bias is in
    with pytest.raises(ValueError, match="needs a 50 Hz trial"):
        variants.as_a_myo(_trial("relative"))


def test_the_variants_of_a_trial_by_kind_in_the_printed_order():
    tr = replace(_trial("relative", "pair", n=5100), meta={"dataset": "diodem"})  # 51 s
    names = [v.name for v in variants.variants([tr])]
    assert names == [
        "pair swapped",
        "pair reversed",
        "pair remounted",
        "pair gyro bias",
        "pair gyro scale error",
        "pair forearm 20 ms late",
        "pair with a 30 s rest",
        "pair mirrored",
        "pair with 3 % of samples lost",
        "pair from 15 s",
        "pair from 30 s",
    ]
    assert [v.name for v in variants.variants([tr], ("bias", "from"))] == [
        "pair gyro bias",
        "pair from 15 s",
        "pair from 30 s",
    ]
    oa = replace(tr, meta={"dataset": "openaxes"})
    assert "pair at 50 Hz" in [v.name for v in variants.variants([oa], ("50hz",))]
    assert [v.name for v in variants.variants([oa], ("myo",))] == ["pair as a Myo (50 Hz, bias, noise)"]
    assert variants.variants([tr], ("myo",)) == []  # DIODEM's are loaded at 50 Hz by main()
    with pytest.raises(ValueError, match="unknown variant kinds"):
        variants.variants([tr], ("sideways",))


def test_a_rest_inserts_still_samples_and_keeps_every_recorded_one():
    tr = _trial("relative", "pair", n=3000)  # 30 s at 100 Hz
    rate = np.linalg.norm(tr.upper.gyr, axis=1) + np.linalg.norm(tr.forearm.gyr, axis=1)
    tr.upper.gyr[1600:1650] *= 0.01  # the least moving half second of the middle third
    tr.forearm.gyr[1600:1650] *= 0.01
    assert rate[1600:1650].mean() > 0.5
    v = variants.with_rest(tr, rest_s=10.0)
    m, k = 1000, 1625
    assert v.name == "pair with a 10 s rest" and len(v.t) == len(tr.t) + m
    assert np.allclose(np.diff(v.t), 0.01) and v.meta["rest_from_s"] == f"{tr.t[k]:.2f}"
    keep = np.r_[0:k, k + m : len(v.t)]  # every recorded sample, in order, unaltered
    for a, b in ((v.upper, tr.upper), (v.forearm, tr.forearm)):
        assert np.array_equal(a.acc[keep], b.acc) and np.array_equal(a.gyr[keep], b.gyr)
    assert np.array_equal(v.q_true_upper[keep], tr.q_true_upper)
    rest = slice(k, k + m)
    assert np.all(v.q_true_forearm[rest] == tr.q_true_forearm[k]) and v.valid[rest].all()
    q_u, _ = variants.anchors.offline_pair(tr)
    up = qrotate(q_u[k] * np.array([1.0, -1.0, -1.0, -1.0]), np.array([0.0, 0.0, 1.0]))
    acc = v.upper.acc[rest]
    g = np.median(np.linalg.norm(tr.upper.acc, axis=1))
    assert np.allclose(acc.mean(axis=0), up * g, atol=3e-3)  # gravity at VQF's inclination there
    assert 0.02 < acc.std(axis=0).mean() < 0.06  # the Myo's 4 mg white noise
    assert np.abs(v.upper.gyr[rest]).max() < np.deg2rad(0.5)  # still: 0.06 deg/s noise only
    again = variants.with_rest(tr, rest_s=10.0)
    other = variants.with_rest(replace(tr, name="other"), rest_s=10.0)
    assert np.array_equal(again.upper.acc, v.upper.acc) and not np.array_equal(other.upper.acc, v.upper.acc)


def test_lost_samples_drop_whole_rows_in_bursts_and_keep_the_rest_unaltered():
    tr = _trial("relative", "pair", n=60000)  # 10 min at 100 Hz
    v = variants.with_lost_samples(tr)
    kept = np.isin(tr.t, v.t)
    lost = 1 - kept.mean()
    assert 0.025 < lost < 0.035 and v.name == "pair with 3 % of samples lost"
    assert v.meta["lost_fraction"] == f"{lost:.4f}"
    assert kept[0] and kept[-1]
    starts = np.flatnonzero(np.diff(kept.astype(int)) == -1)
    assert 3.0 < (~kept).sum() / len(starts) < 5.0  # bursts of 40 ms on average at 100 Hz
    for a, b in ((v.upper, tr.upper), (v.forearm, tr.forearm)):
        assert np.array_equal(a.acc, b.acc[kept]) and np.array_equal(a.gyr, b.gyr[kept])
    assert np.array_equal(v.q_true_forearm, tr.q_true_forearm[kept]) and np.array_equal(v.t, tr.t[kept])
    assert np.array_equal(variants.with_lost_samples(tr).t, v.t)  # seeded by the name
    assert not np.array_equal(variants.with_lost_samples(replace(tr, name="other")).t, v.t)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_a_mirrored_trial_is_the_mirror_image_in_the_world_and_scores_alike(seed):
    tr = _trial("relative", seed=seed)
    mi = variants.mirrored(tr)
    m = np.array([1.0, -1.0, 1.0])
    for side in ("upper", "forearm"):
        q0, q1 = getattr(tr, f"q_true_{side}"), getattr(mi, f"q_true_{side}")
        imu0, imu1 = getattr(tr, side), getattr(mi, side)
        # world vectors are reflected (acceleration) or reflected and negated (angular rate: axial)
        np.testing.assert_allclose(qrotate(q1, imu1.acc), qrotate(q0, imu0.acc) * m, atol=1e-12)
        np.testing.assert_allclose(qrotate(q1, imu1.gyr), -qrotate(q0, imu0.gyr) * m, atol=1e-12)
    again = variants.mirrored(mi)  # an involution
    np.testing.assert_array_equal(again.forearm.gyr, tr.forearm.gyr)
    np.testing.assert_array_equal(again.q_true_upper, tr.q_true_upper)
    # an estimate mirrored with the truth scores what it scored: rotated truths as estimates
    rng = np.random.default_rng(seed)
    q_err = rng.normal(size=4)
    q_err /= np.linalg.norm(q_err)
    est_f = qmult(tr.q_true_forearm, q_err)
    flip = np.array([1.0, -1.0, 1.0, -1.0])
    for f in (metrics.relative_error_deg, metrics.joint_angle_error_deg):
        a = f(tr.t, tr.q_true_upper, est_f, tr.q_true_upper, tr.q_true_forearm, tr.valid, 0.0)
        b = f(mi.t, mi.q_true_upper, est_f * flip, mi.q_true_upper, mi.q_true_forearm, mi.valid, 0.0)
        assert b == pytest.approx(a, abs=1e-6)


def test_a_scaled_gyroscope_is_a_fixed_matrix_within_the_datasheets_tolerances():
    tr = _trial("relative", "pair", n=200)
    v = variants.gyro_scaled(tr)
    assert v.name == "pair gyro scale error"
    for before, after in ((tr.upper, v.upper), (tr.forearm, v.forearm)):
        m = _frame_turn(before, after).T  # gyr_after = gyr_before @ m.T
        e = m - np.eye(3)
        assert np.all(np.abs(np.diag(e)) <= variants.GYR_SCALE_ERROR)
        off = e[~np.eye(3, dtype=bool)]
        assert np.all(np.abs(off) <= variants.GYR_CROSS_AXIS) and np.any(off != 0)
        np.testing.assert_allclose(after.gyr, before.gyr @ m.T, atol=1e-12)
        assert np.array_equal(after.acc, before.acc)
    assert not np.allclose(_frame_turn(tr.upper, v.upper), _frame_turn(tr.forearm, v.forearm))  # per IMU
    assert np.array_equal(variants.gyro_scaled(tr).upper.gyr, v.upper.gyr)  # seeded by the name
