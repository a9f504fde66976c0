"""armtrack's heading correction on real recordings with optical truth (skips without ../shared/data)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"
pytestmark = [
    pytest.mark.realdata,
    pytest.mark.skipif(
        not (DATA / "diodem" / "trial1" / "omc.csv").is_file(), reason="../shared/data absent"
    ),
]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


@pytest.fixture(scope="module")
def rigid():
    from bench.accuracy import data

    return data.load_diodem(True)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_diodem_rigid_offline_beats_uncorrected_vqf_by_far(rigid, k):
    from bench.accuracy import anchors, metrics

    tr = rigid[k]
    q_u0, q_f0 = anchors.vqf_pair(tr)
    base = metrics.relative_error_deg(tr.t, q_u0, q_f0, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    q_u, q_f = anchors.armtrack_offline(tr)
    err = metrics.relative_error_deg(tr.t, q_u, q_f, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    assert err < 0.5 * base
    assert err < 3.0, f"{tr.name}: {err:.2f} deg"


@pytest.fixture(scope="module")
def foam():
    from bench.accuracy import data

    return data.load_diodem(False)


@pytest.mark.parametrize("mounting", ["rigid", "foam"])
def test_a_ball_joint_online_takes_the_joint_centres_heading_where_the_hinge_misfits(mounting):
    """DIODEM seg1-seg2, a ball joint: no hinge or elbow model holds. The online default's hinge re-fits
    misfit and put the heading 80-150 deg off (36.0 / 99.9 deg over the run, uncorrected VQF 26.9 /
    15.5); the joint centre rejects them and the heading is its alone (1.69 / 10.94)."""
    from bench.accuracy import anchors, data, metrics

    tr = data.load_diodem(mounting == "rigid", pairs=data.DIODEM_OTHER_PAIRS)[0]
    assert tr.name.endswith("s1-s2")
    q_u0, q_f0 = anchors.vqf_pair(tr)
    base = metrics.relative_error_deg(tr.t, q_u0, q_f0, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    q_u, q_f = anchors.armtrack_online_default(tr)
    err = metrics.relative_error_deg(tr.t, q_u, q_f, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    assert err < 0.8 * base, f"{tr.name}: online {err:.2f} vs uncorrected {base:.2f} deg"
    if mounting == "rigid":
        assert err < 3.0, f"{tr.name}: {err:.2f} deg"


@pytest.mark.parametrize("k", [0, 2])
def test_diodem_online_never_worse_than_uncorrected(rigid, foam, k):
    """The online filter's former failures (rigid s2-s3, foam s4-s5 near-vertical axis): now far better."""
    from bench.accuracy import anchors, metrics

    tr = rigid[k] if k == 0 else foam[k]
    q_u0, q_f0 = anchors.vqf_pair(tr)
    base = metrics.relative_error_deg(tr.t, q_u0, q_f0, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    q_u, q_f = anchors.armtrack_online(tr)
    err = metrics.relative_error_deg(tr.t, q_u, q_f, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    assert err < 0.6 * base, f"{tr.name}: online {err:.2f} vs uncorrected {base:.2f} deg"


def test_diodem_sync_offset_is_a_fraction_of_a_frame():
    from bench.accuracy import data

    for rigid_ in (True, False):
        off = float(data.load_diodem(rigid_)[0].meta["sync_offset_ms"])
        assert 0.0 < off < 40.0  # optical ahead of the IMUs by less than one 30 Hz frame


@pytest.mark.parametrize("k", [0, 1, 2])
def test_hinge_projection_never_hurts_offline(foam, k):
    """The projection (gated) leaves the heading-corrected error unchanged or lowers it (foam mounts)."""
    from bench.accuracy import anchors, metrics

    tr = foam[k]
    errs = []
    for project in (False, True):
        q_u, q_f = anchors.armtrack_offline(tr, project=project)
        errs.append(metrics.relative_error_deg(tr.t, q_u, q_f, tr.q_true_upper, tr.q_true_forearm, tr.valid))
    assert errs[1] <= errs[0] + 0.02, f"{tr.name}: projected {errs[1]:.2f} vs heading only {errs[0]:.2f} deg"


def test_diodem_alignment_follows_the_estimators_sample_convention():
    """Read as the estimators read it (rate over the step ending at t_k) the truth is dt/2 later."""
    from bench.accuracy import data

    inst = float(data.load_diodem(True, interval_convention=False)[0].meta["sync_offset_ms"])
    interval = float(data.load_diodem(True)[0].meta["sync_offset_ms"])
    assert interval - inst == pytest.approx(0.5e3 / data.DIODEM_RATE_HZ, abs=1.0)


def test_process_default_path_is_sane_on_hinges():
    """``armtrack process``'s default heading path (2-DoF elbow, or the hinge where the 2-DoF axes are
    explains the motion better) on the hinge recordings: never the 41 deg of the 2-DoF alone on
    OpenAXES circle-150 (measured 0.6-2.2 deg; the 1-DoF path, ``--joint hinge``, is the method for
    hinges)."""
    from bench.accuracy import anchors, data, metrics

    for tr in data.load_diodem(True) + data.load_openaxes():
        f = metrics.relative_error_deg if tr.metric == "relative" else metrics.joint_angle_error_deg
        err = f(tr.t, *anchors.armtrack_process_default(tr), tr.q_true_upper, tr.q_true_forearm, tr.valid)
        assert err < 3.0, f"{tr.name}: {err:.2f} deg ({tr.meta['process_default_model']})"


@pytest.mark.skipif(not (DATA / "openaxes").is_dir(), reason="../shared/data/openaxes absent")
@pytest.mark.parametrize("run", ["circle-100", "circle-150"])
def test_openaxes_online_keeps_a_horizontal_axis_sign(run):
    """OpenAXES's hinge axis is horizontal and the robot turns the pair mostly about the vertical, the
    case where the rates alone hardly tell the axis sign. With each accelerometer read in its
    gyroscope's frame (a ~2 deg change of the data) the online filter took the mirror heading at a
    re-solve (5.9 / 92.8 deg) until the joint centre's acceleration joined the sign test."""
    from bench.accuracy import anchors, data, metrics
    from bench.accuracy.sensor_frames import acc_in_gyro_frame

    tr = acc_in_gyro_frame(next(t for t in data.load_openaxes() if t.name.endswith(run)))
    q_u, q_f = anchors.armtrack_online(tr)
    err = metrics.joint_angle_error_deg(tr.t, q_u, q_f, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    assert err < 1.0, f"{tr.name}: online {err:.2f} deg"


def test_a_rigid_hinge_played_backwards_stays_on_the_hinge_filter_online(rigid):
    """DIODEM rigid s2-s3 played backwards (a motion no filter was started on): the online choice's
    residual comparison used to sit at the hinge's own expectation and took the 2-DoF filter for 12 s
    (1.98 deg, the hinge filter alone 1.27); the test against the noise keeps the hinge."""
    from bench.accuracy import anchors, metrics, variants

    from armtrack.kinematics.joint_model import OnlineElbowOrHingeCorrector

    tr = variants.time_reversed(rigid[0])
    q_u, q_f = anchors.vqf_pair(tr)
    corr = OnlineElbowOrHingeCorrector(tr.dt)
    q_c = corr.process(q_u, q_f, tr.upper.gyr, tr.forearm.gyr, tr.upper.acc, tr.forearm.acc, t=tr.t)
    err = metrics.relative_error_deg(tr.t, q_u, q_c, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    assert corr.model_s["elbow"] < 2.0 and corr.model_s["hinge"] > 50.0
    assert err < 1.4, f"{tr.name}: online default {err:.2f} deg"


def test_a_hinge_whose_axes_are_never_identified_keeps_its_6d_heading_online():
    """OpenAXES circle-100 played backwards: the hinge filter never starts (its axes are never
    identified: information 0.003-0.007 rad/s), and the 2-DoF filter's fits put both axes on the
    hinge's line with the forearm band's x on it, so its heading, the least-flexion guess, was 35 deg
    off; the online default now stays uncorrected, the 6D heading, as `--joint hinge` does. (That
    heading is right on this rig, whose two IMUs start alike.) Since round 19 the hinge filter starts
    from the joint centre's acceleration, which needs no axes, and its heading is as good."""
    from bench.accuracy import anchors, data, metrics, variants

    from armtrack.kinematics.joint_model import OnlineElbowOrHingeCorrector

    tr = variants.time_reversed(next(t for t in data.load_openaxes() if t.name.endswith("circle-100")))
    q_u, q_f = anchors.vqf_pair(tr)
    corr = OnlineElbowOrHingeCorrector(tr.dt)
    q_c = corr.process(q_u, q_f, tr.upper.gyr, tr.forearm.gyr, tr.upper.acc, tr.forearm.acc, t=tr.t)
    err = metrics.joint_angle_error_deg(tr.t, q_u, q_c, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    base = metrics.joint_angle_error_deg(tr.t, q_u, q_f, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    # never the 2-DoF output; since round 19 the hinge filter's joint-centre start corrects it (its
    # axes still never identified), within 0.02 deg of the 6D heading here (1.20 against 1.18)
    assert corr.model_s["elbow"] == 0.0 and corr.hinge.axes is None
    assert corr.started_from_joint_centre and corr.from_joint_centre
    assert err < 1.5 and abs(err - base) < 0.1


@pytest.mark.skipif(not (DATA / "openaxes").is_dir(), reason="../shared/data/openaxes absent")
def test_a_parallel_2dof_fit_gives_way_to_a_hinge_that_fits_even_with_unidentified_axes():
    """OpenAXES circle-100 from 15 s (and remounted: the IMUs turned on their segments): the 2-DoF fit
    puts both axes on one line, the hinge's own axes are not identified (information 0.003), and its
    relative rate fits as well; the 2-DoF heading, the least-flexion guess with the pronation axis
    along the forearm band's x, was 38 deg off. The hinge is taken (2.4 deg; remounted alike, the
    rotation-angle metric's one invariance)."""
    from bench.accuracy import anchors, data, metrics, variants

    from armtrack.kinematics.joint_model import correct_heading_elbow_or_hinge

    base = variants.late_start(next(t for t in data.load_openaxes() if t.name.endswith("circle-100")), 15.0)
    for tr in (base, variants.remounted(base, 0)):
        q_u, q_f = anchors.offline_pair(tr)
        r = correct_heading_elbow_or_hinge(
            tr.t, q_u, q_f, tr.upper.gyr, tr.forearm.gyr, tr.upper.acc, tr.forearm.acc
        )
        err = metrics.joint_angle_error_deg(
            tr.t, q_u, r.q_world_from_forearm, tr.q_true_upper, tr.q_true_forearm, tr.valid
        )
        assert r.model == "hinge" and "from parallel, a hinge" in r.note, r.note
        assert not r.hinge_axes.excited
        assert err < 3.0, f"{tr.name}: {err:.2f} deg"


@pytest.mark.skipif(not (DATA / "openaxes").is_dir(), reason="../shared/data/openaxes absent")
@pytest.mark.parametrize(
    ("run", "variant", "limit"),
    [
        ("circle-250", "gyro_scaled", 1.2),
        ("circle-100", "gyro_scaled", 1.4),
        ("circle-150", "gyro_biased", 1.4),
    ],
)
def test_unidentified_2dof_axes_do_not_outvote_a_hinge_the_relative_rate_does_not_reject(run, variant, limit):
    """OpenAXES with a Myo-class gyroscope scale error or bias: the 2-DoF axes are not identified, and
    the hinge leaves 2.25x (circle-250, scale) the 2-DoF's squared relative rate, over the mean
    comparison's 2 but well inside the noise's spread. The 2-DoF result was kept: 5.28 / 1.67 / 1.53
    deg. The hinge is taken: 0.90 / 1.08 / 1.12."""
    from bench.accuracy import anchors, data, metrics, variants

    from armtrack.kinematics.joint_model import correct_heading_elbow_or_hinge

    tr = getattr(variants, variant)(next(t for t in data.load_openaxes() if t.name.endswith(run)))
    q_u, q_f = anchors.offline_pair(tr)
    r = correct_heading_elbow_or_hinge(
        tr.t, q_u, q_f, tr.upper.gyr, tr.forearm.gyr, tr.upper.acc, tr.forearm.acc
    )
    err = metrics.joint_angle_error_deg(
        tr.t, q_u, r.q_world_from_forearm, tr.q_true_upper, tr.q_true_forearm, tr.valid
    )
    assert not r.elbow_axes.excited and r.model == "hinge", r.note
    assert err < limit, f"{tr.name}: {err:.2f} deg"


@pytest.mark.skipif(not (DATA / "openaxes").is_dir(), reason="../shared/data/openaxes absent")
def test_a_2dof_re_fit_that_fails_its_own_model_does_not_move_the_online_heading():
    """OpenAXES circle-250 with a Myo-class gyroscope bias (`variants.gyro_biased`): before the hinge
    filter starts, the 2-DoF filter's second re-fit (6.9 s) fails its own noise model (residual 5.3)
    and lands 98 deg from the running heading; the output followed it, 42-49 deg off for 3 s (5.95
    over the run). Held where it was: 1.17, the heading held for those seconds."""
    from bench.accuracy import anchors, data, metrics, variants

    from armtrack.kinematics.joint_model import OnlineElbowOrHingeCorrector

    tr = variants.gyro_biased(next(t for t in data.load_openaxes() if t.name.endswith("circle-250")))
    q_u, q_f = anchors.vqf_pair(tr)
    corr = OnlineElbowOrHingeCorrector(tr.dt)
    q_c = corr.process(q_u, q_f, tr.upper.gyr, tr.forearm.gyr, tr.upper.acc, tr.forearm.acc, t=tr.t)
    err = metrics.joint_angle_error_deg(tr.t, q_u, q_c, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    assert 1.0 < corr.held_s < 5.0
    assert err < 1.5, f"{tr.name}: online default {err:.2f} deg"


def test_an_unconfirmed_first_fit_stays_against_later_fits_that_misfit_the_hinge(foam):
    """DIODEM foam s3-s4 started 30 s late: the online hinge filter's first fit (5 s of motion) is
    right; the next two, 25 deg away, agree with each other and leave the hinge's two world axes
    9.6-9.7 deg apart (the first: 1.8). They replaced it (22 deg in seconds 5-10, 8.54 over the run);
    compared on the same data, the first stays: 6.45."""
    from bench.accuracy import anchors, metrics, variants

    tr = variants.late_start(foam[1], 30.0)
    q_u, q_f = anchors.armtrack_online(tr)
    err = metrics.relative_error_deg(tr.t, q_u, q_f, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    assert err < 7.0, f"{tr.name}: online {err:.2f} deg"


@pytest.mark.parametrize(("k", "limit"), [(0, 3.2), (2, 1.6)])
def test_imus_turned_on_their_segments_are_corrected_from_the_joint_centre_before_the_axes(rigid, k, limit):
    """DIODEM rigid s2-s3 / s4-s5 with the IMUs turned on their segments (`variants.remounted`): the
    6D headings start 137-140 deg apart, and the online hinge filter stayed uncorrected until its
    first excited axis fit (5 s of motion): 3.89 / 2.42 deg. The joint centre's acceleration gives
    the heading before that: 2.69 / 1.15."""
    from bench.accuracy import anchors, metrics, variants

    tr = variants.remounted(rigid[k])
    q_u, q_f = anchors.armtrack_online(tr)
    err = metrics.relative_error_deg(tr.t, q_u, q_f, tr.q_true_upper, tr.q_true_forearm, tr.valid)
    assert err < limit, f"{tr.name}: online {err:.2f} deg"
