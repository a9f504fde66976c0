"""The accelerometer's reading at rest against g: a note for a miscalibrated sensor, silence otherwise."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.cli.main import main
from armtrack.core.recording import GRAVITY_M_S2
from armtrack.core.recording_csv import read_table_csv, write_recording
from armtrack.estimation.accelerometer_check import MIN_REST_S, TOLERANCE, rest_norm_check
from armtrack.sources.simulator import simulate


def _still(n=500, norm=GRAVITY_M_S2, seed=0):
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=3)
    acc = np.tile(norm * direction / np.linalg.norm(direction), (n, 1)) + rng.normal(scale=0.02, size=(n, 3))
    gyr = rng.normal(scale=0.002, size=(n, 3))
    return acc, gyr


@settings(max_examples=30, deadline=None)
@given(scale=st.floats(0.9, 1.1))
def test_message_exactly_beyond_the_tolerance(scale):
    acc, gyr = _still(norm=GRAVITY_M_S2 * scale)
    c = rest_norm_check(acc, gyr, 0.02, sensor="upper")
    assert c is not None
    assert c.deviation == pytest.approx(scale - 1.0, abs=2e-3)
    if abs(scale - 1.0) > TOLERANCE + 3e-3:
        assert c.message is not None and c.message.startswith("upper:")
        assert f"({100 * c.deviation:+.1f} %" in c.message
    elif abs(scale - 1.0) < TOLERANCE - 3e-3:
        assert c.message is None


def test_tilt_figure_is_atan_of_the_deviation():
    acc, gyr = _still(norm=GRAVITY_M_S2 * 1.04)
    c = rest_norm_check(acc, gyr, 0.02)
    assert c is not None and c.tilt_deg == pytest.approx(np.degrees(np.arctan(0.04)), abs=0.02)


def test_no_verdict_without_enough_rest():
    acc, gyr = _still(n=int(MIN_REST_S / 0.02) - 1, norm=GRAVITY_M_S2 * 1.1)
    assert rest_norm_check(acc, gyr, 0.02) is None
    acc, gyr = _still(n=500, norm=GRAVITY_M_S2 * 1.1)
    gyr[:] = 0.5  # turning all the time: never still
    assert rest_norm_check(acc, gyr, 0.02) is None


def test_bad_input_names_the_array():
    acc, gyr = _still()
    with pytest.raises(ValueError, match="gyr_rad_s"):
        rest_norm_check(acc, gyr[:-1], 0.02)
    with pytest.raises(ValueError, match="dt_s"):
        rest_norm_check(acc, gyr, 0.0)


def test_process_tells_which_sensor_reads_off_g_and_keeps_the_data(tmp_path: Path, capsys):
    rec, _ = simulate("rest", 10.0, seed=0)
    original = rec.sensors["forearm"].acc_m_s2.copy()
    rec.sensors["forearm"].acc_m_s2 = original * 1.05
    path = tmp_path / "rec.csv"
    write_recording(rec, path)
    assert main(["process", str(path), "--out", str(tmp_path / "out.csv")]) == 0
    out = capsys.readouterr().out
    assert "forearm: while still" in out and "+5.0 %" in out
    assert "upper: while still" not in out  # the simulated upper band reads g: no note
    np.testing.assert_allclose(rec.sensors["forearm"].acc_m_s2, original * 1.05)  # nothing altered
    # the note travels with the result file, also when the summary is silenced
    assert main(["process", str(path), "--out", str(tmp_path / "quiet.csv"), "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    _, meta = read_table_csv(tmp_path / "quiet.csv")
    notes = [v for k, v in meta.items() if k.startswith("note_")]
    assert any(v.startswith("forearm: while still") and "+5.0 %" in v for v in notes), notes


def test_only_still_stretches_count():
    acc, gyr = _still(n=1000, norm=GRAVITY_M_S2 * 1.1)
    gyr[::20] = 0.5  # a turn every 0.4 s: no still run reaches 0.5 s
    assert rest_norm_check(acc, gyr, 0.02) is None
    acc, gyr = _still(n=1000, norm=GRAVITY_M_S2 * 1.1)
    acc += np.random.default_rng(3).normal(scale=2.0, size=acc.shape)  # shaken, not still
    assert rest_norm_check(acc, gyr, 0.02) is None


def test_the_callers_rate_norm_gives_the_same_check():
    from armtrack.core.arrays import row_norm
    from armtrack.sources.simulator import simulate

    rec, _ = simulate("drinking", 60.0, seed=4)
    for s in rec.sensors.values():
        ref = rest_norm_check(s.acc_m_s2, s.gyr_rad_s, rec.dt_s)
        assert rest_norm_check(s.acc_m_s2, s.gyr_rad_s, rec.dt_s, gyr_norm=row_norm(s.gyr_rad_s)) == ref
    with pytest.raises(ValueError, match="gyr_norm"):
        rest_norm_check(s.acc_m_s2, s.gyr_rad_s, rec.dt_s, gyr_norm=np.zeros(3))
