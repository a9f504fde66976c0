"""The lag between the two sensors' streams, from the joint centre's acceleration (simulated arms)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.quat import qconj, qmult, quat_from_rotvec, rotation_angle
from armtrack.core.recording import Recording, SensorData
from armtrack.kinematics import stream_lag
from armtrack.kinematics.stream_lag import (
    MIN_LAG_S,
    causal_lag_schedule,
    estimate_forearm_lag,
    shifted_quats,
    shifted_rows,
)
from armtrack.pipeline.process import process_recording
from armtrack.sources.simulator import SimConfig, simulate


@cache
def _sim(motion: str, seconds: float, seed: int) -> Recording:
    rec, _ = simulate(motion, seconds, seed=seed)
    return rec


def _delayed(x: np.ndarray, samples: float) -> np.ndarray:
    """``x`` (N, k) delayed by ``samples`` (an all-pass spectral shift: the sensor sampled that much
    earlier, its noise as white as before; a linear interpolation would smooth it)."""
    n = len(x)
    ramp = np.exp(-2j * np.pi * np.fft.rfftfreq(n) * samples)
    if n % 2 == 0:
        ramp[-1] = np.cos(np.pi * samples)
    return np.fft.irfft(np.fft.rfft(x, axis=0) * ramp[:, None], n=n, axis=0)


def late_forearm(rec: Recording, lag_s: float) -> Recording:
    """``rec`` with the forearm's stream ``lag_s`` late: its row ``k`` holds what it measured
    ``lag_s`` before the upper arm's row ``k`` (the simulator samples both at the same instants,
    one period apart; the onboard quaternion follows by slerp); the upper arm's as it was."""
    f = rec.sensors["forearm"]
    k = lag_s / rec.dt_s
    moved = SensorData(
        acc_m_s2=_delayed(f.acc_m_s2, k),
        gyr_rad_s=_delayed(f.gyr_rad_s, k),
        quat_wxyz=None if f.quat_wxyz is None else shifted_quats(rec.t, f.quat_wxyz, -lag_s),
    )
    return Recording(t=rec.t, sensors={**rec.sensors, "forearm": moved}, meta=dict(rec.meta))


def _lag(rec: Recording, **kw):
    u, f = rec.sensors["upper"], rec.sensors["forearm"]
    return estimate_forearm_lag(rec.t, u.acc_m_s2, u.gyr_rad_s, f.acc_m_s2, f.gyr_rad_s, **kw)


@pytest.mark.parametrize("lag_ms", [20.0, -15.0, 35.0])
@pytest.mark.parametrize("motion", ["random", "reach_forward"])
def test_a_late_stream_is_found_and_applied(motion, lag_ms):
    """A Myo pair at 50 Hz (noise, bias, quantisation, stamps jittered), one stream late: found
    within half the smallest lag applied, every part of the recording agreeing (measured on three
    motions x two seeds x three lags: within 1.7 ms but for one, 4.1 ms)."""
    rec = late_forearm(_sim(motion, 60.0, 1), lag_ms * 1e-3)
    r = _lag(rec)
    assert r.applied and r.determined
    assert r.lag_s == pytest.approx(lag_ms * 1e-3, abs=0.5 * MIN_LAG_S), r.message
    assert r.residual_m_s2 < 0.5 * r.residual_at_zero_m_s2
    assert ("late" if lag_ms > 0 else "early") in r.message


@pytest.mark.parametrize("motion", ["random", "reach_forward"])
def test_streams_in_step_are_left_as_stamped(motion):
    rec = _sim(motion, 60.0, 1)
    r = _lag(rec)
    assert not r.applied and r.lag_s == 0.0
    assert abs(r.estimate_s) < 2e-3 and r.determined
    assert "paired as stamped" in r.message


def test_the_gyroscopes_delay_is_searched_with_the_lag():
    """The simulator's gyroscope is the mean rate over the sample interval (half a period behind its
    accelerometer); a search of the lag alone at no delay is biased by it, the joint search is not."""
    rec = late_forearm(_sim("random", 60.0, 1), 0.02)
    joint = _lag(rec)
    assert joint.gyro_delay_s == pytest.approx(0.5 * rec.dt_s, abs=3e-3)
    alone = _lag(rec, gyro_delay_s=0.0)
    assert abs(alone.estimate_s - 0.02) > 2.0 * abs(joint.estimate_s - 0.02)


