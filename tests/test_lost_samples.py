"""Packets lost on the radio: a recording with gaps gives the elbow angles of the complete one.

Two Myos over BLE lose notifications, a few percent in bursts on a busy radio; a recorded file then
has gaps in ``t``. The orientation filters integrate across each gap
(:mod:`armtrack.estimation.vqf_estimator`), so the angles at the samples that arrived stay as good
as without the loss, and ``process`` says how much was lost. Simulated: the same recording processed
whole and with 3 % of its rows dropped, 60 ms at a time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armtrack.cli.main import main
from armtrack.core.recording import Recording, SensorData
from armtrack.core.recording_csv import read_recording, read_table_csv
from armtrack.pipeline.process import lost_samples_note, process_recording
from armtrack.sources.simulator import simulate


def _drop_bursts(n: int, every: int = 100, length: int = 3) -> np.ndarray:
    """Which of ``n`` rows are kept when ``length`` consecutive ones are lost every ``every`` rows
    (3 % in 60 ms bursts at 50 Hz by default); the first and last rows are kept."""
    keep = np.ones(n, dtype=bool)
    for a in range(every // 2, n - length - 1, every):
        keep[a : a + length] = False
    return keep


def _rows(rec: Recording, keep: np.ndarray) -> Recording:
    sensors = {
        name: SensorData(
            s.acc_m_s2[keep], s.gyr_rad_s[keep], None if s.quat_wxyz is None else s.quat_wxyz[keep]
        )
        for name, s in rec.sensors.items()
    }
    return Recording(t=rec.t[keep], sensors=sensors, meta=dict(rec.meta))


@pytest.mark.parametrize("online", [False, True])
def test_three_percent_of_samples_lost_in_bursts_cost_the_elbow_angle_little(online: bool) -> None:
    rec, truth = simulate("random", 60.0, seed=3)  # fast motion in every direction: gaps cost most
    keep = _drop_bursts(len(rec.t))  # 3 % lost, 60 ms at a time
    assert 0.029 < 1 - keep.mean() < 0.031 and np.diff(rec.t[keep]).max() > 0.07
    whole = process_recording(rec, online=online).columns["elbow_angle_deg"]
    lossy = process_recording(_rows(rec, keep), online=online).columns["elbow_angle_deg"]
    true = np.degrees(truth.elbow_angle_rad)
    after = rec.t >= 5.0
    mae_whole = float(np.mean(np.abs(whole - true)[after]))
    mae_lossy = float(np.mean(np.abs(lossy - true[keep])[after[keep]]))
    # measured: +0.08 offline, +0.07 online (one gyroscope sample scaled by the gap's periods, the
    # rule before: +0.63 and +1.42)
    assert mae_lossy < mae_whole + 0.3, (mae_whole, mae_lossy)


def test_the_note_counts_gaps_lost_samples_and_the_longest() -> None:
    t = np.arange(100) * 0.02
    assert lost_samples_note(t, 0.02) is None
    t_jitter = t + np.random.default_rng(0).uniform(-0.004, 0.004, 100)
    assert lost_samples_note(t_jitter, 0.02) is None  # jitter is no gap
    keep = np.ones(100, dtype=bool)
    keep[[10, 11, 12, 50]] = False  # 3 samples lost after t=0.18, one after t=0.98
    note = lost_samples_note(t[keep], 0.02)
    assert note is not None and note.startswith(
        "2 gaps in t skipping 4 sample times at 50 Hz, the longest 0.08 s after t=0.18 s; the duration"
        " holds 4 samples more than recorded (4.0 % lost); the orientation filters integrate"
    )
    assert "late timestamps" not in note and "longer" not in note
    late = t.copy()
    late[50] += 0.015  # stamped late, the next one on time: a gap in t, nothing lost
    note = lost_samples_note(late, 0.02)
    assert "skipping 1 sample times" in note and "holds 0 samples more" in note
    assert "most gaps are late timestamps, not lost samples" in note
    t_long = np.concatenate([t, t[-1] + 2.0 + t])  # a reconnect after 2 s
    assert "1 longer, e.g. a reconnect, integrated over 0.5 s only" in lost_samples_note(t_long, 0.02)
    assert "integrate" not in lost_samples_note(t[keep], 0.02, integrated=False)


def test_process_notes_the_packets_a_simulated_radio_lost(tmp_path: Path) -> None:
    rec_path, out = tmp_path / "rec.csv", tmp_path / "out.csv"
    assert main(["simulate", "--motion", "drinking", "--seconds", "20", "--seed", "1", "--drop", "0.05",
                 "--out", str(rec_path)]) == 0  # fmt: skip
    assert main(["process", str(rec_path), "--out", str(out)]) == 0
    cols, meta = read_table_csv(out)
    rec = read_recording(rec_path)
    np.testing.assert_array_equal(cols["t"], rec.t)  # a row per recorded sample, none made up
    notes = [v for k, v in meta.items() if k.startswith("note_") and "gaps in t" in v]
    lost = round((rec.t[-1] - rec.t[0]) / rec.dt_s) + 1 - len(rec.t)
    assert lost > 0 and len(notes) == 1 and f" holds {lost} samples more than recorded " in notes[0], notes
