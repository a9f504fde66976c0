"""2-DoF elbow: axis estimation and heading correction on the simulator and on synthetic data."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.anatomy import quat_from_axis_angle, quat_mounting
from armtrack.core.quat import heading_quat, normalize, qconj, qmult, qrotate, turn_heading
from armtrack.estimation.vqf_estimator import VqfEstimator, offline_orientation
from armtrack.kinematics import elbow2dof_model as em
from armtrack.kinematics.angles import arm_vector_angle
from armtrack.kinematics.elbow2dof import (
    OnlineElbowHeadingCorrector,
    correct_heading_elbow_offline,
    estimate_elbow_axes_2dof,
)
from armtrack.sources.simulator import SimConfig, simulate
from armtrack.sources.simulator.arm import ArmGeometry


@dataclass(frozen=True)
class ReversedBands(ArmGeometry):
    """Both bands worn the other way round: sensor x points proximally (a half turn about sensor z)."""

    @property
    def q_humerus_from_upper_sensor(self):
        return qmult(quat_mounting(self.upper_twist_rad), quat_from_axis_angle([0, 0, 1.0], np.pi))

    @property
    def q_forearm_from_forearm_sensor(self):
        return qmult(quat_mounting(self.forearm_twist_rad), quat_from_axis_angle([0, 0, 1.0], np.pi))


def _run(motion, seed, config=None, seconds=60.0, online=False):
    rec, tr = simulate(motion, seconds, seed=seed, config=config)
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    if online:
        qu = VqfEstimator(0.02).process(su.acc_m_s2, su.gyr_rad_s, None, rec.t)
        qf = VqfEstimator(0.02).process(sf.acc_m_s2, sf.gyr_rad_s, None, rec.t)
    else:
        qu = offline_orientation(su.acc_m_s2, su.gyr_rad_s, 0.02, rec.t)
        qf = offline_orientation(sf.acc_m_s2, sf.gyr_rad_s, 0.02, rec.t)
    return rec, tr, qu, qf


def _mae_deg(qu, qf, tr):
    return float(np.mean(np.abs(np.degrees(arm_vector_angle(qu, qf) - tr.elbow_angle_rad))))


CASES = [
    ("elbow_flexion", 0),
    ("elbow_flexion", 5),  # upper arm hanging still: the twist/heading trade-off, decided by the prior
    ("reach_forward", 0),
    ("arm_raise", 0),
    ("drinking", 0),
    ("random", 0),
]


@pytest.mark.parametrize(("motion", "seed"), CASES)
def test_offline_and_online_hit_the_targets(motion, seed):
    rec, tr, qu, qf = _run(motion, seed=seed)
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    res = correct_heading_elbow_offline(rec.t, qu, qf, su.gyr_rad_s, sf.gyr_rad_s)
    assert _mae_deg(qu, res.q_world_from_forearm, tr) < 2.0
    rec, tr, qu, qf = _run(motion, seed=seed, online=True)
    q_on = OnlineElbowHeadingCorrector(0.02).process(qu, qf, su.gyr_rad_s, sf.gyr_rad_s, t=rec.t)
    assert _mae_deg(qu, q_on, tr) < 3.0


def test_rest_takes_the_heading_that_bends_the_elbow_least():
    """No excitation, no information: offline and online alike the output carries only the heading that
    bends the elbow least (online: no correction, the start heading, a turn about the vertical).
    Offline it was the grid's first bin, 10 deg of elbow angle off on this seed (the 6D filters'
    start headings); now 0.02."""
    rec, tr, qu, qf = _run("rest", seed=5)
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    res = correct_heading_elbow_offline(rec.t, qu, qf, su.gyr_rad_s, sf.gyr_rad_s)
    assert not res.axes.excited
    stage = OnlineElbowHeadingCorrector(0.02)
    q_on = stage.process(qu, qf, su.gyr_rad_s, sf.gyr_rad_s, t=rec.t)
    assert not stage.initialized
    turn = qmult(q_on, qconj(qf))
    np.testing.assert_allclose(turn[:, 1:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(q_on[-1], turn_heading(qf[-1], stage.start_heading_rad), atol=1e-12)
    # offline the same heading (on the 5 Hz samples it smooths), constant
    gap = np.degrees(np.abs(np.angle(np.exp(1j * (res.delta_rad - stage.start_heading_rad)))))
    assert np.max(gap) < 1.0
    assert _mae_deg(qu, res.q_world_from_forearm, tr) < 0.2 * _mae_deg(qu, qf, tr)


def test_axis_subsample_is_bounded_spread_and_excited():
    """Long recordings: the axis search sees at most MAX_FIT_SAMPLES, whole windows, the moving ones."""
    from armtrack.kinematics import elbow2dof as e2

    n = int(7200 / 0.02)  # two hours at 50 Hz
    t = np.arange(n) * 0.02
    g = np.zeros((n, 3))
    win = (t // e2.WINDOW_S).astype(int)
    g[win % 7 == 3, 0] = 1.5  # one window in seven moves
    idx = e2._fit_indices(t, g, g)
    assert len(idx) <= e2.MAX_FIT_SAMPLES
    assert np.all(np.diff(idx) > 0)
    assert np.all(win[idx] % 7 == 3)  # only excited windows
    # spread: every tenth of the recording contributes
    assert len(np.unique((t[idx] // 720.0).astype(int))) == 10
    short = e2._fit_indices(t[:3000], g[:3000], g[:3000])  # a minute: everything at 25 Hz
    np.testing.assert_array_equal(short, np.arange(0, 3000, 2))


def test_viterbi_per_step_sigma():
    """A long gap between windows (large step sigma) lets the path jump; a scalar equals a constant array."""
    grid = np.linspace(-np.pi, np.pi, 8, endpoint=False)
    cost = np.zeros((1, 3, 8))
    cost[0, 0, 2] = cost[0, 1, 2] = -5.0  # windows 0, 1 prefer bin 2, window 2 prefers bin 6
    cost[0, 2, 6] = -5.0
    tight, _ = em.viterbi(cost, grid, np.array([0.05, 0.05]))
    loose, _ = em.viterbi(cost, grid, np.array([0.05, 10.0]))
    assert list(tight[0]) == [2, 2, 2]
    assert list(loose[0]) == [2, 2, 6]
    p1, t1 = em.viterbi(cost, grid, 0.3)
    p2, t2 = em.viterbi(cost, grid, np.full(2, 0.3))
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_allclose(t1, t2)


@pytest.mark.parametrize("reversed_bands", [False, True])
@pytest.mark.parametrize("seed", [1, 2])
def test_any_band_twist_and_direction(seed, reversed_bands):
    rng = np.random.default_rng(seed)
    tu, tf = rng.uniform(-np.pi, np.pi, 2)
    geom = (ReversedBands if reversed_bands else ArmGeometry)(upper_twist_rad=tu, forearm_twist_rad=tf)
    rec, tr, qu, qf = _run("random", seed, SimConfig(geometry=geom))
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    raw = _mae_deg(qu, qf, tr)
    res = correct_heading_elbow_offline(rec.t, qu, qf, su.gyr_rad_s, sf.gyr_rad_s)
    assert _mae_deg(qu, res.q_world_from_forearm, tr) < 2.0 < raw
    # the axes: flexion = humerus Z, pronation = forearm Y (up to sign), in the band frames
    j1 = qrotate(qconj(tr.q_humerus_from_upper_sensor), [0, 0, 1.0])
    j2 = qrotate(qconj(tr.q_forearm_from_forearm_sensor), [0, 1.0, 0])
    assert abs(res.axes.flexion_upper @ j1) > np.cos(np.deg2rad(5))
    assert abs(res.axes.pronation_forearm @ j2) > np.cos(np.deg2rad(5))
    assert res.axes.excited and res.axes.quality > 0.8


def test_online_batch_equals_split_and_reset():
    rec, _, qu, qf = _run("drinking", 3, seconds=24.0, online=True)
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    args = (qu, qf, su.gyr_rad_s, sf.gyr_rad_s)
    stage = OnlineElbowHeadingCorrector(0.02)
    full = stage.process(*args, t=rec.t)
    assert stage.initialized
    stage.reset()
    k = 700
    a = stage.process(*(x[:k] for x in args), t=rec.t[:k])
    b = stage.process(*(x[k:] for x in args), t=rec.t[k:])
    b_first = full[k]  # the split's first sample uses dt_s instead of the gap: equal up to that step
    np.testing.assert_allclose(a, full[:k], atol=1e-12)
    np.testing.assert_allclose(b[0], b_first, atol=1e-6)
    np.testing.assert_allclose(b[1:], full[k + 1 :], atol=1e-6)
    loop = OnlineElbowHeadingCorrector(0.02)
    dts = [None, *np.diff(rec.t[:k]).tolist()]
    looped = np.array([loop.update(*(x[i] for x in args), dt_s=dts[i]) for i in range(k)])
    np.testing.assert_allclose(looped, full[:k], atol=1e-12)


def test_still_recording_is_not_excited():
    n = 1000
    t = np.arange(n) * 0.02
    q = np.tile([1.0, 0, 0, 0], (n, 1))
    g = np.random.default_rng(0).normal(0, 0.005, (n, 3))
    axes = estimate_elbow_axes_2dof(t, q, q, g, g)
    assert not axes.excited
    assert "motion" in axes.message


def test_bad_input_names_array_and_sample():
    n = 50
    t = np.arange(n) * 0.02
    q = np.tile([1.0, 0, 0, 0], (n, 1))
    g = np.zeros((n, 3))
    g_bad = g.copy()
    g_bad[17, 1] = np.nan
    with pytest.raises(ValueError, match=r"gyr_forearm.*sample 17"):
        correct_heading_elbow_offline(t, q, q, g, g_bad)
    with pytest.raises(ValueError, match=r"q_world_from_upper must have shape \(50, 4\)"):
        correct_heading_elbow_offline(t, q[:, :3], q, g, g)
    with pytest.raises(ValueError, match="increase strictly"):
        correct_heading_elbow_offline(t[::-1], q, q, g, g)


unit = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.2)


@settings(max_examples=40, deadline=None)
@given(unit, unit, unit, unit, st.floats(-3.0, 3.0), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))
def test_residuals_vanish_at_the_true_heading(j1, j2, r_u, r_f, delta, flex_rate, pron_rate):
    """Exact 2-DoF kinematics: both residuals are zero at the true heading offset, coefficients exact."""
    j1 = np.asarray(j1) / np.linalg.norm(j1)
    j2 = np.asarray(j2) / np.linalg.norm(j2)
    q_u = normalize(np.array([0.3, *r_u]))
    q_uf = normalize(np.array([0.5, *r_f]))
    q_f_true = qmult(q_u, q_uf)
    q_f = qmult(heading_quat(-delta), q_f_true)  # drifted forearm: heading_quat(delta) q_f = true
    a1, a2 = qrotate(q_u, j1), qrotate(q_f_true, j2)
    c = float(a1 @ a2)
    w_u_world = np.array([0.4, -0.2, 0.7])
    w_f_world = w_u_world + flex_rate * a1 + pron_rate * a2
    gyr_u = qrotate(qconj(q_u), w_u_world)
    gyr_f = qrotate(qconj(q_f_true), w_f_world)
    coef = em.coefficients(*em.world_vectors(q_u[None], q_f[None], gyr_u[None], gyr_f[None], j1, j2), c)
    r, _ = em.evaluate(coef, np.array([delta]))
    np.testing.assert_allclose(r, 0.0, atol=1e-9)
    # and at another heading, the closed form equals the direct definition
    d2 = delta + 0.7
    qf2 = qmult(heading_quat(d2), q_f)
    a2b, wfb = qrotate(qf2, j2), qrotate(qf2, gyr_f)
    direct = [(wfb - w_u_world) @ np.cross(a1, a2b), a1 @ a2b - c]
    np.testing.assert_allclose(em.evaluate(coef, np.array([d2]))[0][0], direct, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(unit, unit, unit, unit, st.floats(0.3, 3.0), st.floats(-3.0, 3.0))
def test_axis_rates_split_the_relative_rate_into_the_two_axes(j1, j2, r_u, r_f, flex_rate, pron_rate):
    """``normalised_axis_rates`` recovers exact 2-DoF kinematics' two axis rates, each in units of the
    noise model's sigma (``sigmas``); nan where the axes are parallel (no split)."""
    j1 = np.asarray(j1) / np.linalg.norm(j1)
    j2 = np.asarray(j2) / np.linalg.norm(j2)
    q_u = normalize(np.array([0.3, *r_u]))
    q_f = qmult(q_u, normalize(np.array([0.5, *r_f])))
    a1, a2 = qrotate(q_u, j1), qrotate(q_f, j2)
    if abs(a1 @ a2) > 0.99:
        return  # near-parallel axes: the split is ill-conditioned (tested below)
    w_u_world = np.array([0.4, -0.2, 0.7])
    gyr_u = qrotate(qconj(q_u), w_u_world)[None]
    gyr_f = qrotate(qconj(q_f), w_u_world + flex_rate * a1 + pron_rate * a2)[None]
    sig = em.sigmas(gyr_u, gyr_f)[0, 0]
    got = em.normalised_axis_rates(q_u[None], q_f[None], gyr_u, gyr_f, j1, j2)
    np.testing.assert_allclose(got, np.array([flex_rate, pron_rate]) ** 2 / sig**2, rtol=1e-6, atol=1e-9)
    parallel = qrotate(qconj(q_f), a1)  # the forearm axis along the flexion axis
    assert np.isnan(em.normalised_axis_rates(q_u[None], q_f[None], gyr_u, gyr_f, j1, parallel)).all()


