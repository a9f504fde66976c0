"""``armtrack calibrate``: a calibration JSON from a recording, then used by ``armtrack process``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from armtrack.cli.main import main
from armtrack.core.quat import angle_between
from armtrack.core.recording_csv import read_table_csv, write_recording
from armtrack.kinematics.calibration import load_calibration
from armtrack.sources.simulator import SimConfig, simulate


def test_auto_calibration_file_recovers_a_twisted_band_and_process_uses_it(tmp_path: Path) -> None:
    cfg = SimConfig().with_geometry(upper_twist_rad=np.radians(50.0))
    rec, truth = simulate("drinking", 60.0, seed=2, config=cfg)
    path, cal_path, out = tmp_path / "rec.csv", tmp_path / "cal.json", tmp_path / "out.csv"
    write_recording(rec, path)
    assert main(["calibrate", str(path), "--out", str(cal_path)]) == 0
    cal = load_calibration(cal_path)
    assert np.degrees(angle_between(cal.q_humerus_from_upper_sensor, truth.q_humerus_from_upper_sensor)) < 5.0
    assert main(["process", str(path), "--out", str(out), "--calibration", str(cal_path), "--quiet"]) == 0
    cols, meta = read_table_csv(out)
    assert meta["calibrated"] == "true"
    err = np.abs(cols["elbow_flexion_deg"] - np.degrees(truth.elbow_flexion_rad))
    assert err.mean() < 3.0


def test_static_pose_interval_outside_the_recording_is_a_clear_error(tmp_path: Path) -> None:
    rec, _ = simulate("rest", 5.0, seed=1)
    path = tmp_path / "rec.csv"
    write_recording(rec, path)
    run = subprocess.run(
        [sys.executable, "-m", "armtrack.cli.main", "calibrate", str(path), "--out", str(tmp_path / "c.json"),
         "--hanging", "10:12"],
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert run.returncode == 2
    assert "--hanging 10:12" in run.stderr and "Traceback" not in run.stderr
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "armtrack.cli.main",
            "calibrate",
            str(path),
            "--out",
            "c.json",
            "--tpose",
            "3",
        ],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "START:END" in bad.stderr


def test_calibrate_pairs_the_streams_at_the_lag_it_finds(tmp_path: Path, capsys) -> None:
    """A forearm stream 30 ms late: ``calibrate`` finds the lag and pairs the streams at it, as
    ``process`` does (a note says so); ``--forearm-lag 0`` pairs them as stamped, with no note."""
    from test_stream_lag import late_forearm

    cfg = SimConfig().with_geometry(upper_twist_rad=np.radians(50.0))
    rec, truth = simulate("random", 60.0, seed=3, config=cfg)
    path = tmp_path / "rec.csv"
    write_recording(late_forearm(rec, 0.030), path)
    assert main(["calibrate", str(path), "--out", str(tmp_path / "auto.json")]) == 0
    out = capsys.readouterr().out
    lag_notes = [line for line in out.splitlines() if line.startswith("note: stream lag")]
    assert len(lag_notes) == 1 and "read 30.0 ms later" in lag_notes[0], out
    cal = load_calibration(tmp_path / "auto.json")
    assert np.degrees(angle_between(cal.q_humerus_from_upper_sensor, truth.q_humerus_from_upper_sensor)) < 5.0
    assert main(["calibrate", str(path), "--out", str(tmp_path / "stamped.json"), "--forearm-lag", "0"]) == 0
    assert "stream lag" not in capsys.readouterr().out
