"""The hinge filter's early start: an axis fit on 2-4.5 s of motion starts the correction where the
6D filters' relative heading is far off and the joint centre agrees
(``OnlineHeadingCorrector._early_start``)."""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.core.quat import heading_quat, qmult
from armtrack.kinematics import heading
from sim_pair import sim_pair
from test_heading_online_gate import jumping_fits

TURN_DEG = 150.0


@pytest.fixture(scope="module")
def pair():
    """Simulated reaching whose joint centre does not single out a heading before 6.6 s."""
    sp = sim_pair("reach_forward", 12.0, seed=2)
    assert sp.rec.dt_s == pytest.approx(0.02)
    return sp


def _turned(sp, turn_rad: float):
    """The pair with the forearm's 6D heading turned by ``turn_rad`` (a band switched on elsewhere):
    ``(args, delta_true)``."""
    q_u, q_f, *rest = sp.args
    return (q_u, qmult(heading_quat(turn_rad), q_f), *rest), sp.delta_true - turn_rad


def _run(args, delta_true, dt_s: float = 0.02):
    """The hinge filter over ``args`` (the simulator's 50 Hz): itself and its heading error per sample
    (deg; uncorrected before it starts)."""
    corr = heading.OnlineHeadingCorrector(dt_s, dof=1)
    err = []
    for i, row in enumerate(zip(*args, strict=True)):
        corr.update(*row)
        err.append(abs(float(heading.hm.wrap(corr.delta_rad - delta_true[i]))))
    return corr, np.rad2deg(err)


def test_an_early_fit_starts_a_far_off_heading_before_the_first_scheduled_fit(pair, monkeypatch):
    args, delta_true = _turned(pair, np.deg2rad(TURN_DEG))
    t = pair.rec.t - pair.rec.t[0]
    corr, err = _run(args, delta_true)
    assert corr.early_start is not None
    motion_s, start_deg = corr.early_start
    assert motion_s < heading.ONLINE_AXIS_SCHEDULE_S[0]
    assert abs(start_deg) > np.rad2deg(heading.EARLY_MIN_HEADING_RAD)
    monkeypatch.setattr(heading, "EARLY_START_S", ())
    late, err_late = _run(args, delta_true)
    assert late.early_start is None and late.started_at_s > corr.started_at_s + 2.0
    window = (t > 6.0) & (t < 12.0)
    assert np.mean(err_late[window]) > 40.0  # the premise: without it the heading is far off there
    assert np.mean(err[window]) < 20.0
    assert np.mean(err[window]) < 0.3 * np.mean(err_late[window])


def test_no_early_start_where_the_uncorrected_heading_is_near(pair):
    """The 6D headings start right (as DIODEM's do as recorded): an undetermined fit does not move them."""
    args, delta_true = _turned(pair, float(pair.delta_true[0]))
    assert abs(np.rad2deg(heading.hm.wrap(delta_true[0]))) < 1.0
    corr, _ = _run(args, delta_true)
    assert corr.early_start is None


def test_no_early_start_where_the_joint_centre_prefers_the_uncorrected_heading(pair, monkeypatch):
    args, delta_true = _turned(pair, np.deg2rad(TURN_DEG))
    real = heading.OnlineHeadingCorrector._joint_centre_grid

    def uncorrected_best(self, drift=False):
        out = real(self, drift)
        if out is None:
            return None
        cost = 50.0 * heading.hm.wrap(self._grid) ** 2  # the least cost at zero correction
        return cost, int(np.argmin(cost)), 0.0

    monkeypatch.setattr(heading.OnlineHeadingCorrector, "_joint_centre_grid", uncorrected_best)
    monkeypatch.setattr(heading.OnlineHeadingCorrector, "_joint_centre_start", lambda self: None)
    corr, _ = _run(args, delta_true)
    assert corr.early_start is None


def test_no_early_start_from_fits_that_do_not_agree(pair, monkeypatch):
    args, delta_true = _turned(pair, np.deg2rad(TURN_DEG))
    fits = jumping_fits(monkeypatch)
    corr, _ = _run(args, delta_true)
    assert len(fits) >= 2 and corr.early_start is None


def test_no_early_start_without_accelerometers(pair):
    args, _ = _turned(pair, np.deg2rad(TURN_DEG))
    corr = heading.OnlineHeadingCorrector(0.02, dof=1)
    corr.process(*args[:4])
    assert corr.early_start is None


def test_process_online_hinge_says_it_started_early():
    """``process --online --joint hinge`` names an early start in its note (the simulator's two bands
    start with 6D headings ~60 deg apart here)."""
    from armtrack.pipeline.process import process_recording
    from armtrack.sources.simulator import simulate

    rec, _ = simulate("reach_forward", 12.0, seed=2)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    res = process_recording(rec, online=True, joint="hinge")
    start = [n for n in res.notes if n.startswith("online heading correction: started")]
    assert len(start) == 1 and "two agreeing fits of the joint's axes" in start[0], res.notes
