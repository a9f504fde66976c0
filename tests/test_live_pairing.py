"""The live heading corrector gets each forearm sample with the upper arm at its instant
(:mod:`armtrack.pipeline.live_pairing`), whatever the two bands' phases and arrival order."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.quat import qmult, quat_from_axis_angle, quat_from_rotvec
from armtrack.core.sample import ImuSample
from armtrack.pipeline.live_pairing import ForearmPairing
from armtrack.pipeline.live_solver import VqfArmSolver

AXIS = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
RATE = 1.3  # rad/s about AXIS: slerp between two samples is exact for it


def upper_at(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A test upper arm: constant rate about a fixed axis, rates and accelerations linear in time."""
    q = quat_from_axis_angle(AXIS, RATE * t)
    return q, np.array([0.1, -0.2, 0.3]) + t * np.array([1.0, 2.0, -0.5]), np.array([0.0, 1.0, 9.8]) - t


def arrivals(phase_s: float, jitter: list[float], n: int, dt: float = 0.02) -> list[tuple[float, str, float]]:
    """(arrival, sensor, sample time) of two bands at 50 Hz, the forearm's grid ``phase_s`` later; each
    band's packets arrive in order (one BLE link), delayed by 10 ms plus ``jitter`` (bursts)."""
    out = []
    last = {"upper": -1.0, "forearm": -1.0}
    for k in range(n):
        for j, (name, t) in enumerate((("upper", k * dt), ("forearm", k * dt + phase_s))):
            last[name] = max(last[name], t + 0.01 + jitter[(2 * k + j) % len(jitter)])
            out.append((last[name], name, t))
    return sorted(out)


@settings(max_examples=40, deadline=None)
@given(
    phase_ms=st.floats(-25.0, 25.0),
    jitter=st.lists(st.floats(0.0, 0.04), min_size=1, max_size=20),
)
def test_every_forearm_sample_is_paired_with_the_upper_arm_at_its_instant(phase_ms, jitter):
    pairing = ForearmPairing()
    released = []
    t_forearm = []
    for _, name, t in arrivals(phase_ms / 1e3, jitter, 60):
        if name == "upper":
            released += pairing.add_upper(t, *upper_at(t))
        else:
            t_forearm.append(t)
            released += pairing.add_forearm(t, [1.0, 0, 0, 0], [t, 0, 0], [0, 0, 9.8], 0.02)
    # in the forearm's order, none lost, none extrapolated but where the upper arm had not reached it
    got_t = [p.gyr_forearm_rad_s[0] for p in released]
    assert got_t == sorted(got_t)
    assert len(released) + pairing.waiting == len(t_forearm)
    assert pairing.extrapolated == 0 and pairing.dropped == 0
    for p in released:
        t = p.gyr_forearm_rad_s[0]
        if 0.0 <= t <= 59 * 0.02:  # inside the upper arm's samples: interpolated, exact here
            q, g, a = upper_at(t)
            assert min(np.abs(p.q_world_from_upper - q).max(), np.abs(p.q_world_from_upper + q).max()) < 1e-9
            np.testing.assert_allclose(p.gyr_upper_rad_s, g, atol=1e-12)
            np.testing.assert_allclose(p.acc_upper_m_s2, a, atol=1e-12)
            assert p.dt_s == 0.02


def test_a_forearm_sample_waits_for_the_upper_arm_and_then_is_interpolated():
    pairing = ForearmPairing()
    assert pairing.add_upper(0.00, *upper_at(0.00)) == []
    assert (
        pairing.add_forearm(0.013, [1.0, 0, 0, 0], [0.013, 0, 0], [0, 0, 9.8]) == []
    )  # no upper after it yet
    assert pairing.waiting == 1
    (pair,) = pairing.add_upper(0.02, *upper_at(0.02))
    np.testing.assert_allclose(pair.gyr_upper_rad_s, upper_at(0.013)[1], atol=1e-12)


