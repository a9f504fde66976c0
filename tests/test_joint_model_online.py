"""The online elbow-or-hinge choice (``process --online``'s default heading correction)."""

from __future__ import annotations

import numpy as np
import pytest

from armtrack.core.quat import qconj, qmult, turn_heading
from armtrack.kinematics.elbow2dof import OnlineElbowHeadingCorrector
from armtrack.kinematics.elbow_range import LeastFlexionHeading
from armtrack.kinematics.joint_model import PARALLEL_AXES_COS, OnlineElbowOrHingeCorrector, axes_parallel
from armtrack.pipeline.process import online_model_note, process_recording
from armtrack.sources.simulator import simulate
from test_heading_synth import make, rel_error_deg


def test_a_hinge_with_non_myo_axes_is_corrected_by_the_hinge_filter():
    """Hinge data with a random axis (no Myo-like mounting): the 2-DoF filter's band priors do not
    hold and it is far off; the choice takes the hinge within seconds of its start and removes the
    drift."""
    s = make(seed=3, seconds=60.0, dt=0.02, dof=1)
    corr = OnlineElbowOrHingeCorrector(0.02)
    q_c = corr.process(s.q_u, s.q_f, s.gyr_u, s.gyr_f, t=s.t)
    q_e = OnlineElbowHeadingCorrector(0.02).process(s.q_u, s.q_f, s.gyr_u, s.gyr_f, t=s.t)
    late = s.t > 30
    err = np.mean(rel_error_deg(s.q_u, q_c, s.q_u_true, s.q_f_true)[late])
    err_elbow = np.mean(rel_error_deg(s.q_u, q_e, s.q_u_true, s.q_f_true)[late])
    assert err < 2.0 < 10.0 < err_elbow
    assert corr.model == "hinge"
    assert corr.model_s["hinge"] > 0.8 * s.t[-1]
    assert corr.switches[-1][1] == "hinge" and corr.switches[-1][0] < 15.0
    assert corr.initialized and corr.started_at_s is not None and corr.started_at_s < 6.0


def test_a_2dof_output_that_fails_its_own_model_is_not_used_before_the_hinge_starts():
    """A hinge with random axes: the 2-DoF filter starts seconds before the hinge filter, on band
    priors that do not hold, and its re-fits do not explain the motion they were fitted on within
    its noise model: until the hinge filter starts the output is uncorrected, and says so (before:
    the 2-DoF filter's, 72 deg off). Uncorrected carries the start heading (the least-flexion
    guess), held from the elbow's first fit, except while that fit puts both axes on one line (a
    hinge, which no Myo arm gives): then the 6D heading itself."""
    s = make(seed=4, seconds=12.0, dt=0.02, dof=1)
    corr = OnlineElbowOrHingeCorrector(0.02)
    out, hinge_fit = [], []
    for row in zip(s.q_u, s.q_f, s.gyr_u, s.gyr_f, strict=True):
        out.append(corr.update(*row))
        hinge_fit.append(corr.elbow.axes is not None and axes_parallel(corr.elbow.axes))
    out, hinge_fit = np.array(out), np.array(hinge_fit)
    started_e, started_h = corr.elbow.started_at_s, corr.hinge.started_at_s
    assert started_e is not None and started_h is not None and started_e + 2.0 < started_h
    before = s.t < s.t[0] + started_h
    turn = qmult(out[before], qconj(s.q_f[before]))  # a turn about the vertical only
    np.testing.assert_allclose(turn[:, 1:3], 0.0, atol=1e-12)
    held = before & (s.t > s.t[0] + started_e + 0.1)  # the start heading is held from the first fit
    guess = held & ~hinge_fit
    assert (held & hinge_fit).any()  # this seed's fits put both axes on one line before the hinge starts
    np.testing.assert_allclose(
        out[guess], turn_heading(s.q_f[guess], corr.elbow.start_heading_rad), atol=1e-12
    )
    np.testing.assert_allclose(out[held & hinge_fit], s.q_f[held & hinge_fit], atol=1e-12)
    assert corr.started_at_s == pytest.approx(started_h) and corr.model_s["elbow"] == 0.0
    assert corr.switches[0][1] == "hinge" and corr.elbow.fit_residual > 1.0