def test_no_motion_no_lag():
    r = _lag(_sim("rest", 20.0, 0))
    assert not r.applied and r.lag_s == 0.0 and not np.isfinite(r.estimate_s)
    assert "not determined" in r.message


def test_parts_that_disagree_leave_the_streams_as_stamped():
    """The lag changes half way (0 ms, then 40 ms: a reconnect): no single lag holds, none is applied."""
    rec = _sim("random", 60.0, 2)
    late = late_forearm(rec, 0.04)
    half = rec.t < rec.t[0] + 30.0
    f, g = rec.sensors["forearm"], late.sensors["forearm"]
    mixed = SensorData(
        acc_m_s2=np.where(half[:, None], f.acc_m_s2, g.acc_m_s2),
        gyr_rad_s=np.where(half[:, None], f.gyr_rad_s, g.gyr_rad_s),
    )
    r = _lag(Recording(t=rec.t, sensors={**rec.sensors, "forearm": mixed}))
    assert not r.applied and not r.determined
    assert "do not agree" in r.message


@pytest.mark.parametrize("rate_hz", [50.0, 100.0])
def test_a_small_lag_is_not_applied(rate_hz):
    """Under MIN_LAG_S (a soft mount's own shift of the estimate) nothing is applied: under half a
    sample the first check finds the streams within a sample of each other, else the search finds it
    and leaves it."""
    rec, _ = simulate("random", 60.0, seed=1, config=SimConfig().with_rate(rate_hz))
    r = _lag(late_forearm(rec, 0.6 * MIN_LAG_S))
    assert not r.applied and r.determined and r.lag_s == 0.0
    if 0.6 * MIN_LAG_S * rate_hz > 0.5:
        assert r.estimate_s == pytest.approx(0.6 * MIN_LAG_S, abs=2e-3), r.message
    else:
        assert "within a sample" in r.message