@settings(max_examples=40, deadline=None)
@given(unit, unit, unit, unit, st.floats(-3.0, 3.0), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))
def test_plane_residual_is_the_gyro_residual_of_the_model(j1, j2, r_u, r_f, delta, flex_rate, pron_rate):
    """``plane_residual2`` (the joint-model check's 2-DoF residual, upper frame) is zero for exact
    2-DoF kinematics and, at any heading, the square of the model's gyro residual ``r_g`` divided by
    ``|a1 x a2|`` (it uses the unit plane normal)."""
    j1 = np.asarray(j1) / np.linalg.norm(j1)
    j2 = np.asarray(j2) / np.linalg.norm(j2)
    q_u = normalize(np.array([0.3, *r_u]))
    q_f_true = qmult(q_u, normalize(np.array([0.5, *r_f])))
    a1, a2 = qrotate(q_u, j1), qrotate(q_f_true, j2)
    w_u_world = np.array([0.4, -0.2, 0.7])
    gyr_u = qrotate(qconj(q_u), w_u_world)[None]
    gyr_f = qrotate(qconj(q_f_true), w_u_world + flex_rate * a1 + pron_rate * a2)[None]
    e2, _ = em.plane_residual2(q_u[None], q_f_true[None], gyr_u, gyr_f, j1, j2)
    np.testing.assert_allclose(e2, 0.0, atol=1e-12)
    q_f = qmult(heading_quat(delta), q_f_true)
    e2, _ = em.plane_residual2(q_u[None], q_f[None], gyr_u, gyr_f, j1, j2)
    coef = em.coefficients(*em.world_vectors(q_u[None], q_f[None], gyr_u, gyr_f, j1, j2), 0.0)
    r_g = em.evaluate(coef, np.array([0.0]))[0][0, 0]
    norm = np.linalg.norm(np.cross(a1, qrotate(q_f, j2)))
    if norm > 1e-3:
        np.testing.assert_allclose(e2[0], (r_g / norm) ** 2, rtol=1e-7, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(unit, unit, unit, unit, unit, unit, st.floats(-1.0, 1.0))
def test_online_sample_coefficients_equal_the_model(j1, j2, r_u, r_f, g_u, g_f, c):
    """The online filter's plain-float residual coefficients equal the vectorised model's."""
    from armtrack.kinematics.elbow2dof import _sample_coefficients

    j1, j2 = np.asarray(j1) / np.linalg.norm(j1), np.asarray(j2) / np.linalg.norm(j2)
    q_u, q_f = normalize(np.array([0.3, *r_u])), normalize(np.array([-0.6, *r_f]))
    g_u, g_f = 3.0 * np.asarray(g_u), np.asarray(g_f)
    coef, sig, _ = _sample_coefficients(*(v.tolist() for v in (q_u, q_f, g_u, g_f, j1, j2)), c)
    wv = em.world_vectors(q_u[None], q_f[None], g_u[None], g_f[None], j1, j2)
    np.testing.assert_allclose(np.array(coef), em.coefficients(*wv, c)[0], atol=1e-12)
    np.testing.assert_allclose(sig, em.sigmas(g_u[None], g_f[None])[0], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(unit, unit, unit, unit, st.floats(-4.0, 4.0), st.floats(0.0, 1.0))
def test_online_orientation_sigma_equals_the_model(j1, j2, r_u, r_f, delta, twist_std):
    """The online filter's plain-float orientation sigma with an uncertain twist equals the model's, and
    the heading-free bound is never below the sensitivity at any heading."""
    from armtrack.kinematics.elbow2dof import _sample_coefficients

    j1, j2 = np.asarray(j1) / np.linalg.norm(j1), np.asarray(j2) / np.linalg.norm(j2)
    j_twist = np.cross([1.0, 0.0, 0.0], j1)
    q_u, q_f = normalize(np.array([0.3, *r_u])), normalize(np.array([-0.6, *r_f]))
    a_t, q = qrotate(q_u, j_twist)[None], qrotate(q_f, j2)[None]
    sens = em.twist_sensitivity(a_t, q, np.array([delta]))
    g = [0.1, 0.2, 0.3]
    _, sig, tw = _sample_coefficients(
        q_u.tolist(), q_f.tolist(), g, g, j1.tolist(), j2.tolist(), 0.0, j_twist.tolist()
    )
    d = tw[0] * np.cos(delta) + tw[1] * np.sin(delta) + tw[2]  # as the online filter's step
    got = np.sqrt(sig[1] ** 2 + (d * twist_std) ** 2)
    np.testing.assert_allclose(got, em.orientation_sigma(sens, twist_std)[0], rtol=1e-12)
    # the sensitivity is that of r_o to turning j1 about the band's x: a finite difference
    h = 1e-6
    j1_turned = qrotate(quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), h), j1)
    a2 = qrotate(heading_quat(delta), q[0])
    fd = (qrotate(q_u, j1_turned) @ a2 - qrotate(q_u, j1) @ a2) / h
    np.testing.assert_allclose(sens[0], abs(fd), atol=1e-5)
    assert em.twist_sensitivity(a_t, q)[0] >= sens[0] - 1e-12


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000))
def test_heading_cost_is_what_the_smoother_minimises(seed):
    """``heading_cost`` (which the flexion twist's std is read from) is the smoother's objective: at
    the smoother's knots no small step lowers it, and the knots evaluate as the smoother's delta."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 12.0, 0.2)
    true = 0.3 * np.sin(0.4 * t) + 0.05 * t
    coef = rng.normal(size=(len(t), 2, 3))
    coef[..., 2] = -(coef[..., 0] * np.cos(true)[:, None] + coef[..., 1] * np.sin(true)[:, None])
    coef[..., 2] += 0.05 * rng.standard_t(2, size=(len(t), 2))  # noise with outliers (the Huber tail)
    sig = np.full((len(t), 2), 0.05)
    x0 = np.zeros(len(t) // 2 + 2)
    x, delta, _ = em.smooth_heading(t, coef, sig, x0, 0.5, 1.0, iterations=60)
    np.testing.assert_allclose(em.knots_to_samples(t, x, 0.5), delta, atol=1e-12)
    best = em.heading_cost(t, coef, sig, x, 0.5, 1.0)
    for _ in range(5):
        step = 1e-4 * rng.normal(size=len(x))
        assert em.heading_cost(t, coef, sig, x + step, 0.5, 1.0) >= best - 1e-9 * max(best, 1.0)


@given(st.floats(0.0, 1e6), st.floats(0.0, 1e6))
def test_twist_std_falls_with_the_gap_and_is_capped(a, b):
    lo, hi = sorted((a, b))
    assert 0 < em.twist_std_rad(hi) <= em.twist_std_rad(lo) <= em.TWIST_UNIFORM_STD_RAD


def test_twist_std_at_the_searchs_limits():
    assert np.degrees(em.twist_std_rad(9.0)) == pytest.approx(20.0 / 3.0)
    assert em.twist_std_rad(0.0) == em.TWIST_UNIFORM_STD_RAD
    assert em.twist_std_rad(float("nan")) == 0.0  # axes given, not searched: taken as they are


def test_twist_std_tells_a_flexing_elbow_from_one_that_barely_flexes():
    """Neither recording lets the gyroscopes identify the flexion twist (search gap < 9), but
    elbow_flexion bends the elbow 100 deg, which only the right axis keeps at a constant angle to the
    pronation axis: its twist std is ~1 deg; arm_raise bends it 5-25 deg: tens of degrees."""
    found = {}
    for motion, seed in (("elbow_flexion", 0), ("arm_raise", 9)):
        rec, _, qu, qf = _run(motion, seed=seed)
        su, sf = rec.sensors["upper"], rec.sensors["forearm"]
        found[motion] = estimate_elbow_axes_2dof(rec.t, qu, qf, su.gyr_rad_s, sf.gyr_rad_s)
    assert all(a.twist_gap < 9 for a in found.values())
    assert np.degrees(found["elbow_flexion"].twist_std_rad) < 3.0
    assert np.degrees(found["arm_raise"].twist_std_rad) > 15.0


@pytest.mark.parametrize("seed", [9, 12])
def test_online_elbow_that_barely_flexes_stays_within_target(seed):
    """arm_raise bends the elbow only 5-25 deg: the motion never identifies the flexion axis' twist
    (search gap ~0), and with the orientation residual trusted as if the axis were right to 3 deg a
    re-fit's heading went 20-40 deg off (3.03 / 3.84 deg elbow-angle MAE before; 2.11 / 1.43 now)."""
    rec, tr, qu, qf = _run("arm_raise", seed=seed, online=True)
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    corr = OnlineElbowHeadingCorrector(0.02)
    q_on = corr.process(qu, qf, su.gyr_rad_s, sf.gyr_rad_s, su.acc_m_s2, sf.acc_m_s2, t=rec.t)
    assert not corr.axes.excited
    assert _mae_deg(qu, q_on, tr) < 3.0