def test_a_2dof_output_that_fits_its_model_is_used_before_the_hinge_starts():
    """A simulated Myo arm (flexion, little upper-arm motion): the hinge filter never starts, and the
    2-DoF output, whose re-fits explain their motion, is used throughout."""
    rec, truth = simulate("elbow_flexion", 30.0, seed=1)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    cols = process_recording(rec, online=True).columns
    err = np.abs(cols["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    assert np.mean(err[rec.t > 10.0]) < 1.5
    from armtrack.pipeline.process import _orientations

    quats, _ = _orientations(rec, "default", True, "vqf")
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    corr = OnlineElbowOrHingeCorrector(rec.dt_s)
    corr.process(quats["upper"], quats["forearm"], su.gyr_rad_s, sf.gyr_rad_s, su.acc_m_s2, sf.acc_m_s2)
    assert not corr.hinge.initialized and corr.model == "elbow" and corr.model_s["hinge"] == 0.0


def test_a_started_correction_is_not_withdrawn_before_the_first_comparison():
    """A hinge with random axes whose first 2-DoF re-fit passes its check and a later one (before the
    hinge filter starts) does not: the output stays corrected (before: uncorrected again for 2.5 s,
    while the note said the correction had started). Seed 10: the premise holds (a later re-fit's
    residual 3.5), as it did for seed 6 before the twist prior took the least-flexion heading and for
    seed 19 before a 2-DoF fit with parallel axes was no longer used (round 16)."""
    s = make(seed=10, seconds=12.0, dt=0.02, dof=1)
    corr = OnlineElbowOrHingeCorrector(0.02)
    on, fits = [], []
    for row in zip(s.q_u, s.q_f, s.gyr_u, s.gyr_f, strict=True):
        corr.update(*row)
        on.append(corr.initialized)
        fits.append(corr.elbow.fit_residual)
    start = int(np.argmax(on))
    assert corr.started_at_s is not None and all(on[start:])
    before_hinge = round((corr.hinge.started_at_s or 0.0) / 0.02)
    assert max(f for f in fits[start:before_hinge] if np.isfinite(f)) > 1.0  # a later re-fit failed it


def test_a_later_re_fit_that_fails_its_own_model_holds_the_heading_before_the_first_comparison():
    """The same hinge (seed 10): its later re-fit fails its check (residual > 1) before the hinge
    filter starts, and the output holds the heading it had, while the 2-DoF filter itself moves to
    that re-fit's heading; a passing re-fit or the first comparison ends the hold. Before the hold,
    the output followed the failing fit (seconds 1-10: 31.2 deg; held: 18.7)."""
    s = make(seed=10, seconds=12.0, dt=0.02, dof=1)
    corr = OnlineElbowOrHingeCorrector(0.02)
    rows = []
    for row in zip(s.q_u, s.q_f, s.gyr_u, s.gyr_f, strict=True):
        before = corr.delta_rad
        corr.update(*row)
        rows.append(
            (before, corr.delta_rad, corr.elbow.delta_rad, corr.heading_held, corr.elbow.fit_residual)
        )
    held = [r for r in rows if r[3]]
    assert held and corr.held_s == pytest.approx(0.02 * len(held))
    start = rows.index(held[0])
    assert held[0][1] == held[0][0]  # the heading in use before the failing re-fit
    assert all(r[1] == held[0][1] for r in held)  # held, not drifting with the 2-DoF filter
    assert all(r[4] > 1.0 for r in held)  # only while the latest re-fit fails its check
    assert max(abs(r[2] - r[1]) for r in held) > np.deg2rad(5.0)  # the 2-DoF filter moved away
    assert not rows[start - 1][3] and corr.initialized
    assert not any(r[3] for r in rows[start + len(held) :])  # one span, ended


def test_process_online_notes_the_held_heading(monkeypatch):
    from armtrack.pipeline import process as process_module
    from armtrack.pipeline.process import online_held_note

    note = online_held_note(2.54)
    assert note.startswith("online heading correction: for 2.5 s the heading was held")
    assert "did not explain the motion it was fitted on" in note

    class Held(OnlineElbowOrHingeCorrector):
        def process(self, *a, **k):
            out = super().process(*a, **k)
            self.held_s = 2.54
            return out

    rec, _ = simulate("drinking", 12.0, seed=0)
    monkeypatch.setattr(process_module, "OnlineElbowOrHingeCorrector", Held)
    notes = process_recording(rec, online=True).notes
    assert note in notes
    assert note not in process_recording(rec).notes  # offline holds nothing


def test_the_live_status_says_the_heading_is_held():
    from armtrack.pipeline.live_heading import BackgroundHeadingCorrector

    bg = BackgroundHeadingCorrector(0.02)
    try:
        bg.initialized = True
        bg.corrector.model = "elbow"
        bg.corrector._held = 0.3
        assert bg.corrector.heading_held
        assert bg.status.startswith("elbow heading: held where it was")
        bg.corrector._held = None
        assert not bg.status.startswith("elbow heading: held")
    finally:
        bg.close()


def test_a_myo_arm_with_pronation_keeps_the_2dof_filter_exactly():
    """Simulated Myo bands, drinking (flexion with pronation): the 2-DoF model explains the motion far
    better, so the output is the 2-DoF filter's, sample for sample."""
    from armtrack.pipeline.process import _orientations

    rec, _ = simulate("drinking", 40.0, seed=1)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    quats, _ = _orientations(rec, "default", True, "vqf")
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    args = (quats["upper"], quats["forearm"], su.gyr_rad_s, sf.gyr_rad_s, su.acc_m_s2, sf.acc_m_s2)
    corr = OnlineElbowOrHingeCorrector(rec.dt_s)
    q_c = corr.process(*args, t=rec.t)
    q_e = OnlineElbowHeadingCorrector(rec.dt_s).process(*args, t=rec.t)
    assert corr.model_s["hinge"] == 0.0 and corr.model == "elbow"
    np.testing.assert_allclose(q_c, q_e, atol=1e-12)
    assert corr.started_at_s == corr.elbow.started_at_s
    assert corr.elbow.fit_residual < 0.1  # its re-fits explain the motion (the model holds)
    res = process_recording(rec, online=True)
    assert res.meta["heading_correction"] == "elbow"
    assert not any("hinge model was used" in n for n in res.notes), res.notes


def _start_heading_output(s, rows):
    """The forearm turned by the least-flexion start heading of the rows so far, for ``rows``
    (a prefix of the recording)."""
    start, out = LeastFlexionHeading(), []
    for q_u, q_f in zip(s.q_u[rows], s.q_f[rows], strict=True):
        start.update(q_u, q_f)
        out.append(turn_heading(q_f[None], start.heading_rad)[0])
    return np.array(out)


def test_before_either_filter_starts_the_output_is_the_least_flexion_start_heading():
    """No correction yet: the forearm's 6D heading turned only so that the elbow bends least (the 6D
    headings' difference is wherever the filters started), with no claim of a correction."""
    s = make(seed=1, seconds=2.0, dt=0.02, dof=1)
    still = np.zeros_like(s.gyr_u)
    corr = OnlineElbowOrHingeCorrector(0.02)
    q = corr.process(s.q_u, s.q_f, still, still)
    np.testing.assert_allclose(q, _start_heading_output(s, slice(None)), atol=1e-12)
    assert not corr.initialized and corr.model is None and corr.started_at_s is None


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="dt_s"):
        OnlineElbowOrHingeCorrector(0.0)
    corr = OnlineElbowOrHingeCorrector(0.02)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (5, 1))
    w = np.zeros((5, 3))
    w[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"gyr_forearm.*sample 2"):
        corr.process(q, q, np.zeros((5, 3)), w)
    with pytest.raises(ValueError, match="t must have shape"):
        corr.process(q, q, np.zeros((5, 3)), np.zeros((5, 3)), t=np.arange(4.0))