@settings(max_examples=25, deadline=None)
@given(k=st.integers(-5, 5), n=st.integers(20, 60), seed=st.integers(0, 2**16))
def test_shifting_by_whole_periods_moves_the_rows(k, n, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.02 + 3.0
    x = rng.normal(size=(n, 3))
    y = shifted_rows(t, x, k * 0.02)
    inner = slice(max(0, -k), n - max(0, k))
    np.testing.assert_allclose(y[inner], x[max(0, k) : n + min(0, k)], atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(frac=st.floats(0.0, 1.0), seed=st.integers(0, 2**16))
def test_shifted_quaternions_turn_between_their_neighbours(frac, seed):
    """Read a fraction of a period later, a quaternion lies on the arc to the next sample."""
    rng = np.random.default_rng(seed)
    t = np.arange(10) * 0.02
    q = quat_from_rotvec(np.cumsum(rng.normal(scale=0.1, size=(10, 3)), axis=0))
    s = shifted_quats(t, q, frac * 0.02)
    step = rotation_angle(qmult(qconj(q[:-1]), q[1:]))
    to_s = rotation_angle(qmult(qconj(q[:-1]), s[:-1]))
    np.testing.assert_allclose(to_s, frac * step, atol=1e-6)


def test_the_causal_schedule_uses_only_the_past():
    """Each causal estimate sees the samples up to its row only, and applies from the next row on."""
    rec = late_forearm(_sim("random", 70.0, 1), 0.02)
    u, f = rec.sensors["upper"], rec.sensors["forearm"]
    args = (rec.t, u.acc_m_s2, u.gyr_rad_s, f.acc_m_s2, f.gyr_rad_s)
    sched = causal_lag_schedule(*args)
    assert sched.rows and sched.lags_s[0] == pytest.approx(0.02, abs=2e-3)
    first_row, first = sched.estimates[0]
    assert rec.t[first_row] - rec.t[0] <= stream_lag.ONLINE_FIRST_S
    assert sched.rows[0] == first_row + 1
    lag = sched.lag_at(len(rec.t))
    assert np.all(lag[: sched.rows[0]] == 0.0)
    # what comes after the row that triggered it (the first stamped past the due time) does not
    # change what was decided
    cut = first_row + 2
    early = causal_lag_schedule(*(a[:cut] for a in args))
    assert early.estimates[0][1].estimate_s == pytest.approx(first.estimate_s, abs=1e-12)


@pytest.mark.parametrize("online", [False, True])
def test_process_pairs_a_late_stream_and_says_so(online):
    """``process`` finds the lag, reads the forearm at it (the elbow angle as with streams in step),
    and notes it; given 0 it pairs as stamped."""
    base = _sim("reach_forward", 60.0, 1)
    rec = late_forearm(base, 0.03)
    recorded = rec.sensors["forearm"].gyr_rad_s.copy()
    ref = process_recording(base, online=online).columns["elbow_flexion_deg"]
    got = process_recording(rec, online=online)
    stamped = process_recording(rec, online=online, forearm_lag_s=0.0).columns["elbow_flexion_deg"]
    assert "forearm_lag_ms" in got.meta
    assert any("stream lag" in n for n in got.notes)
    late = rec.t - rec.t[0] > (stream_lag.ONLINE_FIRST_S + 1.0 if online else 5.0)
    err = np.nanmean(np.abs(got.columns["elbow_flexion_deg"] - ref)[late])
    err_stamped = np.nanmean(np.abs(stamped - ref)[late])
    assert err < 0.5 * err_stamped, (err, err_stamped)
    np.testing.assert_array_equal(
        rec.sensors["forearm"].gyr_rad_s, recorded
    )  # the recording is left as it is


def test_a_given_lag_is_applied_as_given():
    rec = late_forearm(_sim("reach_forward", 30.0, 1), 0.03)
    got = process_recording(rec, forearm_lag_s=0.03)
    assert got.meta["forearm_lag_ms"] == "30.0"
    assert any("as given" in n for n in got.notes)
    with pytest.raises(ValueError, match="finite"):
        process_recording(rec, forearm_lag_s=float("nan"))


def test_the_cli_takes_a_lag_or_auto(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from armtrack.cli.main import main
    from armtrack.core.recording_csv import read_table_csv, write_recording

    src = tmp_path / "late.csv"
    write_recording(late_forearm(_sim("reach_forward", 40.0, 1), 0.03), src)
    out = tmp_path / "out.csv"
    assert main(["process", str(src), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "stream lag: the forearm's stream reads" in text and "ms late" in text
    meta = read_table_csv(out)[1]
    assert float(meta["forearm_lag_ms"]) == pytest.approx(30.0, abs=2.0)
    assert main(["process", str(src), "--out", str(out), "--forearm-lag", "0", "--quiet"]) == 0
    assert "forearm_lag_ms" not in read_table_csv(out)[1]
    assert main(["process", str(src), "--out", str(out), "--forearm-lag", "soon"]) == 2
    assert "--forearm-lag takes auto or a lag in ms" in capsys.readouterr().err


def test_the_causal_estimates_double_their_spacing_up_to_the_cap():
    due = [stream_lag.online_due_s(k) for k in range(8)]
    assert due[:5] == [10.0, 20.0, 40.0, 80.0, 160.0]
    assert np.diff(due)[4:].tolist() == [stream_lag.ONLINE_MAX_SPACING_S] * 3


def test_a_lag_that_changes_mid_session_is_followed_within_the_spacing(monkeypatch):
    """The forearm's stream in step for 300 s, then 30 ms late (a link reconnected): the causal
    schedule applies the new lag within a spacing and a window of the change; with the spacing
    doubling on (estimates at 160 and 320 s), not within the 600 s."""
    rec, _ = simulate("random", 600.0, seed=4)
    late = late_forearm(rec, 0.03)
    half = len(rec.t) // 2
    f0, f1 = rec.sensors["forearm"], late.sensors["forearm"]
    forearm = SensorData(
        acc_m_s2=np.vstack([f0.acc_m_s2[:half], f1.acc_m_s2[half:]]),
        gyr_rad_s=np.vstack([f0.gyr_rad_s[:half], f1.gyr_rad_s[half:]]),
    )
    u = rec.sensors["upper"]
    args = (rec.t, u.acc_m_s2, u.gyr_rad_s, forearm.acc_m_s2, forearm.gyr_rad_s)
    change_s = rec.t[half] - rec.t[0]
    sched = causal_lag_schedule(*args)
    assert sched.rows and rec.t[sched.rows[0]] - rec.t[0] > change_s  # nothing before the change
    first = rec.t[sched.rows[0]] - rec.t[0]
    assert first <= change_s + stream_lag.ONLINE_MAX_SPACING_S + stream_lag.ONLINE_WINDOW_S
    assert sched.lags_s[0] == pytest.approx(0.03, abs=3e-3)
    monkeypatch.setattr(stream_lag, "ONLINE_MAX_SPACING_S", float("inf"))
    assert not causal_lag_schedule(*args).rows
