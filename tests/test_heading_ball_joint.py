"""The online hinge filter on a joint that is no hinge and no elbow: a ball joint.

The hinge constraint has no true axes there; its re-fits misfit, and their heading can be far off
(DIODEM's seg1-seg2, a ball joint: 80-150 deg in the first 10-20 s). The joint centre's specific
force, seen from both sensors, holds for any joint with a fixed centre; where it determines the heading
and the hinge's misfits, the filter corrects from the joint centre alone
(:meth:`armtrack.kinematics.heading.OnlineHeadingCorrector._joint_centre_instead`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.quat import heading_quat, qconj, qmult, qrotate, quat_from_rotvec
from armtrack.kinematics import heading
from armtrack.kinematics.joint_model import OnlineElbowOrHingeCorrector
from test_heading_synth import body_rates, rel_error_deg

G_WORLD = np.array([0.0, 0.0, -9.81])


@dataclass
class Ball:
    t: np.ndarray
    q_u_true: np.ndarray
    q_f_true: np.ndarray
    args: tuple[np.ndarray, ...]  # 6D q_u, q_f (heading drift), gyr_u, gyr_f, acc_u, acc_f


def _wander(rng: np.random.Generator, t: np.ndarray, amp: float, freqs=(0.23, 0.47, 0.71)) -> np.ndarray:
    """(N, 3) rotation vectors: per axis a sum of sinusoids of random frequency scale and phase."""
    rv = np.zeros((len(t), 3))
    for k in range(3):
        for f in freqs:
            rv[:, k] += (
                amp / len(freqs) * np.sin(2 * np.pi * f * rng.uniform(0.7, 1.3) * t + rng.uniform(0, 6.3))
            )
    return rv


def ball_pair(seed: int, seconds: float = 30.0, dt: float = 0.02) -> Ball:
    """Upper segment turning about a fixed shoulder; the forearm on a ball joint at its end, turning
    about all three axes relative to it (0.9 rad per axis). Sensors off the joint centre on both
    segments; exact rates and specific forces; each 6D orientation with its own heading drift."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, dt)
    q_u = qmult(quat_from_rotvec(rng.normal(size=3)), quat_from_rotvec(_wander(rng, t, 0.8)))
    q_uf = qmult(quat_from_rotvec(rng.normal(size=3)), quat_from_rotvec(_wander(rng, t, 0.9)))
    q_f = qmult(q_u, q_uf)
    joint = qrotate(q_u, np.array([0.0, 0.0, -0.30]))  # the joint centre, shoulder at the origin
    p_u = qrotate(q_u, np.array([0.03, 0.04, -0.15]))
    p_f = joint + qrotate(q_f, np.array([-0.02, 0.03, 0.12]))

    def specific_force(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        a = np.gradient(np.gradient(p, dt, axis=0), dt, axis=0)
        return qrotate(qconj(q), a - G_WORLD)

    d_u = rng.uniform(-np.pi, np.pi) + np.deg2rad(0.5) * t
    d_f = rng.uniform(-np.pi, np.pi) - np.deg2rad(0.5) * t
    args = (
        qmult(heading_quat(d_u), q_u),
        qmult(heading_quat(d_f), q_f),
        body_rates(q_u, dt),
        body_rates(q_f, dt),
        specific_force(p_u, q_u),
        specific_force(p_f, q_f),
    )
    return Ball(t, q_u, q_f, args)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_joint_centre_corrects_a_ball_joint_whose_hinge_fits_misfit(seed, monkeypatch):
    b = ball_pair(seed)
    dt = float(b.t[1] - b.t[0])
    late = b.t > 10.0

    def run(check: bool) -> tuple[heading.OnlineHeadingCorrector, np.ndarray]:
        monkeypatch.setattr(heading, "JOINT_CENTRE_CHECK", check)
        corr = heading.OnlineHeadingCorrector(dt, dof=1)
        q_f = corr.process(*b.args)
        return corr, rel_error_deg(b.args[0], q_f, b.q_u_true, b.q_f_true)

    corr, err = run(True)
    assert corr.hinge_rejections, "no misfitting hinge re-fit gave way to the joint centre"
    assert float(np.mean(err[late])) < 3.0, f"seed {seed}: {np.mean(err[late]):.1f} deg"
    _, err_hinge = run(False)
    # the premise: the hinge's own heading is off on this joint (measured 5.6-8.3 deg, against 0.2-0.3)
    assert float(np.mean(err_hinge[late])) > max(4.0, 4 * float(np.mean(err[late])))


def with_rest(b: Ball, at_s: float = 15.0, rest_s: float = 30.0) -> Ball:
    """``b`` with both segments still for ``rest_s`` from ``at_s``: zero rates, gravity at the pose of
    that instant, the 6D orientations held."""
    dt = float(b.t[1] - b.t[0])
    k, m = round(at_s / dt), round(rest_s / dt)

    def ins(x: np.ndarray, fill: np.ndarray) -> np.ndarray:
        return np.concatenate([x[:k], np.repeat(fill[None], m, axis=0), x[k:]])

    q_u6, q_f6, g_u, g_f, a_u, a_f = b.args
    z = np.zeros(3)
    args = (
        ins(q_u6, q_u6[k]),
        ins(q_f6, q_f6[k]),
        ins(g_u, z),
        ins(g_f, z),
        ins(a_u, qrotate(qconj(b.q_u_true[k]), -G_WORLD)),
        ins(a_f, qrotate(qconj(b.q_f_true[k]), -G_WORLD)),
    )
    t = np.arange(len(args[0])) * dt
    return Ball(t, ins(b.q_u_true, b.q_u_true[k]), ins(b.q_f_true, b.q_f_true[k]), args)


def test_a_rest_does_not_pass_a_hinge_on_a_ball_joint(monkeypatch):
    """A 30 s rest in the history: the re-fit's axes, refined on it, fit the rest's one relative
    orientation whatever the joint, so the misfit is judged on the moving samples only (measured,
    4 seeds after the rest: 0.7-1.1 deg; over every sample 5-19, a re-fit up to 72 deg off passing)."""
    b = with_rest(ball_pair(0, seconds=60.0))
    dt = float(b.t[1] - b.t[0])
    after = b.t > 45.0

    def run(moving_only: bool) -> float:
        monkeypatch.setattr(heading, "MISFIT_MOVING_ONLY", moving_only)
        q_f = heading.OnlineHeadingCorrector(dt, dof=1).process(*b.args)
        return float(np.mean(rel_error_deg(b.args[0], q_f, b.q_u_true, b.q_f_true)[after]))

    err = run(True)
    assert err < 2.0, f"{err:.2f} deg"
    assert run(False) > 4 * err  # the premise: over every sample a wrong hinge passes


def test_the_online_default_follows_the_joint_centre_on_a_ball_joint_and_the_live_status_says_so():
    from armtrack.pipeline.live_heading import BackgroundHeadingCorrector

    b = ball_pair(3)
    dt = float(b.t[1] - b.t[0])
    bg = BackgroundHeadingCorrector(dt)
    try:
        corr = bg.corrector
        assert isinstance(corr, OnlineElbowOrHingeCorrector)
        q_f = corr.process(*b.args)
        err = rel_error_deg(b.args[0], q_f, b.q_u_true, b.q_f_true)
        assert corr.hinge.hinge_rejections and corr.hinge_rejected
        assert corr.joint_centre_s > 20.0
        assert float(np.mean(err[b.t > 10.0])) < 3.0, f"{np.mean(err[b.t > 10.0]):.1f} deg"
        bg.initialized = True
        assert "joint centre's acceleration alone" in bg.status
    finally:
        bg.close()


def test_process_online_notes_that_the_joint_centre_set_the_heading(tmp_path):
    """End to end through the CLI: a recording of a ball joint, ``process --online``; the output's
    notes say that the joint's axes did not fit and the joint centre set the heading."""
    from armtrack.cli.main import main
    from armtrack.core.recording import Recording, SensorData
    from armtrack.core.recording_csv import read_table_csv, write_recording

    b = ball_pair(4, seconds=30.0, dt=0.02)
    _, _, gyr_u, gyr_f, acc_u, acc_f = b.args
    rec = Recording(
        t=b.t,
        sensors={"upper": SensorData(acc_u, gyr_u, None), "forearm": SensorData(acc_f, gyr_f, None)},
        meta={"rate_hz": "50"},
    )
    rec_path, out = tmp_path / "ball.csv", tmp_path / "out.csv"
    write_recording(rec, rec_path)
    assert main(["process", str(rec_path), "--online", "--out", str(out)]) == 0
    cols, meta = read_table_csv(out)
    assert len(cols["t"]) == len(b.t)
    said = [v for k, v in meta.items() if k.startswith("note_") and "did not fit the motion" in v]
    assert len(said) == 1, meta
    assert "the heading came from the joint centre's acceleration alone" in said[0]


@settings(max_examples=40, deadline=None)
@given(
    d0=st.floats(-3.0, 3.0),
    rate_deg_s=st.floats(-1.5, 1.5),
    seed=st.integers(0, 2**31 - 1),
)
def test_the_drifting_heading_is_the_lines_value_at_the_newest_sample(d0, rate_deg_s, seed):
    """World vectors turned by a heading that drifts linearly over a 20 s window (with 5 % outliers):
    the fit gives the heading at the newest sample, where one constant would lag by half the drift."""
    rng = np.random.default_rng(seed)
    tau = np.linspace(-20.0, 0.0, 1001)
    b_f = np.column_stack([rng.normal(0, 2.0, (len(tau), 2)), np.full(len(tau), 9.81)])
    delta = d0 + np.deg2rad(rate_deg_s) * tau
    c, s = np.cos(delta), np.sin(delta)
    b_u = np.column_stack([c * b_f[:, 0] - s * b_f[:, 1], s * b_f[:, 0] + c * b_f[:, 1], b_f[:, 2]])
    b_u[:, :2] += rng.normal(0, 0.05, (len(tau), 2))
    out = rng.random(len(tau)) < 0.05
    b_u[out, :2] = rng.normal(0, 2.0, (int(out.sum()), 2))
    start = d0 - np.deg2rad(rate_deg_s) * 10.0 + 0.05  # the window's mean heading, a little off
    got = heading._drifting_heading(tau, b_u, b_f, start)
    assert abs(float(heading.hm.wrap(got - d0))) < np.deg2rad(0.3)
    # under half a window, no rate: the start is returned as given
    short = tau > -5.0
    assert heading._drifting_heading(tau[short], b_u[short], b_f[short], start) == start