def test_the_note_says_how_much_and_from_when():
    note = online_model_note({"elbow": 10.0, "hinge": 30.0}, [(1.5, "elbow"), (7.0, "hinge")])
    assert "75%" in note and "from 7 s" in note and "hinge model was used" in note
    assert "2-DoF fit did not explain its own motion" in note


def test_the_live_corrector_uses_the_choice():
    from armtrack.pipeline.live_heading import BackgroundHeadingCorrector

    bg = BackgroundHeadingCorrector(0.02)
    try:
        assert isinstance(bg.corrector, OnlineElbowOrHingeCorrector)
        bg.corrector.model = "hinge"
        bg.initialized = True
        bg.corrector.hinge.initialized = True
        bg.corrector.hinge.axes_confirmed = False
        assert bg.corrector.provisional and "corrected provisionally" in bg.status
        bg.corrector.hinge.axes_confirmed = True
        assert "hinge model" in bg.status
    finally:
        bg.close()


@pytest.mark.parametrize("which", ["hinge", "elbow", "choice"])
def test_every_online_stage_checks_its_arrays_the_same_way(which):
    """The three causal correctors share one array runner (kinematics.online_stage)."""
    from armtrack.kinematics.heading import OnlineHeadingCorrector

    stage = {
        "hinge": lambda: OnlineHeadingCorrector(0.02, dof=1),
        "elbow": lambda: OnlineElbowHeadingCorrector(0.02),
        "choice": lambda: OnlineElbowOrHingeCorrector(0.02),
    }[which]()
    q = np.tile([1.0, 0.0, 0.0, 0.0], (5, 1))
    w = np.zeros((5, 3))
    with pytest.raises(ValueError, match=r"t must have shape \(5,\)"):
        stage.process(q, q, w, w, t=np.arange(4.0))
    with pytest.raises(ValueError, match=r"t must increase strictly \(sample 3\)"):
        stage.process(q, q, w, w, t=np.array([0.0, 0.02, 0.04, 0.04, 0.08]))
    with pytest.raises(ValueError, match="q_world_from_forearm must have shape"):
        stage.process(q, q[:, :3], w, w)
    g = np.tile([0.0, 0.0, 9.81], (5, 1))
    bad = g.copy()
    bad[3, 0] = np.inf
    with pytest.raises(ValueError, match="acc_forearm has non-finite values at sample 3"):
        stage.process(q, q, w, w, g, bad)
    np.testing.assert_allclose(stage.process(q, q, w, w, t=np.arange(5.0) * 0.02), q)


