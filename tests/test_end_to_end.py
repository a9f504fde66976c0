"""End to end: simulate -> process -> compare with the truth, through the CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from armtrack.cli.main import main
from armtrack.core.frame import RESULT_COLUMNS
from armtrack.core.quat import inclination_heading_error
from armtrack.core.recording_csv import read_recording, read_table_csv, write_recording
from armtrack.estimation.vqf_estimator import VqfEstimator
from armtrack.pipeline.process import process_recording
from armtrack.sources.simulator import SimConfig, simulate

REQUIRED = [
    "t",
    *(f"upper_quat_{c}" for c in "wxyz"),
    *(f"forearm_quat_{c}" for c in "wxyz"),
    *(f"rel_quat_{c}" for c in "wxyz"),
    "elbow_angle_deg",
    "upper_roll_deg",
    "upper_pitch_deg",
    "upper_yaw_deg",
]

#: The bands worn as the report assumes: sensor y along the body's lateral axis (roll 0 when the arm
#: points forward), and onboard quaternions whose yaw does not drift and shares one reference.
REPORT_CONDITIONS = (
    SimConfig()
    .with_sensors(onboard_yaw_drift_deg_min=0.0, onboard_heading_offset_deg=0.0)
    .with_geometry(upper_twist_rad=np.pi / 2, forearm_twist_rad=np.pi / 2)
)


def _true_x_world(q):
    from armtrack.core.quat import qrotate

    return qrotate(q, np.array([1.0, 0.0, 0.0]))


def _quat(cols, prefix):
    return np.stack([cols[f"{prefix}_{c}"] for c in "wxyz"], axis=1)


def test_cli_simulate_then_process(tmp_path: Path, capsys) -> None:
    rec_path, truth_path, out = tmp_path / "rec.csv", tmp_path / "truth.csv", tmp_path / "out.csv"
    assert main(["simulate", "--motion", "drinking", "--seconds", "12", "--seed", "2",
                 "--out", str(rec_path), "--truth", str(truth_path)]) == 0  # fmt: skip
    assert main(["process", str(rec_path), "--out", str(out)]) == 0
    summary = capsys.readouterr().out
    assert "rows" in summary and "elbow_angle_deg" in summary
    cols, meta = read_table_csv(out)
    rec = read_recording(rec_path)
    truth, _ = read_table_csv(truth_path)
    assert len(cols["t"]) == len(rec.t)
    np.testing.assert_array_equal(cols["t"], rec.t)
    for name in REQUIRED:
        assert name in cols, name
    assert list(cols) == [c for c in RESULT_COLUMNS if c in cols] + [
        c for c in cols if c not in RESULT_COLUMNS
    ]
    assert meta["method"] == "default"
    assert len(truth["t"]) == len(rec.t)
    np.testing.assert_allclose(np.linalg.norm(_quat(cols, "rel_quat"), axis=1), 1.0, atol=1e-9)


def test_report_method_accurate_where_it_was_made_for() -> None:
    """Below 80 deg of elevation and flexion, non-drifting onboard yaw: within 3 deg MAE."""
    for seed in range(3):
        rec, truth = simulate("report_planar", 60.0, seed=seed, config=REPORT_CONDITIONS)
        assert np.degrees(truth.shoulder_elevation_rad.max()) < 80
        assert np.degrees(truth.elbow_flexion_rad.max()) < 80
        cols = process_recording(rec, method="report").columns
        err = np.abs(cols["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
        assert err.mean() < 3.0, (seed, err.mean())


def test_report_method_fails_past_90_degrees_as_documented() -> None:
    """Arm raised above the head: the sensor x axes pass the vertical (pitch 90), the Euler angles flip."""
    rec, truth = simulate("arm_raise", 60.0, seed=1, config=REPORT_CONDITIONS)
    cols = process_recording(rec, method="report").columns
    err = np.abs(cols["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    above = truth.shoulder_elevation_rad > np.radians(100)  # upper-arm x axis above the horizontal
    assert err[above].mean() > 10.0
    # the Euler pitch the method estimates can never leave [-90, 90] deg, the truth does
    upper_x_up = np.degrees(np.arcsin(np.clip(_true_x_world(truth.q_world_from_upper_sensor)[:, 2], -1, 1)))
    assert upper_x_up.max() > 60 and np.abs(cols["upper_pitch_deg"]).max() <= 90.0 + 1e-9
    # the default method, on the same data, has no singularity
    default = process_recording(rec, method="default").columns
    for prefix, q_true in (("upper_quat", truth.q_world_from_upper_sensor),
                           ("forearm_quat", truth.q_world_from_forearm_sensor)):  # fmt: skip
        incl, _ = inclination_heading_error(_quat(default, prefix), q_true)
        assert np.degrees(incl[above]).max() < 3.0


ALL_MOTIONS = ["rest", "elbow_flexion", "reach_forward", "arm_raise", "drinking", "random", "low_elevation"]
#: Known limit of causal VQF, kept visible: repeated planar swings about the band's z axis bias its
#: motion bias estimate (~0.4 deg/s) and so the inclination (~2 deg RMS); offline VQF is fine there.
PLANAR_ONLINE = pytest.param(
    "report_planar", True, marks=pytest.mark.xfail(strict=True, reason="causal VQF in repeated planar swings")
)


@pytest.mark.parametrize(
    ("motion", "online"),
    [(m, False) for m in [*ALL_MOTIONS, "report_planar"]]
    + [(m, True) for m in ALL_MOTIONS]
    + [PLANAR_ONLINE],
)
def test_default_inclination_within_one_degree_rms(motion: str, online: bool) -> None:
    """From accelerometer and gyroscope alone (drifting bias, above the head included)."""
    rec, truth = simulate(motion, 60.0, seed=5)
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None  # no onboard quaternion: 6D only
    cols = process_recording(rec, method="default", online=online).columns
    for prefix, q_true in (("upper_quat", truth.q_world_from_upper_sensor),
                           ("forearm_quat", truth.q_world_from_forearm_sensor)):  # fmt: skip
        incl, _ = inclination_heading_error(_quat(cols, prefix), q_true)
        assert np.degrees(np.sqrt(np.mean(incl**2))) < 1.0, (motion, prefix)


def test_online_is_strictly_causal() -> None:
    rec, _ = simulate("random", 30.0, seed=3)
    full = process_recording(rec, method="default", online=True).columns
    half = process_recording(rec.slice(slice(0, 700)), method="default", online=True).columns
    for name, col in half.items():
        np.testing.assert_allclose(col, full[name][:700], atol=1e-9, err_msg=name)
    offline = process_recording(rec, method="default").columns
    offline_half = process_recording(rec.slice(slice(0, 700)), method="default").columns
    assert not np.allclose(offline["upper_quat_w"][:700], offline_half["upper_quat_w"])  # uses the future


def test_one_sensor_recording_gives_that_sensor_only(tmp_path: Path) -> None:
    rec, _ = simulate("arm_raise", 10.0, seed=4)
    del rec.sensors["forearm"]
    path = tmp_path / "upper.csv"
    write_recording(rec, path)
    out = tmp_path / "out.csv"
    assert main(["process", str(path), "--out", str(out), "--quiet"]) == 0
    cols, _ = read_table_csv(out)
    assert {"t", "upper_quat_w", "upper_roll_deg", "upper_pitch_deg", "upper_yaw_deg"} <= set(cols)
    assert not any(c.startswith(("forearm_", "rel_", "elbow_")) for c in cols)


def test_user_errors_exit_2_without_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text(
        "t,upper_acc_x,upper_acc_y,upper_acc_z,upper_gyr_x,upper_gyr_y,upper_gyr_z\n0,0,0,9.8,0,0,0\n0.02,0,0,abc,0,0,0\n"
    )
    run = subprocess.run(
        [sys.executable, "-m", "armtrack.cli.main", "process", str(bad), "--out", str(tmp_path / "o.csv")],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert "Traceback" not in run.stderr
    assert "bad.csv" in run.stderr and "3" in run.stderr and "abc" in run.stderr
    missing = subprocess.run(
        [sys.executable, "-m", "armtrack.cli.main", "process", str(tmp_path / "nope.csv"), "--out", "o.csv"],
        capture_output=True,
        text=True,
    )
    assert missing.returncode == 2 and "nope.csv" in missing.stderr and "Traceback" not in missing.stderr


def test_progress_is_quiet_when_piped(tmp_path: Path) -> None:
    rec, _ = simulate("rest", 5.0, seed=0)
    path = tmp_path / "rec.csv"
    write_recording(rec, path)
    run = subprocess.run(
        [sys.executable, "-m", "armtrack.cli.main", "process", str(path), "--out", str(tmp_path / "o.csv")],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0
    assert "%" not in run.stderr and "\r" not in run.stderr


@pytest.mark.parametrize("joint", ["elbow", "hinge"])
def test_online_says_when_its_heading_correction_started(joint: str) -> None:
    from armtrack.kinematics.elbow2dof import OnlineElbowHeadingCorrector
    from armtrack.kinematics.heading import OnlineHeadingCorrector

    rec, _ = simulate("random", 20.0, seed=1)
    notes = process_recording(rec, "default", online=True, joint=joint).notes
    started = [n for n in notes if n.startswith("online heading correction: started")]
    assert len(started) == 1, notes
    # the figure in the note is the corrector's own start time
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    corr = (
        OnlineElbowHeadingCorrector(rec.dt_s) if joint == "elbow" else OnlineHeadingCorrector(rec.dt_s, dof=1)
    )
    assert corr.started_at_s is None
    q_u = VqfEstimator(rec.dt_s).process(su.acc_m_s2, su.gyr_rad_s)
    q_f = VqfEstimator(rec.dt_s).process(sf.acc_m_s2, sf.gyr_rad_s)
    out = corr.process(q_u, q_f, su.gyr_rad_s, sf.gyr_rad_s, su.acc_m_s2, sf.acc_m_s2, t=rec.t)
    assert corr.initialized and corr.started_at_s is not None and 0 < corr.started_at_s < 20.0
    assert f"started {corr.started_at_s:.1f} s after" in started[0]
    # the start is the first corrected row: before it the output is the raw forearm (hinge) or the
    # raw forearm turned by the least-flexion start heading of the rows so far (elbow), not at it
    k0 = int(np.argmin(np.abs(rec.t - rec.t[0] - corr.started_at_s)))
    assert rec.t[k0] - rec.t[0] == pytest.approx(corr.started_at_s, abs=1e-9)
    before = q_f[: k0 + 1].copy()
    if joint == "elbow":
        from armtrack.core.quat import turn_heading
        from armtrack.kinematics.elbow_range import LeastFlexionHeading

        start = LeastFlexionHeading()
        for i in range(k0 + 1):
            start.update(q_u[i], q_f[i])
            before[i] = turn_heading(q_f[i], start.heading_rad)
        assert "the rows before carry only the start heading that bends the elbow least" in started[0]
    else:
        assert "the rows before carry the forearm's own 6D heading, uncorrected" in started[0]
    np.testing.assert_allclose(out[:k0], before[:k0], atol=1e-12)
    assert not np.allclose(out[k0], before[k0], atol=1e-9)
    still, _ = simulate("rest", 20.0, seed=1)
    notes = process_recording(still, "default", online=True, joint=joint).notes
    assert any(n.startswith("online heading correction: never started in 20.0 s") for n in notes), notes


def test_an_online_run_that_starts_moving_says_the_bias_is_learnt_in_motion() -> None:
    """Causal VQF takes the gyroscope bias at rest (1.5 s still); a session that starts moving leaves
    it to learn the bias in motion, and `process --online` says so. The simulator's motions start
    with 2 s of rest: cut it off and the note comes; offline (forward-backward VQF) it never does."""
    rec, _ = simulate("drinking", 20.0, seed=1)
    assert not any("never still" in n for n in process_recording(rec, online=True).notes)
    moving = rec.slice(slice(int(np.searchsorted(rec.t, 2.5)), None))
    notes = process_recording(moving, online=True).notes
    assert any("upper and forearm never still for 1.5 s in the first 10 s" in n for n in notes), notes
    assert not any("never still" in n for n in process_recording(moving).notes)


def test_the_moving_start_note_names_only_the_sensors_never_still_early() -> None:
    from armtrack.pipeline.process import START_REST_WITHIN_S, moving_start_note

    t = np.arange(0.0, 30.0, 0.02)
    still_late = (t > START_REST_WITHIN_S + 1.0) & (t < START_REST_WITHIN_S + 3.0)
    still_early = (t > 3.0) & (t < 5.0)
    note = moving_start_note(t, {"upper": still_early, "forearm": still_late})
    assert note is not None and "forearm never still" in note and "upper" not in note
    assert moving_start_note(t, {"upper": still_early, "forearm": still_early}) is None
    short = t < START_REST_WITHIN_S - 1.0  # a recording shorter than the window: nothing to say
    assert moving_start_note(t[short], {"upper": np.zeros(short.sum(), bool)}) is None


@pytest.mark.parametrize("online", [False, True])
def test_a_left_arm_is_processed_as_the_mirror_image_of_a_right_one(online: bool) -> None:
    """The simulator's right arm, mirrored (each band reads ``M a``, ``-M w`` and the onboard ``M R M``,
    ``M = diag(1, -1, 1)``) and processed with ``side="left"``: every ISB angle as the right arm's."""
    from armtrack.core.recording import Recording, SensorData

    rec, truth = simulate("drinking", 20.0, seed=1)
    m, flip = np.array([1.0, -1.0, 1.0]), np.array([1.0, -1.0, 1.0, -1.0])
    left = Recording(
        t=rec.t.copy(),
        sensors={
            n: SensorData(
                s.acc_m_s2 * m, -s.gyr_rad_s * m, None if s.quat_wxyz is None else s.quat_wxyz * flip
            )
            for n, s in rec.sensors.items()
        },
        meta=dict(rec.meta),
    )
    a = process_recording(rec, online=online).columns
    b = process_recording(left, online=online, side="left").columns
    for c in ("elbow_flexion_deg", "elbow_pronation_deg", "shoulder_plane_deg", "shoulder_elevation_deg",
              "shoulder_rotation_deg", "elbow_angle_deg"):  # fmt: skip
        d = (a[c] - b[c] + 180.0) % 360.0 - 180.0
        assert np.max(np.abs(d)) < 1e-3, c
    np.testing.assert_allclose(b["elbow_pos_y"], -a["elbow_pos_y"], atol=1e-6)
    err = np.abs(b["elbow_flexion_deg"] - np.degrees(truth.elbow_flexion_rad))[rec.t > 5.0]
    assert err.mean() < 2.0
