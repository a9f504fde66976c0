"""two-IMU (LPMS-B2) importer: conventions, upper-arm detection, override, real files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from armtrack.core.quat import angle_between, qconj, qrotate, quat_from_axis_angle
from armtrack.core.recording import GRAVITY_M_S2
from armtrack.core.recording_csv import RecordingFormatError
from armtrack.sources.importers.two_imu_arm import import_two_imu_arm

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "two-imu-arm"


def sensor(
    t: np.ndarray, amp: float, freq: float, radius_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A sensor swinging about x at ``radius_m`` from the pivot: (specific force, rate, q_world_sensor)."""
    axis = np.array([1.0, 0.0, 0.0])
    w = 2 * np.pi * freq
    angle, rate, accel = amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w * w * np.sin(w * t)
    q = quat_from_axis_angle(axis, angle)
    # tangential and centripetal acceleration of a point on the sensor's -z axis at radius_m (sensor frame)
    lin_sensor = np.stack([np.zeros_like(t), -radius_m * accel, radius_m * rate**2], axis=1)
    f = qrotate(qconj(q), np.array([0.0, 0.0, GRAVITY_M_S2])) + lin_sensor
    return f, rate[:, None] * axis, q


def write_lpms(path: Path, n: int = 400, swap: bool = False) -> None:
    t = 100.0 + np.arange(n) * 0.02
    s_up = sensor(t, 0.4, 0.5, 0.15)
    s_fo = sensor(t, 0.9, 0.5, 0.45)
    sens = [s_fo, s_up] if swap else [s_up, s_fo]
    cols: dict[str, np.ndarray] = {"IMU_TIMESTAMP(0)_0": t}
    for i, (f, g, q) in enumerate(sens):
        for j in range(3):
            cols[f"IMU_GYROSCOPE({i})_{j}"] = np.degrees(g[:, j])
        for j in range(3):
            cols[f"IMU_ACCELEROMETER({i})_{j}"] = -f[:, j] / GRAVITY_M_S2  # LPMS: gravity vector, in g
        qc = qconj(q)  # LPMS quaternion: sensor from world
        for j in range(4):
            cols[f"IMU_QUATERNION({i})_{j}"] = qc[:, j]
        cols[f"IMU_ANGULAR_VELOCITY({i})_0"] = np.zeros(n)
    arr = np.stack(list(cols.values()), axis=1)
    path.write_text(
        ",".join(cols) + "\n" + "\n".join(",".join(f"{v:.6f}" for v in row) for row in arr) + "\n"
    )


def test_conventions_and_detected_upper(tmp_path: Path) -> None:
    p = tmp_path / "a.csv"
    write_lpms(p)
    rec = import_two_imu_arm(p)
    assert rec.meta["upper_index"] == "0" and rec.sensor_names == ["upper", "forearm"]
    f, g, q = sensor(rec.t, 0.4, 0.5, 0.15)
    up = rec.sensors["upper"]
    np.testing.assert_allclose(up.acc_m_s2, f, atol=1e-5)
    np.testing.assert_allclose(up.gyr_rad_s, g, atol=1e-6 * math.pi / 180 * 10)
    assert np.degrees(angle_between(up.quat_wxyz, q)).max() < 1e-3
    # at rest-like moments the specific force points up in the world: armtrack's convention
    world = qrotate(up.quat_wxyz, up.acc_m_s2)
    assert np.median(world[:, 2]) > 9.0


def test_detection_follows_the_motion_not_the_index(tmp_path: Path) -> None:
    p = tmp_path / "b.csv"
    write_lpms(p, swap=True)
    rec = import_two_imu_arm(p)
    assert rec.meta["upper_index"] == "1"
    forced = import_two_imu_arm(p, upper_index=0)
    assert forced.meta["upper_index"] == "0" and forced.meta["upper_index_rule"] == "given by the caller"
    np.testing.assert_array_equal(forced.sensors["upper"].gyr_rad_s, rec.sensors["forearm"].gyr_rad_s)
    with pytest.raises(ValueError, match="0 or 1"):
        import_two_imu_arm(p, upper_index=2)


def test_missing_columns_and_backwards_time(tmp_path: Path) -> None:
    p = tmp_path / "c.csv"
    write_lpms(p, n=50)
    lines = p.read_text().splitlines()
    header = lines[0].split(",")
    k = header.index("IMU_GYROSCOPE(1)_2")
    q = tmp_path / "d.csv"
    q.write_text("\n".join(",".join(x for i, x in enumerate(ln.split(",")) if i != k) for ln in lines) + "\n")
    with pytest.raises(RecordingFormatError, match=r"d\.csv:1: missing columns IMU_GYROSCOPE\(1\)_2"):
        import_two_imu_arm(q)
    lines[10], lines[11] = lines[11], lines[10]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingFormatError, match=r"c\.csv:12: time goes backwards"):
        import_two_imu_arm(p)


@pytest.mark.realdata
@pytest.mark.parametrize(
    ("name", "upper"),
    [("data5_tst_cal_004_onArmArbitraryMotions.csv", 0), ("data7_tst_cal_004_onArmArbitraryMotions.csv", 0),
     ("data8_onArmAbductionFromTposeAndBack.csv", 1)],
)  # fmt: skip
def test_real_files(name: str, upper: int) -> None:
    p = DATA / name
    if not p.exists():
        pytest.skip("shared data absent")
    rec = import_two_imu_arm(p)
    assert rec.meta["upper_index"] == str(upper)
    n_rows = len(p.read_text().splitlines()) - 1
    assert len(rec) == n_rows
    for s in rec.sensors.values():
        # specific force maps to world up through the onboard quaternion (conventions converted right)
        up = qrotate(s.quat_wxyz, s.acc_m_s2)[:, 2]
        assert 8.5 < np.median(up) < 11.0


@pytest.mark.parametrize("online", [False, True])
def test_a_locked_elbow_in_shoulder_abduction_reads_straight(online: bool) -> None:
    """data8: abduction from T-pose and back with the elbow straight, two IMUs not worn like Myos.
    The 2-DoF model's identified-but-wrong axes gave a 91 deg elbow angle offline (87 online); the
    hinge check offline and the elbow-or-hinge choice online take the hinge, which reads it straight
    (and the calibration does not use the rejected 2-DoF axes)."""
    from armtrack.pipeline.process import process_recording

    p = DATA / "data8_onArmAbductionFromTposeAndBack.csv"
    if not p.exists():
        pytest.skip("shared data absent")
    rec = import_two_imu_arm(p)
    for s in rec.sensors.values():
        s.quat_wxyz = None  # the default method: accelerometer and gyroscope only
    res = process_recording(rec, online=online)
    assert res.meta["heading_correction"] == "hinge", res.notes
    assert np.median(res.columns["elbow_angle_deg"]) < 20.0