@pytest.mark.parametrize("which", ["hinge", "elbow", "choice"])
def test_a_bad_sample_fed_to_update_is_refused_and_leaves_no_trace(which):
    """``update`` (the live path, no array check before it) refuses a non-finite sample or period
    before touching any state, naming the input and the sample; the stage then goes on exactly as if
    that sample had not come (before: a NaN in the hinge filter's history broke its later re-fits)."""
    from armtrack.kinematics.heading import OnlineHeadingCorrector

    def stage():
        return {
            "hinge": lambda: OnlineHeadingCorrector(0.02, dof=1),
            "elbow": lambda: OnlineElbowHeadingCorrector(0.02),
            "choice": lambda: OnlineElbowOrHingeCorrector(0.02),
        }[which]()

    s = make(seed=2, seconds=12.0, dt=0.02, dof=1)
    rows = list(zip(s.q_u, s.q_f, s.gyr_u, s.gyr_f, strict=True))
    clean, faulty = stage(), stage()
    expected = [clean.update(*r) for r in rows]
    got = []
    for i, r in enumerate(rows):
        if i == 300:
            bad = r[2].copy()
            bad[1] = np.nan
            with pytest.raises(ValueError, match=r"gyr_upper at sample 300 has non-finite values"):
                faulty.update(r[0], r[1], bad, r[3])
            with pytest.raises(ValueError, match=r"acc_forearm at sample 300 must have shape \(3,\)"):
                faulty.update(*r, np.zeros(3), np.zeros(2))
            with pytest.raises(ValueError, match="dt_s at sample 300 must be positive"):
                faulty.update(*r, None, None, 0.0)
        got.append(faulty.update(*r))
    assert clean.initialized
    np.testing.assert_array_equal(np.array(got), np.array(expected))