def test_a_stalled_upper_arm_is_propagated_by_its_gyroscope_after_the_wait():
    pairing = ForearmPairing(max_wait_s=0.1)
    q0, g0, a0 = upper_at(0.0)
    pairing.add_upper(0.0, q0, g0, a0)
    out = []
    for k in range(1, 12):  # the upper band says nothing more; the forearm goes on
        out += pairing.add_forearm(0.02 * k, [1.0, 0, 0, 0], [0.02 * k, 0, 0], [0, 0, 9.8])
    # released once 0.1 s older than the newest time seen, in order
    assert [round(p.gyr_forearm_rad_s[0], 3) for p in out] == [0.02, 0.04, 0.06, 0.08, 0.1]
    assert pairing.extrapolated == 5 and pairing.waiting == 6
    first = out[0]
    np.testing.assert_allclose(first.q_world_from_upper, qmult(q0, quat_from_rotvec(g0 * 0.02)), atol=1e-12)
    # propagation is bounded by the wait
    np.testing.assert_allclose(out[-1].q_world_from_upper, qmult(q0, quat_from_rotvec(g0 * 0.1)), atol=1e-12)
    # further on, an upper arm more than the wait behind is stale: those forearm samples are dropped
    for k in range(12, 30):
        out += pairing.add_forearm(0.02 * k, [1.0, 0, 0, 0], [0.02 * k, 0, 0], [0, 0, 9.8], 0.02)
    assert len(out) == 5 and pairing.extrapolated == 5
    assert pairing.dropped == 29 - 5 - pairing.waiting
    # the upper band is back: the waiting forearm samples within the wait of it are paired with it
    # (propagated back), and the first pair's step counts the time the corrector did not see
    back = pairing.add_upper(0.6, *upper_at(0.6))
    back += pairing.add_forearm(0.62, [1.0, 0, 0, 0], [0.62, 0, 0], [0, 0, 9.8], 0.02)
    back += pairing.add_upper(0.64, *upper_at(0.64))
    assert [round(p.gyr_forearm_rad_s[0], 2) for p in back] == [0.5, 0.52, 0.54, 0.56, 0.58, 0.62]
    stepped = [p.dt_s for p in back]
    assert stepped[0] == pytest.approx(0.02 * (1 + 13), abs=1e-9)  # 0.24 .. 0.48 dropped, 13 steps
    assert all(dt == pytest.approx(0.02) for dt in stepped[1:])
    np.testing.assert_allclose(back[-1].gyr_upper_rad_s, upper_at(0.62)[1], atol=1e-12)
    # no interpolation across the gap: 0.58 is the 0.6 sample propagated back, not a blend with 0.0
    q6, g6, _ = upper_at(0.6)
    np.testing.assert_allclose(
        back[4].q_world_from_upper, qmult(q6, quat_from_rotvec(g6 * -0.02)), atol=1e-12
    )


def test_forearm_samples_with_no_upper_arm_at_all_are_dropped_not_kept():
    pairing = ForearmPairing(max_wait_s=0.05)
    for k in range(10):
        assert pairing.add_forearm(0.02 * k, [1.0, 0, 0, 0], [0, 0, 0], [0, 0, 9.8]) == []
    assert pairing.dropped == 7 and pairing.waiting == 3


def test_a_clock_that_goes_back_releases_what_waits_and_starts_over():
    pairing = ForearmPairing()
    pairing.add_upper(10.0, *upper_at(0.0))
    pairing.add_forearm(10.01, [1.0, 0, 0, 0], [0, 0, 0], [0, 0, 9.8])
    (held,) = pairing.add_upper(0.0, *upper_at(0.5))  # restart
    np.testing.assert_allclose(held.gyr_upper_rad_s, upper_at(0.0)[1])
    assert pairing.waiting == 0
    (pair,) = pairing.add_forearm(0.0, [1.0, 0, 0, 0], [0, 0, 0], [0, 0, 9.8])
    np.testing.assert_allclose(pair.gyr_upper_rad_s, upper_at(0.5)[1])


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_the_wait_must_be_positive(bad):
    with pytest.raises(ValueError, match="max_wait_s"):
        ForearmPairing(max_wait_s=bad)


class RecordingCorrector:
    """Stands in for the background corrector: records what the solver submits."""

    delta_rad = 0.0
    initialized = False
    status = "test"

    def __init__(self) -> None:
        self.pairs: list[tuple] = []

    def submit(self, *pair) -> None:
        self.pairs.append(pair)

    def close(self) -> None:
        pass


def test_the_solver_pairs_a_forearm_sample_that_arrives_first_with_the_upper_arm_of_its_instant():
    solver = VqfArmSolver(0.02)
    solver.close()
    solver.heading = RecordingCorrector()
    # both bands sample at the same instants; the forearm's packet arrives first each time
    for k in range(20):
        t = 0.02 * k
        for name in ("forearm", "upper"):
            gyr = np.array([t, 0.0, 0.0]) if name == "upper" else np.array([0.0, t, 0.0])
            s = ImuSample(sensor=name, t_s=t, acc_m_s2=np.array([0.0, 0.0, 9.81]), gyr_rad_s=gyr)
            solver.update_sensor(s, dt_s=None if k == 0 else 0.02)
    pairs = solver.heading.pairs
    assert len(pairs) == 20
    for _q_u, _q_f, g_u, g_f, _a_u, _a_f, _dt in pairs:
        assert g_u[0] == pytest.approx(g_f[1], abs=1e-12)  # the same instant
