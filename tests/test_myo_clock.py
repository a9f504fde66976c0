"""Device-clock estimation on synthetic arrival patterns with known truth (bursts, jitter, drift, loss)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from armtrack.sources.myo.clock import DeviceClock


def synth(
    n: int,
    period_s: float,
    *,
    ci_s: float | None,
    jitter_s: float,
    seed: int,
    lost: np.ndarray | None = None,
    t0: float = 1000.0,
) -> tuple[np.ndarray, np.ndarray]:
    """True production times and host arrivals.

    With ``ci_s`` the packets wait for the next BLE connection event (every ``ci_s`` on the host clock,
    random phase) and arrive in bursts; plus exponential OS jitter. ``lost`` indices are removed.
    """
    rng = np.random.default_rng(seed)
    t = t0 + np.arange(n) * period_s
    if ci_s is None:
        deliver = t.copy()
    else:
        c0 = t0 - rng.random() * ci_s
        deliver = c0 + np.ceil((t - c0) / ci_s) * ci_s
    a = deliver + rng.exponential(jitter_s, n)
    a = np.maximum.accumulate(a)
    keep = np.ones(n, bool)
    if lost is not None:
        keep[lost] = False
    return t[keep], a[keep]


def offset_error(t_true: np.ndarray, a: np.ndarray, t_est: np.ndarray) -> np.ndarray:
    """Estimate minus truth, the truth shifted by the (unobservable) minimum latency."""
    return t_est - t_true - np.min(a - t_true)


@settings(max_examples=40, deadline=None)
@given(
    st.sampled_from([None, 0.0075, 0.015, 0.03, 0.04, 0.045]),
    st.floats(0.999, 1.001),
    st.floats(0.0, 0.003),
    st.integers(0, 10_000),
    st.floats(0.0, 0.1),
)
def test_stamps_monotonic_and_never_after_arrival(ci, drift, jitter, seed, loss_rate) -> None:
    rng = np.random.default_rng(seed + 1)
    lost = np.nonzero(rng.random(600) < loss_rate)[0]
    lost = lost[lost > 0]
    _, a = synth(600, 0.02 * drift, ci_s=ci, jitter_s=jitter, seed=seed, lost=lost)
    est, idx, n_lost = DeviceClock().process(a)
    assert np.all(np.diff(est) >= 0)
    assert np.all(est <= a)
    assert np.all(np.diff(idx) >= 1)
    assert np.all(n_lost >= 0)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.999, 1.001), st.floats(0.0002, 0.003), st.integers(0, 10_000))
def test_jittery_stream_within_two_ms_and_period_found(drift, jitter, seed) -> None:
    """Jitter (exponential, mean up to 3 ms) alone never produces a loss or a mis-numbered packet."""
    period = 0.02 * drift
    t, a = synth(1500, period, ci_s=None, jitter_s=jitter, seed=seed)
    clock = DeviceClock()
    est, idx, n_lost = clock.process(a)
    err = offset_error(t, a, est)[200:]
    assert np.max(np.abs(err)) < 0.002
    assert abs(clock.period_s - period) / period < 2e-4
    np.testing.assert_array_equal(idx, np.arange(len(a)))
    assert n_lost.sum() == 0


@settings(max_examples=20, deadline=None)
@given(st.sampled_from([0.0075, 0.015, 0.045]), st.floats(0.999, 1.001), st.integers(0, 10_000))
@example(0.045, 1.0000322518155083, 160)  # found by hypothesis: 2.31 ms above period / q
def test_bursts_removed(ci, drift, seed) -> None:
    """BLE bursts (several packets within 1 ms, then a gap of one connection interval) are undone.

    The arrival phase repeats with the connection interval, so the smallest latency seen sweeps
    slowly over [0, period / q) for CI / period = p / q; the stamps follow it within 3 ms (measured:
    9000 random cases, 0.1 % above 2 ms, at most 2.30; a dense sweep where CI / period is within 2e-4
    of 9/4, 12060 cases, at most 2.64; hypothesis found 2.31 at 45 ms, drift 1.0000322, seed 160).
    """
    period = 0.02 * drift
    t, a = synth(1500, period, ci_s=ci, jitter_s=0.0005, seed=seed)
    est, _, n_lost = DeviceClock().process(a)
    q = {0.0075: 8, 0.015: 4, 0.045: 4}[ci]
    err = offset_error(t, a, est)[200:]
    assert np.max(np.abs(err)) < 0.02 / q + 0.003
    steps = np.diff(est[200:])
    assert np.median(np.abs(steps - period)) < 0.0005  # arrival steps are 0 or ~ci
    assert np.median(np.abs(np.diff(a[200:]) - period)) > 4 * np.median(np.abs(steps - period))
    assert n_lost.sum() == 0


@settings(max_examples=30, deadline=None)
@given(st.floats(0.999, 1.001), st.floats(0.0, 0.001), st.integers(0, 10_000), st.floats(0.0, 0.1))
@example(1.0, 0.0, 89, 0.09375)
def test_losses_in_smooth_stream(drift, jitter, seed, loss_rate) -> None:
    """Random losses (0-10 %, single and in runs) with mean jitter up to 1 ms: lost counts add up to the
    index advance, the index ends within 2 of the truth and > 30 % of stamps are within 3 ms (median 95 %).
    The example (found by hypothesis): packets after a hidden loss retired with their latency ~T when a
    later loss was declared at once; the spread stuck at 20 ms and the index ended 3 off."""
    period = 0.02 * drift
    rng = np.random.default_rng(seed + 1)
    lost = np.nonzero(rng.random(1500) < loss_rate)[0]
    lost = lost[lost > 0]
    t, a = synth(1500, period, ci_s=None, jitter_s=jitter, seed=seed, lost=lost)
    true_idx = np.setdiff1d(np.arange(1500), lost)
    clock = DeviceClock()
    est, idx, n_lost = clock.process(a)
    assert np.all(np.diff(est) >= 0) and np.all(est <= a)
    np.testing.assert_array_equal(np.diff(idx), 1 + n_lost[1:])
    assert abs((idx - true_idx)[-1]) <= 2
    err = offset_error(t, a, est)[200:]
    assert np.mean(np.abs(err) < 0.003) > 0.3
    assert abs(clock.period_s - period) / period < 2e-4


def test_long_loss_detected_at_once() -> None:
    period = 0.02 * 1.0005
    lost = np.arange(400, 415)  # 15 packets = 0.3 s
    t, a = synth(1000, period, ci_s=None, jitter_s=0.001, seed=3, lost=lost)
    est, idx, n_lost = DeviceClock().process(a)
    assert n_lost[400] == 15 and n_lost.sum() == 15
    assert idx[-1] == 999
    assert np.max(np.abs(offset_error(t, a, est)[200:])) < 0.002


def test_single_losses_in_smooth_stream() -> None:
    lost = np.array([200, 333, 500, 501, 777])
    t, a = synth(1000, 0.02, ci_s=None, jitter_s=0.0005, seed=5, lost=lost)
    est, idx, n_lost = DeviceClock().process(a)
    assert n_lost.sum() == len(lost)
    np.testing.assert_array_equal(idx, np.setdiff1d(np.arange(1000), lost))
    assert np.max(np.abs(offset_error(t, a, est)[200:])) < 0.002


def test_batch_equals_loop_and_split() -> None:
    _, a = synth(
        700, 0.02002, ci_s=0.015, jitter_s=0.001, seed=9, lost=np.array([300, 301, 302, 303, 304, 305])
    )
    loop = DeviceClock()
    ref = np.array([loop.update(x).t_s for x in a])
    one = DeviceClock().process(a)[0]
    c = DeviceClock()
    split = np.concatenate([c.process(a[:333])[0], c.process(a[333:])[0]])
    np.testing.assert_array_equal(ref, one)
    np.testing.assert_array_equal(ref, split)


def test_resync_keeps_period_and_restarts_index() -> None:
    _, a = synth(800, 0.0201, ci_s=None, jitter_s=0.0005, seed=2)
    c = DeviceClock()
    c.process(a)
    period = c.period_s
    c.resync()
    s = c.update(a[-1] + 5.0)
    assert s.index == 0 and s.t_s == a[-1] + 5.0 and c.period_s == period
    c.reset()
    assert c.period_s == 0.02


def test_bad_input() -> None:
    c = DeviceClock()
    with pytest.raises(ValueError, match="arrival sample 2: arrival times must be non-decreasing"):
        c.process(np.array([1.0, 1.02, 1.01]))
    with pytest.raises(ValueError, match="finite"):
        DeviceClock().update(float("nan"))
    with pytest.raises(ValueError):
        DeviceClock(period_s=0)
