"""Wide recording CSV and generic tables: round trip, error messages, unit plausibility."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from armtrack.core.quat import qconj, qrotate, quat_from_axis_angle
from armtrack.core.recording import GRAVITY_M_S2, Recording, SensorData
from armtrack.core.recording_csv import (
    RecordingFormatError,
    gyro_scale_evidence,
    read_recording,
    read_table_csv,
    write_recording,
    write_table_csv,
)

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def swinging_sensor(n: int = 200, rate_hz: float = 50.0, amp_rad: float = 0.6, freq_hz: float = 0.3) -> tuple:
    """A sensor swinging about a horizontal axis: consistent acc (m/s^2), gyr (rad/s), quat."""
    t = np.arange(n) / rate_hz
    axis = np.array([1.0, 0.0, 0.0])
    angle = amp_rad * np.sin(2 * np.pi * freq_hz * t)
    rate = amp_rad * 2 * np.pi * freq_hz * np.cos(2 * np.pi * freq_hz * t)
    q = quat_from_axis_angle(axis, angle)
    acc = qrotate(qconj(q), np.array([0.0, 0.0, GRAVITY_M_S2]))
    gyr = rate[:, None] * axis
    return t, acc, gyr, q


def make_recording(
    n: int = 200, sensors: tuple[str, ...] = ("upper", "forearm"), quat: bool = True
) -> Recording:
    t, acc, gyr, q = swinging_sensor(n)
    data = {
        s: SensorData(acc + 0.01 * k, gyr * (1 + 0.1 * k), q if quat else None) for k, s in enumerate(sensors)
    }
    return Recording(t=t, sensors=data, meta={"rate_hz": "50", "subject": "test"})


def write_text(path: Path, text: str) -> Path:
    path.write_bytes(text.encode())
    return path


HEADER = "t,upper_acc_x,upper_acc_y,upper_acc_z,upper_gyr_x,upper_gyr_y,upper_gyr_z"


def small_file(tmp_path: Path, rows: list[str], header: str = HEADER, name: str = "rec.csv") -> Path:
    return write_text(tmp_path / name, "# rate_hz: 50\n" + header + "\n" + "\n".join(rows) + "\n")


GOOD_ROWS = [
    "0.00,0.1,0.2,9.8,0.01,0.02,0.03",
    "0.02,0.1,0.2,9.8,0.01,0.02,0.03",
    "0.04,0.1,0.2,9.8,0.01,0.02,0.03",
]


def expect_error(path: Path, line: int | None, *fragments: str) -> RecordingFormatError:
    with pytest.raises(RecordingFormatError) as ei:
        read_recording(path)
    e = ei.value
    assert e.line == line, str(e)
    assert str(path) in str(e)
    for f in fragments:
        assert f in str(e), f"{f!r} not in {e}"
    return e


# ---------------------------------------------------------------------------------------------- round trip


def test_round_trip_two_sensors(tmp_path: Path) -> None:
    rec = make_recording()
    path = tmp_path / "r.csv"
    write_recording(rec, path)
    text = path.read_text()
    assert text.startswith("# rate_hz: 50\n# subject: test\nt,upper_acc_x")
    back = read_recording(path)
    assert back.meta == rec.meta
    np.testing.assert_array_equal(back.t, rec.t)
    for s in ("upper", "forearm"):
        np.testing.assert_array_equal(back.sensors[s].acc_m_s2, rec.sensors[s].acc_m_s2)
        np.testing.assert_array_equal(back.sensors[s].gyr_rad_s, rec.sensors[s].gyr_rad_s)
        np.testing.assert_array_equal(back.sensors[s].quat_wxyz, rec.sensors[s].quat_wxyz)


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=40, deadline=None)
@given(
    acc=arrays(np.float64, (5, 3), elements=st.floats(-30, 30, allow_nan=False)),
    gyr=arrays(np.float64, (5, 3), elements=st.floats(-34.9, 34.9, allow_nan=False)),
    mag=arrays(np.float64, (5, 3), elements=finite),
    steps=arrays(np.float64, 5, elements=st.floats(1e-6, 1e3, allow_nan=False)),
)
def test_round_trip_is_repr_exact(tmp_path_factory, acc, gyr, mag, steps) -> None:
    acc = acc + np.array([0.0, 0.0, 9.81])  # keep the median |acc| plausible for the unit check
    t = np.cumsum(steps) - 1e3
    q = np.concatenate([np.ones((5, 1)), acc[:, :3] / 100.0], axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rec = Recording(t=t, sensors={"forearm": SensorData(acc, gyr, q, mag)}, meta={"k": "v w"})
    path = tmp_path_factory.mktemp("rt") / "r.csv"
    try:
        write_recording(rec, path)
        back = read_recording(path)
    except RecordingFormatError as e:  # random gyro can fail the deg/s consistency check: that is allowed
        assert "deg/s" in str(e) or "accelerometer" in str(e)
        return
    np.testing.assert_array_equal(back.t, t)
    d = back.sensors["forearm"]
    for got, want in ((d.acc_m_s2, acc), (d.gyr_rad_s, gyr), (d.quat_wxyz, q), (d.mag_uT, mag)):
        assert got.tobytes() == np.asarray(want).tobytes()


def test_single_sensor_and_free_column_order_whitespace_crlf(tmp_path: Path) -> None:
    t, acc, gyr, _ = swinging_sensor(60)
    cols = [
        "forearm_gyr_z",
        "t",
        "forearm_acc_x",
        "forearm_acc_y",
        "forearm_acc_z",
        "forearm_gyr_x",
        "forearm_gyr_y",
    ]
    vals = {"t": t, "forearm_acc_x": acc[:, 0], "forearm_acc_y": acc[:, 1], "forearm_acc_z": acc[:, 2],
            "forearm_gyr_x": gyr[:, 0], "forearm_gyr_y": gyr[:, 1], "forearm_gyr_z": gyr[:, 2]}  # fmt: skip
    lines = ["# units: SI", " , ".join(c.upper() if i == 0 else c for i, c in enumerate(cols))]
    lines += [" , ".join(f" {float(vals[c][i])!r} " for c in cols) for i in range(len(t))]
    path = write_text(tmp_path / "f.csv", "\r\n".join(lines) + "\r\n\r\n")
    rec = read_recording(path)
    assert rec.sensor_names == ["forearm"]
    np.testing.assert_array_equal(rec.t, t)
    np.testing.assert_array_equal(rec.sensors["forearm"].gyr_rad_s, gyr)
    assert rec.meta == {"units": "SI"}


def test_write_refuses_nan_and_unknown_sensor(tmp_path: Path) -> None:
    rec = make_recording(20, sensors=("upper",))
    rec.sensors["upper"].acc_m_s2[3, 1] = np.nan
    with pytest.raises(ValueError, match="row 3"):
        write_recording(rec, tmp_path / "x.csv")
    rec2 = make_recording(20, sensors=("hand",))
    with pytest.raises(ValueError, match="hand"):
        write_recording(rec2, tmp_path / "y.csv")


# ---------------------------------------------------------------------------------------------- errors


def test_missing_file(tmp_path: Path) -> None:
    expect_error(tmp_path / "nope.csv", None, "file not found")


def test_empty_file(tmp_path: Path) -> None:
    expect_error(write_text(tmp_path / "e.csv", ""), None, "empty")


def test_only_metadata_no_header(tmp_path: Path) -> None:
    expect_error(write_text(tmp_path / "m.csv", "# rate_hz: 50\n"), None, "no header")


def test_data_without_header(tmp_path: Path) -> None:
    expect_error(write_text(tmp_path / "d.csv", "# a: b\n" + "\n".join(GOOD_ROWS) + "\n"), 2, "no header")


def test_header_without_rows(tmp_path: Path) -> None:
    expect_error(small_file(tmp_path, []), None, "no data rows")


def test_missing_required_columns(tmp_path: Path) -> None:
    header = "t,upper_acc_x,upper_acc_y,upper_acc_z,upper_gyr_x,upper_gyr_y"
    e = expect_error(small_file(tmp_path, [r.rsplit(",", 1)[0] for r in GOOD_ROWS], header), 2, "upper_gyr_z")
    assert "acc x,y,z and gyr x,y,z" in str(e)


def test_missing_time_column(tmp_path: Path) -> None:
    expect_error(small_file(tmp_path, [r.split(",", 1)[1] for r in GOOD_ROWS], HEADER[2:]), 2, "'t'")


def test_partial_quaternion(tmp_path: Path) -> None:
    rows = [r + ",1,0,0" for r in GOOD_ROWS]
    expect_error(small_file(tmp_path, rows, HEADER + ",upper_quat_w,upper_quat_x,upper_quat_y"), 2,
                 "upper_quat_z", "all of w,x,y,z")  # fmt: skip


def test_misspelt_column_suggests(tmp_path: Path) -> None:
    expect_error(small_file(tmp_path, GOOD_ROWS, HEADER.replace("upper_acc_x", "uper_acc_x")), 2,
                 "'uper_acc_x'", "did you mean 'upper_acc_x'")  # fmt: skip


def test_duplicate_column(tmp_path: Path) -> None:
    expect_error(small_file(tmp_path, [r + ",1" for r in GOOD_ROWS], HEADER + ",upper_gyr_z"), 2, "twice")


def test_wrong_number_of_fields(tmp_path: Path) -> None:
    rows = [*GOOD_ROWS[:2], GOOD_ROWS[2] + ",5"]
    expect_error(small_file(tmp_path, rows), 5, "found 8 fields, expected 7")


def test_non_numeric_value(tmp_path: Path) -> None:
    rows = [GOOD_ROWS[0], GOOD_ROWS[1].replace("0.02,0.03", "abc,0.03"), GOOD_ROWS[2]]
    expect_error(small_file(tmp_path, rows), 4, "'upper_gyr_y'", "'abc'")


def test_empty_value(tmp_path: Path) -> None:
    rows = [GOOD_ROWS[0], GOOD_ROWS[1], GOOD_ROWS[2].replace(",9.8,", ",,")]
    expect_error(small_file(tmp_path, rows), 5, "'upper_acc_z'", "empty")


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "NaN"])
def test_non_finite_value(tmp_path: Path, bad: str) -> None:
    rows = [GOOD_ROWS[0], GOOD_ROWS[1].replace(",0.1,", f",{bad},"), GOOD_ROWS[2]]
    expect_error(small_file(tmp_path, rows), 4, "'upper_acc_x'", "finite")


def test_time_goes_backwards(tmp_path: Path) -> None:
    rows = [GOOD_ROWS[0], GOOD_ROWS[2], GOOD_ROWS[1]]
    expect_error(small_file(tmp_path, rows), 5, "goes backwards", "0.02", "0.04", "line 4")


def test_duplicate_timestamp(tmp_path: Path) -> None:
    rows = [GOOD_ROWS[0], GOOD_ROWS[1], GOOD_ROWS[1]]
    expect_error(small_file(tmp_path, rows), 5, "duplicate timestamp", "line 4")


def test_gyro_above_full_scale_is_deg_s(tmp_path: Path) -> None:
    rows = [GOOD_ROWS[0], GOOD_ROWS[1].replace("0.01,0.02,0.03", "0.01,-120.5,0.03"), GOOD_ROWS[2]]
    expect_error(small_file(tmp_path, rows), 4, "upper_gyr_y", "deg/s", "pi/180")


def test_acc_in_g(tmp_path: Path) -> None:
    rec = make_recording(100, sensors=("upper",))
    rec.sensors["upper"].acc_m_s2 /= GRAVITY_M_S2
    write_recording(rec, tmp_path / "g.csv")
    expect_error(tmp_path / "g.csv", None, "looks like g; multiply by 9.80665", "upper_acc_x")


def test_slow_motion_deg_s_caught_by_consistency(tmp_path: Path) -> None:
    """deg/s data of slow motion stays below 35 everywhere: only the gravity-rotation check catches it."""
    t, acc, gyr, _ = swinging_sensor(600, amp_rad=0.3, freq_hz=0.2)
    gyr_deg = np.degrees(gyr)
    assert np.abs(gyr_deg).max() < 35.0
    rec = Recording(t=t, sensors={"upper": SensorData(acc, gyr_deg)})
    write_recording(rec, tmp_path / "d.csv")
    expect_error(tmp_path / "d.csv", None, "looks like deg/s", "multiply by pi/180")
    rec.sensors["upper"].gyr_rad_s = gyr  # the same motion in rad/s reads fine
    write_recording(rec, tmp_path / "r.csv")
    read_recording(tmp_path / "r.csv")


def test_consistency_check_accepts_rad_s_and_flags_deg_s() -> None:
    t, acc, gyr, _ = swinging_sensor(500)
    ok = gyro_scale_evidence(t, acc, gyr)
    bad = gyro_scale_evidence(t, acc, np.degrees(gyr))
    assert ok is not None and bad is not None
    assert not ok.looks_like_deg_s and ok.err_as_is_rad < math.radians(1.0)
    assert bad.looks_like_deg_s


def test_consistency_check_abstains_without_motion() -> None:
    t = np.arange(300) / 50.0
    acc = np.tile([0.0, 0.0, GRAVITY_M_S2], (300, 1))
    assert gyro_scale_evidence(t, acc, np.zeros((300, 3))) is None


def test_quaternion_not_unit(tmp_path: Path) -> None:
    rows = [r + ",1,0,0,0" for r in GOOD_ROWS]
    rows[1] = GOOD_ROWS[1] + ",0.5,0,0,0"
    header = HEADER + ",upper_quat_w,upper_quat_x,upper_quat_y,upper_quat_z"
    expect_error(small_file(tmp_path, rows, header), 4, "norm 0.5", "unit quaternion")


def test_not_utf8(tmp_path: Path) -> None:
    p = tmp_path / "b.csv"
    p.write_bytes(b"\xff\xfe\x00binary")
    expect_error(p, None, "UTF-8")


# ---------------------------------------------------------------------------------------------- tables


def test_table_round_trip_with_nan(tmp_path: Path) -> None:
    cols = {"t": np.array([0.0, 0.1, 0.2]), "elbow_flexion_deg": np.array([1.0 / 3, np.nan, -1e-300])}
    write_table_csv(tmp_path / "r.csv", cols, {"method": "vqf"})
    back, meta = read_table_csv(tmp_path / "r.csv")
    assert meta == {"method": "vqf"}
    assert list(back) == ["t", "elbow_flexion_deg"]
    np.testing.assert_array_equal(back["elbow_flexion_deg"], cols["elbow_flexion_deg"])


def test_table_errors(tmp_path: Path) -> None:
    with pytest.raises(RecordingFormatError, match=r"t\.csv:3: column 'b' has value 'x'; expected a number"):
        read_table_csv(write_text(tmp_path / "t.csv", "a,b\n1,2\n3,x\n"))
    with pytest.raises(RecordingFormatError, match=r"u\.csv:2: found 3 fields, expected 2"):
        read_table_csv(write_text(tmp_path / "u.csv", "a,b\n1,2,3\n"))
    with pytest.raises(ValueError, match="has 2 rows, expected 3"):
        write_table_csv(tmp_path / "v.csv", {"a": np.zeros(3), "b": np.zeros(2)})


# ---------------------------------------------------------------------------------------------- real data


@pytest.mark.realdata
def test_real_myo_data_in_deg_s_is_rejected(tmp_path: Path) -> None:
    """A real Myo session written with gyro left in deg/s is caught by a unit check."""
    src = DATA / "myo-data-capture"
    if not src.is_dir():
        pytest.skip("shared data absent")
    from armtrack.sources.importers.myo_data_capture import import_myo_data_capture

    with pytest.warns(UserWarning):
        rec = import_myo_data_capture(src, session="1541874448")
    write_recording(rec, tmp_path / "ok.csv")
    read_recording(tmp_path / "ok.csv")
    rec.sensors["upper"].gyr_rad_s = np.degrees(rec.sensors["upper"].gyr_rad_s)
    write_recording(rec, tmp_path / "deg.csv")
    with pytest.raises(RecordingFormatError, match="deg/s"):
        read_recording(tmp_path / "deg.csv")


@pytest.mark.parametrize("brk", ["\n", "\r", "\x0b", "\x0c", "\x1c", "\x85", "\u2028", "\u2029"])
def test_metadata_with_any_line_break_is_refused(brk: str) -> None:
    from armtrack.core.recording_csv import format_meta_lines

    with pytest.raises(ValueError, match="one '# key: value' line"):
        format_meta_lines({"source": f"a{brk}b"})
    assert format_meta_lines({"source": "a b: c"}) == ["# source: a b: c"]
