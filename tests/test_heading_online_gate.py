"""The online corrector's axis-consistency gate: estimated axes are used only once two fits agree."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.quat import qrotate, quat_from_axis_angle
from armtrack.kinematics import heading
from armtrack.kinematics.axis import HingeAxes
from sim_pair import sim_pair
from test_heading_synth import make, rel_error_deg

ARGS = ("q_u", "q_f", "gyr_u", "gyr_f")


def jumping_fits(monkeypatch, deg: float = 30.0) -> list:
    """Make every other axis fit's forearm axis turned ``deg`` about its z (fits that never agree);
    returns the fits as used, in order."""
    real = heading._estimate_axes
    fits: list = []

    def jumping(*a, **k):
        ax = real(*a, **k)
        rot = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.deg2rad(deg) * (len(fits) % 2))
        fits.append(dataclasses.replace(ax, j_forearm=qrotate(rot, ax.j_forearm)))
        return fits[-1]

    monkeypatch.setattr(heading, "_estimate_axes", jumping)
    return fits


@settings(max_examples=25, deadline=None)
@given(
    v=st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1),
    ang=st.floats(0.0, 1.5),
    flip=st.booleans(),
)
def test_axes_angle_is_sign_blind_and_measures_the_rotation(v, ang, flip):
    j = np.array(v) / np.linalg.norm(v)
    perp = np.cross(j, [1.0, 0, 0]) if abs(j[0]) < 0.9 else np.cross(j, [0, 1.0, 0])
    k = qrotate(quat_from_axis_angle(perp / np.linalg.norm(perp), ang), j)
    a = HingeAxes(j, j, 1.0, True, "a")
    b = HingeAxes(-k if flip else k, j, 1.0, True, "b")
    assert abs(heading._axes_angle(a, b) - ang) < 1e-6


def test_fits_that_never_agree_correct_provisionally_with_the_one_that_fits_the_hinge(monkeypatch):
    """Fits that keep jumping by more than the consistency angle never confirm the axes; the
    correction runs provisionally meanwhile (the 6D filters' relative heading starts anywhere, so
    uncorrected is no better a guess), with the newest fit unless it misfits the hinge against the
    axes in use on the same data: here every other fit is turned 30 deg, and the right ones stay."""
    s = make(seed=21, seconds=20.0, dt=0.02)
    fits = jumping_fits(monkeypatch)
    monkeypatch.setattr(heading, "correct_heading_offline", _no_refine(heading.correct_heading_offline))
    corr = heading.OnlineHeadingCorrector(0.02, dof=1)
    q = corr.process(*(getattr(s, n) for n in ARGS))
    assert len(fits) >= 3  # several re-solves happened
    assert corr.initialized and not corr.axes_confirmed
    assert heading._axes_angle(fits[-1], fits[-2]) > np.deg2rad(20.0)  # the premise: they jump
    right = [f for k, f in enumerate(fits) if k % 2 == 0]
    assert min(heading._axes_angle(corr.axes, f) for f in right) < 1e-9  # a right fit is in use
    err = rel_error_deg(s.q_u, q, s.q_u_true, s.q_f_true)
    raw = rel_error_deg(s.q_u, s.q_f, s.q_u_true, s.q_f_true)
    late = s.t > 10
    assert np.mean(err[late]) < 0.5 * np.mean(raw[late])


def test_the_correction_starts_provisionally_at_the_first_excited_fit():
    """A pair whose 6D headings start far apart: the first fit (5 s of motion) starts the correction,
    the second confirms it; the seconds between are corrected, no longer uncorrected."""
    s = make(seed=22, seconds=40.0, dt=0.02)
    corr = heading.OnlineHeadingCorrector(0.02, dof=1)
    states, out = [], []
    for i in range(len(s.t)):
        out.append(corr.update(*(getattr(s, n)[i] for n in ARGS)))
        states.append((corr.initialized, corr.axes_confirmed))
    first = next(i for i, (on, _) in enumerate(states) if on)
    confirmed = next(i for i, (_, ok) in enumerate(states) if ok)
    assert first < confirmed
    assert corr.started_at_s == pytest.approx(s.t[first] - s.t[0], abs=0.021)
    q = np.array(out)
    err = rel_error_deg(s.q_u, q, s.q_u_true, s.q_f_true)
    raw = rel_error_deg(s.q_u, s.q_f, s.q_u_true, s.q_f_true)
    between = slice(first, confirmed)
    assert np.mean(raw[between]) > 20.0  # the premise: uncorrected is far off there
    assert np.mean(err[between]) < 0.5 * np.mean(raw[between])


def test_consistent_axes_start_the_correction_after_the_second_fit():
    s = make(seed=22, seconds=40.0, dt=0.02)
    corr = heading.OnlineHeadingCorrector(0.02, dof=1)
    q = corr.process(*(getattr(s, n) for n in ARGS))
    assert corr.initialized and corr.axes is not None
    err = rel_error_deg(s.q_u, q, s.q_u_true, s.q_f_true)
    assert np.mean(err[s.t > 20]) < 2.0


def _tilted(j: np.ndarray, deg: float) -> np.ndarray:
    """``j`` turned by ``deg`` about an axis perpendicular to it."""
    perp = np.cross(j, [1.0, 0, 0]) if abs(j[0]) < 0.9 else np.cross(j, [0, 1.0, 0])
    return qrotate(quat_from_axis_angle(perp / np.linalg.norm(perp), np.deg2rad(deg)), j)


def test_hinge_misfit_separates_the_joint_axes_from_wrong_ones():
    """Right axes leave the corrected world axes aligned; axes 40 deg off leave them far apart."""
    for seed in (23, 24, 25):
        s = make(seed=seed, seconds=30.0, dt=0.02)
        args = (s.t, s.q_u, s.q_f, s.gyr_u, s.gyr_f)
        right = HingeAxes(s.j_u, s.j_f, 1.0, True, "true")
        hc = heading.correct_heading_offline(*args, axes=right, dof=1, refine_axes=False)
        assert heading.hinge_misfit_rad(s.q_u, hc) < np.deg2rad(1.0)
        wrong = HingeAxes(s.j_u, _tilted(s.j_f, 40.0), 1.0, True, "wrong")
        hc = heading.correct_heading_offline(*args, axes=wrong, dof=1, refine_axes=False)
        assert heading.hinge_misfit_rad(s.q_u, hc) > heading.ONLINE_HINGE_MISFIT_RAD


def test_a_confirmed_refit_that_misfits_the_hinge_does_not_replace_good_axes(monkeypatch):
    """Once started with the joint's axes, later fits that agree with each other but leave the hinge's
    two world axes far apart (an equal-cost wrong minimum of the gyroscope fit) are not used."""
    s = make(seed=26, seconds=40.0, dt=0.02)
    calls = []

    def wrong_later(*a, **k):
        calls.append(1)
        j_f = s.j_f if len(calls) <= 3 else _tilted(s.j_f, 40.0)
        return HingeAxes(s.j_u, j_f, 0.9, True, "fit")

    monkeypatch.setattr(heading, "_estimate_axes", wrong_later)
    monkeypatch.setattr(heading, "correct_heading_offline", _no_refine(heading.correct_heading_offline))
    corr = heading.OnlineHeadingCorrector(0.02, dof=1)
    q = corr.process(*(getattr(s, n) for n in ARGS))
    assert len(calls) >= 8 and corr.initialized
    assert np.rad2deg(heading._axes_angle(corr.axes, HingeAxes(s.j_u, s.j_f, 1.0, True, ""))) < 1.0
    err = rel_error_deg(s.q_u, q, s.q_u_true, s.q_f_true)
    assert np.mean(err[s.t > 10]) < 2.0


def _no_refine(fn):
    """The offline correction with the axes kept as given (so a test's wrong axes stay wrong)."""

    def run(*a, **k):
        k["refine_axes"] = False
        return fn(*a, **k)

    return run


def test_an_unconfirmed_refit_keeps_the_axes_in_use(monkeypatch):
    """Once started, a re-fit that does not agree with the one before it (fits jumping between
    minima) does not replace the axes; the heading is re-solved with the axes in use."""
    s = make(seed=27, seconds=40.0, dt=0.02)
    calls = []

    def jumping_later(*a, **k):
        calls.append(1)
        j_f = s.j_f if len(calls) <= 3 or len(calls) % 2 else _tilted(s.j_f, 30.0)
        return HingeAxes(s.j_u, j_f, 0.9, True, "fit")

    monkeypatch.setattr(heading, "_estimate_axes", jumping_later)
    corr = heading.OnlineHeadingCorrector(0.02, dof=1)
    q = corr.process(*(getattr(s, n) for n in ARGS))
    assert len(calls) >= 8  # re-fits jumped several times after the start
    assert corr.initialized
    assert np.rad2deg(heading._axes_angle(corr.axes, HingeAxes(s.j_u, s.j_f, 1.0, True, ""))) < 3.0
    err = rel_error_deg(s.q_u, q, s.q_u_true, s.q_f_true)
    assert np.mean(err[s.t > 10]) < 2.0


@pytest.mark.parametrize("motion", ["reach_forward", "random"])
def test_the_hinge_filter_starts_from_the_joint_centre_before_its_first_axis_fit(motion):
    """Before any axis fit is excited (5 s of motion), the joint centre's specific force, seen from
    both sensors, gives the heading: the filter starts from it, provisionally, and is right (an early
    axis fit may have started it before, :func:`test_heading_early_start`: the joint centre replaces it)."""
    sp = sim_pair(motion, 12.0, seed=0)
    rec, args, delta_true = sp.rec, sp.args, sp.delta_true
    corr = heading.OnlineHeadingCorrector(rec.dt_s, dof=1)
    first_fit, start, errs = None, None, []
    for i, row in enumerate(zip(*args, strict=True)):
        corr.update(*row)
        if corr.from_joint_centre and start is None:
            start = i
            assert corr.started_from_joint_centre and corr.provisional
        scheduled_fit = corr.axes is not None and not corr.from_early_fit
        if (scheduled_fit or corr.hinge_rejections) and first_fit is None:
            first_fit = i  # the first excited fit (on a pronating arm it may misfit: the joint centre stays)
        if corr.from_joint_centre:
            errs.append(abs(float(heading.hm.wrap(corr.delta_rad - delta_true[i]))))
    assert start is not None and first_fit is not None and start < first_fit
    assert np.rad2deg(max(errs)) < 10.0, f"{motion}: {np.rad2deg(max(errs)):.1f} deg"


def test_no_joint_centre_start_without_accelerometers_or_with_given_axes():
    sp = sim_pair("reach_forward", 8.0, seed=2)
    rec, args = sp.rec, sp.args
    bare = heading.OnlineHeadingCorrector(rec.dt_s, dof=1)
    bare.process(*args[:4])
    assert not bare.started_from_joint_centre
    given = heading.OnlineHeadingCorrector(
        rec.dt_s, dof=1, axes=HingeAxes(np.eye(3)[2], np.eye(3)[2], 1.0, True, "")
    )
    given.process(*args)
    assert not given.started_from_joint_centre


def _first_fit_tilted(monkeypatch, deg: float) -> list:
    """Make the first excited axis fit's forearm axis ``deg`` off (later fits as estimated); no early
    fits (``EARLY_START_S``: they too are axis fits; the tests here are about the scheduled ones)."""
    monkeypatch.setattr(heading, "EARLY_START_S", ())
    real = heading._estimate_axes
    fits: list = []

    def first_wrong(*a, **k):
        ax = real(*a, **k)
        fits.append(ax)
        return dataclasses.replace(ax, j_forearm=_tilted(ax.j_forearm, deg)) if len(fits) == 1 else ax

    monkeypatch.setattr(heading, "_estimate_axes", first_wrong)
    return fits


def _at_first_fit(sp, corr, fits) -> tuple[bool, float]:
    """Run ``corr`` until the first fit; ``(still from the joint centre, heading error deg)`` then."""
    for i, row in enumerate(zip(*sp.args, strict=True)):
        corr.update(*row)
        if fits:
            err = abs(float(heading.hm.wrap(corr.delta_rad - sp.delta_true[i])))
            return corr.from_joint_centre, float(np.rad2deg(err))
    raise AssertionError("no axis fit")


def test_an_unconfirmed_fit_far_from_the_joint_centres_heading_does_not_replace_it(monkeypatch):
    """Started from the joint centre, a first fit whose heading lies far from the joint centre's is
    not yet determined by the data: the joint centre's heading stays until a fit agrees or two fits
    agree with each other (off, the first fit takes over and is 8+ deg off)."""
    sp = sim_pair("reach_forward", 14.0, seed=0)
    fits = _first_fit_tilted(monkeypatch, 25.0)
    kept, err = _at_first_fit(sp, heading.OnlineHeadingCorrector(sp.rec.dt_s, dof=1), fits)
    assert kept and err < 2.0, (kept, err)
    fits.clear()
    monkeypatch.setattr(heading, "JC_UNTIL_CONFIRMED", False)
    kept, err = _at_first_fit(sp, heading.OnlineHeadingCorrector(sp.rec.dt_s, dof=1), fits)
    assert not kept and err > 8.0, (kept, err)  # the premise: that fit's heading is wrong


def test_an_unconfirmed_fit_that_agrees_with_the_joint_centre_is_taken(monkeypatch):
    """Where the first fit's heading agrees with the joint centre's, the fit takes over at once."""
    sp = sim_pair("reach_forward", 14.0, seed=1)
    fits = _first_fit_tilted(monkeypatch, 25.0)  # here the tilt leaves the fit's heading near the truth's
    corr = heading.OnlineHeadingCorrector(sp.rec.dt_s, dof=1)
    kept, err = _at_first_fit(sp, corr, fits)
    assert corr.started_from_joint_centre and not kept and err < 2.0, (kept, err)
