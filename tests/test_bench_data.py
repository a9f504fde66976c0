"""The benchmark's loaders find every recording present and read each file's own sampling rate
(synthetic files in the datasets' layouts; no ../shared/data needed)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

pytest.importorskip("pandas")
from bench.accuracy import data  # noqa: E402


def _write_diodem(folder: Path, fs_imu: float, fs_omc: float, seconds: float = 8.0) -> None:
    folder.mkdir(parents=True)
    n_imu, n_omc = int(seconds * fs_imu), int(seconds * fs_omc)
    rng = np.random.default_rng(0)
    imu_cols = [f"seg{k}_{q}_{c}" for k in range(1, 6) for q in ("acc", "gyr", "mag") for c in "xyz"]
    imu = rng.normal(size=(n_imu, len(imu_cols)))
    for name in ("imu_rigid.csv", "imu_nonrigid.csv"):
        with (folder / name).open("w") as f:
            f.write(f"# sampling frequency: {fs_imu:g}\n# units are seconds/meters/radians/a.u.\n")
            f.write(",".join(imu_cols) + "\n")
            np.savetxt(f, imu, delimiter=",")
    omc_cols = [f"seg{k}_quat_{c}" for k in range(1, 6) for c in "wxyz"]
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n_omc, 5))
    with (folder / "omc.csv").open("w") as f:
        f.write(f"# sampling frequency: {fs_omc:g}\n# units are seconds/meters/radians/a.u.\n")
        f.write(",".join(omc_cols) + "\n")
        np.savetxt(f, q, delimiter=",")


def test_every_diodem_trial_present_is_found_and_read_at_its_own_rate(tmp_path, monkeypatch):
    monkeypatch.setattr(data, "DATA_ROOT", tmp_path)
    _write_diodem(tmp_path / "diodem" / "trial1", 40.0, 30.0)
    _write_diodem(tmp_path / "diodem" / "trial7", 50.0, 60.0, seconds=6.0)
    _write_diodem(tmp_path / "diodem" / "trial10", 40.0, 30.0)
    (tmp_path / "diodem" / "trial10" / "imu_nonrigid.csv").unlink()  # rigid IMUs only
    (tmp_path / "diodem" / "notes").mkdir()  # not a trial: no omc.csv
    assert data.diodem_trials() == ["trial1", "trial7", "trial10"]
    assert data.diodem_trials(rigid=False) == ["trial1", "trial7"]
    t1 = data.load_diodem(True, "trial1", sync=False)
    t7 = data.load_diodem(False, "trial7", sync=False)
    assert [tr.name for tr in t1] == ["diodem rigid s2-s3", "diodem rigid s3-s4", "diodem rigid s4-s5"]
    assert [tr.name for tr in t7] == [
        "diodem trial7 foam s2-s3",
        "diodem trial7 foam s3-s4",
        "diodem trial7 foam s4-s5",
    ]
    # 6 s at 50 Hz, upsampled to 100 Hz: the file's own rate, not trial1's 40 Hz
    assert t7[0].t[-1] == pytest.approx(299 / 50.0)
    assert t7[0].meta["trial"] == "trial7"


def test_a_diodem_file_without_its_rate_line_is_named(tmp_path, monkeypatch):
    monkeypatch.setattr(data, "DATA_ROOT", tmp_path)
    _write_diodem(tmp_path / "diodem" / "trialx", 40.0, 30.0)
    p = tmp_path / "diodem" / "trialx" / "imu_rigid.csv"
    body = p.read_text().split("\n", 1)[1]
    for first in ("seg1_acc_x", "# sampling frequency: 40.0.1", "# sampling frequency: 0"):
        p.write_text(first + "\n" + body)
        with pytest.raises(ValueError, match=r"imu_rigid.csv, line 1: expected '# sampling frequency: <Hz>'"):
            data.load_diodem(True, "trialx", sync=False)
    p.write_text("# sampling frequency: 4e1\n" + body)
    assert len(data.load_diodem(True, "trialx", sync=False)) == 3


def test_every_openaxes_run_present_is_found(tmp_path, monkeypatch):
    monkeypatch.setattr(data, "DATA_ROOT", tmp_path)
    for run in ("circle-100", "square-7"):
        base = tmp_path / "openaxes" / run
        base.mkdir(parents=True)
        for part in ("radius", "carpus"):
            (base / f"imu_{part}.csv").write_text(
                "acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z\n" + "0,0,9.81,0,0,0\n" * 20
            )
            rows = "".join(f"{k * 8000},1,0,0,0\n" for k in range(20))
            (base / f"truth_{part}.csv").write_text(
                "TIME,QUATERNION_0,QUATERNION_1,QUATERNION_2,QUATERNION_3\n" + rows
            )
    assert data.openaxes_runs() == ["circle-100", "square-7"]
    assert [tr.name for tr in data.load_openaxes()] == ["openaxes circle-100", "openaxes square-7"]


def test_the_bench_says_when_it_finds_nothing(tmp_path, capsys, monkeypatch):
    from bench.accuracy import run

    monkeypatch.setattr(data, "DATA_ROOT", data.DATA_ROOT)  # --data sets it: restored after the test
    (tmp_path / "empty").mkdir()
    assert run.main(["--data", str(tmp_path / "empty"), "--no-ring"]) == 2
    assert "no recordings found" in capsys.readouterr().err