def test_the_online_choice_takes_the_hinge_when_the_2dof_axes_are_parallel():
    """The hinge of ``test_joint_model.PARALLEL_R0``: the online 2-DoF filter's axes end up parallel,
    and its residual alone made the choice switch back and forth (before: 5.7 deg over 10-60 s, four
    switches); with parallel 2-DoF axes the choice is the hinge, once, and (round 16) the 2-DoF
    output, a hinge written with two axes whose heading its constraint does not observe, is not used
    before the hinge filter starts."""
    from test_joint_model import PARALLEL_R0

    s = make(seed=1, seconds=60.0, dt=0.02, dof=1, upper_amp=0.3, j_u=np.array([0.0, 1, 0]), r0=PARALLEL_R0)
    c = OnlineElbowOrHingeCorrector(0.02)
    q = c.process(s.q_u, s.q_f, s.gyr_u, s.gyr_f, t=s.t)
    err = rel_error_deg(s.q_u, q, s.q_u_true, s.q_f_true)
    assert abs(c.elbow.axes.carrying_cos) > PARALLEL_AXES_COS
    assert [m for _, m in c.switches] == ["hinge"] and c.switches[0][0] < 7.0
    assert np.mean(err[s.t > 10]) < 2.0


def test_the_hinge_does_not_overturn_a_2dof_heading_that_explains_the_motion():
    """Simulated report motion (planar, no pronation): the hinge explains it as well as the 2-DoF
    model, and its horizontal axis also fits the heading half a turn away, which its sign test took
    here. The choice does not take the hinge while its heading is on the far side of the 2-DoF
    filter's (ONLINE_MIRROR_GAP_RAD), as offline (before: the mirror for 43 of 60 s, elbow angle 71
    deg off; now 2.4)."""
    rec, truth = simulate("report_planar", 60.0, seed=18)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    res = process_recording(rec, online=True)
    err = np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    assert np.mean(err) < 3.0


def _online_elbow_choice(motion: str, seconds: float, seed: int) -> OnlineElbowOrHingeCorrector:
    """The online elbow-or-hinge corrector run over a simulated ``motion`` (6D VQF, no onboard yaw)."""
    from armtrack.estimation.vqf_estimator import VqfEstimator

    rec, _ = simulate(motion, seconds, seed=seed)
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    q_u, q_f = (VqfEstimator(rec.dt_s).process(s.acc_m_s2, s.gyr_rad_s, None, rec.t) for s in (su, sf))
    corr = OnlineElbowOrHingeCorrector(rec.dt_s)
    corr.process(q_u, q_f, su.gyr_rad_s, sf.gyr_rad_s, su.acc_m_s2, sf.acc_m_s2, t=rec.t)
    return corr


def test_the_choice_counts_the_seconds_it_corrected_with_axes_the_motion_had_not_identified():
    """Elbow flexion with the upper arm hanging still never identifies the flexion axis' twist: all
    of the corrected output rests on the fit's heading prior, and the corrector says so; motion that
    moves the upper arm identifies the axes within seconds and the count stops there."""
    hanging = _online_elbow_choice("elbow_flexion", 20.0, 0)
    assert hanging.model == "elbow" and hanging.axes_identified is False
    assert hanging.unidentified_s == pytest.approx(sum(hanging.model_s.values()))
    assert "did not identify the flexion axis" in hanging.unidentified_message
    moving = _online_elbow_choice("random", 30.0, 0)
    assert moving.axes_identified is True
    assert 0 <= moving.unidentified_s < 0.5 * sum(moving.model_s.values())
    assert OnlineElbowOrHingeCorrector(0.02).axes_identified is None  # nothing corrected yet


def test_process_online_notes_the_rows_corrected_with_unidentified_axes():
    rec, _ = simulate("elbow_flexion", 20.0, seed=0)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None
    notes = process_recording(rec, online=True).notes
    (note,) = [n for n in notes if "had not identified the elbow's axes" in n]
    assert note.startswith("online heading correction: for ")
    assert "did not identify the flexion axis" in note and "bends the elbow least" in note
    assert not [n for n in process_recording(rec).notes if "had not identified" in n]  # offline: its own
