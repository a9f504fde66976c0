"""The live solver finds the lag between the two bands' streams and pairs the forearm at its instant."""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.core.quat import qconj, qmult, rotation_angle, slerp_series
from armtrack.core.sample import ImuSample
from armtrack.kinematics.stream_lag import ONLINE_FIRST_S
from armtrack.pipeline.live_lag import LiveLagWatch
from armtrack.pipeline.live_solver import VqfArmSolver
from armtrack.sources.simulator import simulate
from test_stream_lag import late_forearm


def _replay(rec, truth, lag_s: float = 0.0, background: bool = False) -> tuple[VqfArmSolver, np.ndarray]:
    """Feed ``rec`` row by row (upper, then forearm) through the live solver; per row, the error (deg)
    of the relative orientation at the forearm's newest instant (its stamp less ``lag_s``: the upper
    arm's estimate interpolated there) against the truth's."""
    solver = VqfArmSolver(rec.dt_s, background_lag=background)
    q_u, q_f = np.zeros((len(rec.t), 4)), np.zeros((len(rec.t), 4))
    for i, t in enumerate(rec.t):
        for name in ("upper", "forearm"):
            s = rec.sensors[name]
            solver.update_sensor(
                ImuSample(sensor=name, t_s=float(t), acc_m_s2=s.acc_m_s2[i], gyr_rad_s=s.gyr_rad_s[i])
            )
        if i % 50 == 0:
            solver.heading.flush()
        q_u[i], q_f[i] = solver.q_world_from("upper"), solver.q_world_from("forearm")
    solver.close()
    at = rec.t - lag_s
    rel = qmult(qconj(slerp_series(rec.t, q_u, at)), q_f)
    true_rel = qmult(
        qconj(slerp_series(rec.t, truth.q_world_from_upper_sensor, at)),
        slerp_series(rec.t, truth.q_world_from_forearm_sensor, at),
    )
    return solver, np.rad2deg(rotation_angle(qmult(qconj(true_rel), rel)))


def test_a_late_forearm_stream_is_found_live_and_paired_at_its_instants(monkeypatch):
    """The forearm's stream 30 ms late: found at the first estimate (10 s); paired at its instants
    from then on, the corrected relative orientation comes back to the truth, where paired as
    stamped the lag biases the elbow's constraint into a wrong heading."""
    rec, truth = simulate("random", 70.0, seed=1)
    late = late_forearm(rec, 0.03)
    solver, err = _replay(late, truth, 0.03)
    assert solver.lag.lag_s == pytest.approx(0.03, abs=3e-3)
    first_t, first = solver.lag.estimates[0]
    assert first.applied and first_t - rec.t[0] == pytest.approx(ONLINE_FIRST_S, abs=0.1)
    assert "30 ms late" in solver.heading_status
    monkeypatch.setattr(LiveLagWatch, "add", lambda *a, **k: None)  # no lag estimated
    _, err_stamped = _replay(late, truth)
    after = late.t - late.t[0] > 40.0
    assert np.mean(err[after]) < 0.8 * np.mean(err_stamped[after]), (
        np.mean(err[after]),
        np.mean(err_stamped[after]),
    )


def test_streams_in_step_stay_paired_as_stamped_live():
    rec, truth = simulate("random", 45.0, seed=1)
    solver, _ = _replay(rec, truth)
    assert solver.lag.lag_s == 0.0 and solver.lag.estimates
    assert "under 10 ms" in solver.lag.status


def test_the_watch_estimates_in_the_background_and_forgets_on_reset():
    rec, _ = simulate("random", 45.0, seed=1)
    late = late_forearm(rec, -0.03)
    watch = LiveLagWatch(50.0)
    u, f = late.sensors["upper"], late.sensors["forearm"]
    for i, t in enumerate(late.t):
        watch.add("upper", t, u.acc_m_s2[i], u.gyr_rad_s[i])
        watch.add("forearm", t, f.acc_m_s2[i], f.gyr_rad_s[i])
    watch.wait(30.0)
    assert watch.lag_s == pytest.approx(-0.03, abs=3e-3)
    assert "early" in watch.status
    watch.add("forearm", 0.0, f.acc_m_s2[0], f.gyr_rad_s[0])  # the clock went back: a new session
    assert watch.lag_s == 0.0 and not watch.estimates
    with pytest.raises(ValueError, match="unknown sensor"):
        watch.add("hand", 1.0, np.zeros(3), np.zeros(3))