def _fake_fit(new_quality: float, kept_quality: float, calls: list):
    """A stand-in for ``elbow2dof.fit._fit`` (patched as ``elbow2dof.online._fit``): the first fit
    identifies axes ``A``; later free fits do not identify theirs (``B``) and explain ``new_quality``; a
    fit with axes given explains ``kept_quality``."""
    from armtrack.kinematics.elbow2dof import Elbow2DofAxes

    ex, ey = np.eye(3)[0], np.eye(3)[1]
    a = Elbow2DofAxes(ey, ex, 0.0, 0.6, True, "ok", 15.0)

    def fit(t, q_u, q_f, gyr_u, gyr_f, dt, axes):
        calls.append(axes)
        n = len(t)
        if axes is not None:
            out = Elbow2DofAxes(
                axes.flexion_upper, axes.pronation_forearm, 0.0, kept_quality, True, "ok", 15.0
            )
        elif len(calls) == 1:
            out = a
        else:
            out = Elbow2DofAxes(np.array([0.0, 0.6, 0.8]), ex, 0.0, new_quality, False, "not identified", 1.0)
        return out, np.zeros(n), np.ones(n), (t, np.zeros(n))

    return fit


@pytest.mark.parametrize(("new_q", "kept_q", "keeps"), [(0.98, 0.62, False), (0.90, 0.88, True)])
def test_online_window_that_does_not_identify_axes_keeps_them_unless_they_misfit(
    monkeypatch, new_q, kept_q, keeps
):
    """A re-fit whose window does not identify the axes keeps the ones in use (a rest, no forearm
    rotation) unless those leave far more of the window's relative rate unexplained (squared
    unexplained ratio > KEEP_UNEXPLAINED_RATIO): then the data contradict them."""
    from armtrack.kinematics.elbow2dof import online as E_online

    calls: list = []
    # patched where the online corrector looks it up (the package's re-export is not that name)
    monkeypatch.setattr(E_online, "_fit", _fake_fit(new_q, kept_q, calls))
    corr = E_online.OnlineElbowHeadingCorrector(0.02)
    n = 500  # 10 s of motion at 50 Hz: fits at 1.5, 3 and 6 s
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    w = np.tile([0.0, 0.0, 1.0], (n, 1))
    corr.process(q, q, w, w)
    assert len(calls) >= 3
    assert bool(corr.axes.excited) == keeps
    assert (abs(corr.axes.flexion_upper[1]) == 1.0) == keeps


@given(st.lists(st.booleans(), min_size=1, max_size=40))
def test_alike_twists_fall_into_runs_that_wrap(bits):
    """Runs of alike twist bins: every alike bin in exactly one run, each run consecutive on the
    wrapping grid, no two runs touching."""
    from armtrack.kinematics.elbow2dof import _alike_runs

    alike = np.array(bits, dtype=bool)
    n = len(alike)
    runs = _alike_runs(alike)
    members = [i for run in runs for i in run]
    assert sorted(members) == list(np.flatnonzero(alike))
    for run in runs:
        assert all((b - a) % n == 1 for a, b in itertools.pairwise(run))
    if len(runs) > 1:
        for run in runs:
            assert not alike[(run[0] - 1) % n] and not alike[(run[-1] + 1) % n]
