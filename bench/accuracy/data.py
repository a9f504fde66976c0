"""Loaders for the real recordings in ``../shared/data`` (see its README.md), converted to SI units.

Each loader returns plain dataclasses with ``t`` (s), ``acc`` (m/s^2), ``gyr`` (rad/s) and ground-truth
quaternions scalar first. Nothing here is tuned per file.

* DIODEM (every trial present; here trial1): IMUs at 40 Hz (the rate each file's first line
  states) are upsampled to 100 Hz by linear interpolation (as in the RING paper); the 30 Hz optical
  quaternions are interpolated (slerp) to the IMU times, rows with NaN dropped first; samples outside
  the optical coverage or further than 0.1 s from a valid optical row are masked. The optical clock
  runs ~15 ms ahead of the IMUs' (about half an optical frame); the truth is shifted by the offset
  estimated from raw gyroscope vs optical angular-rate magnitudes (:func:`estimate_sync_offset_s`),
  for every method alike.
* OpenAXES: 125 Hz, IMU rows already synchronised with the truth rows.
* BROAD: ~286 Hz MATLAB files, ``movement`` mask.
* myo-data-capture / two-imu-arm: no ground truth (used for robustness only).
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from armtrack.core.quat import normalize, qconj, qmult, slerp_series

FloatArray = NDArray[np.float64]

#: Where the recordings are: ``$ARMTRACK_DATA`` if set, else ``../shared/data`` beside the repository
#: (``python -m bench.accuracy --data DIR`` sets it for one run).
DATA_ROOT = Path(
    os.environ.get("ARMTRACK_DATA") or Path(__file__).resolve().parents[2].parent / "shared" / "data"
)
DIODEM_RATE_HZ = 100.0
#: Largest IMU-to-optical clock offset searched (s): a few frames of either system.
SYNC_MAX_S = 0.2
DIODEM_PAIRS: tuple[tuple[int, int], ...] = ((2, 3), (3, 4), (4, 5))
#: seg1-seg2, a spherical joint in trial1 (the data README): no hinge or elbow model holds there, so it is
#: scored apart from the issue's pairs, as a check that the corrections do no harm where their model fails.
DIODEM_OTHER_PAIRS: tuple[tuple[int, int], ...] = ((1, 2),)


@dataclass
class Imu:
    """One IMU's samples (SI units)."""

    acc: FloatArray
    gyr: FloatArray


@dataclass
class PairTrial:
    """Two IMUs across one joint with the true orientations ``q_world_from_segment`` of both."""

    name: str
    t: FloatArray
    upper: Imu
    forearm: Imu
    q_true_upper: FloatArray
    q_true_forearm: FloatArray
    valid: NDArray[np.bool_]
    metric: str  # "relative" (angle of error quaternion) or "joint_angle" (rotation-angle difference)
    meta: dict[str, str] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t)))


@dataclass
class SingleTrial:
    """One IMU with its true orientation (BROAD)."""

    name: str
    t: FloatArray
    imu: Imu
    q_true: FloatArray
    movement: NDArray[np.bool_]
    group: str


def available() -> bool:
    """Whether the shared data directory is present."""
    return DATA_ROOT.is_dir()


def _natural_key(name: str) -> list[int | str]:
    """Sort key that orders ``trial2`` before ``trial10``."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


def diodem_trials(rigid: bool | None = None) -> list[str]:
    """The DIODEM trials present (folders under ``diodem/`` holding ``omc.csv`` and the IMU file of
    that mounting: ``imu_rigid.csv`` for ``rigid``, ``imu_nonrigid.csv`` for not; either when None),
    in natural order."""
    base = DATA_ROOT / "diodem"
    if not base.is_dir():
        return []
    names = {
        True: ("imu_rigid.csv",),
        False: ("imu_nonrigid.csv",),
        None: ("imu_rigid.csv", "imu_nonrigid.csv"),
    }
    found = [
        p.parent.name
        for p in base.glob("*/omc.csv")
        if any((p.parent / name).is_file() for name in names[rigid])
    ]
    return sorted(found, key=_natural_key)


def openaxes_runs() -> list[str]:
    """The OpenAXES runs present (folders under ``openaxes/`` holding ``imu_radius.csv``), in natural
    order."""
    base = DATA_ROOT / "openaxes"
    return (
        sorted((p.parent.name for p in base.glob("*/imu_radius.csv")), key=_natural_key)
        if base.is_dir()
        else []
    )


def _sampling_hz(path: Path) -> float:
    """The ``# sampling frequency: F`` first line of a DIODEM file (Hz)."""
    with path.open() as f:
        first = f.readline()
    m = re.match(r"#\s*sampling frequency:\s*(\S+)\s*$", first)
    try:
        hz = float(m.group(1)) if m else float("nan")
    except ValueError:
        hz = float("nan")
    if not hz > 0:
        raise ValueError(f"{path}, line 1: expected '# sampling frequency: <Hz>', got {first.strip()!r}")
    return hz


def _read_csv(path: Path, skiprows: int = 0) -> pd.DataFrame:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing")
    return pd.read_csv(path, skiprows=skiprows)


def _cols(df: pd.DataFrame, path: Path, names: list[str]) -> FloatArray:
    missing = [c for c in names if c not in df.columns]
    if missing:
        raise ValueError(f"{path}: missing columns {missing}")
    return df[names].to_numpy(dtype=float)


def _interp_rows(t_src: FloatArray, x: FloatArray, t_dst: FloatArray) -> FloatArray:
    return np.stack([np.interp(t_dst, t_src, x[:, k]) for k in range(x.shape[1])], axis=1)


def estimate_sync_offset_s(
    t_imu: FloatArray,
    gyr: list[FloatArray],
    t_omc: FloatArray,
    q_omc: list[FloatArray],
    max_offset_s: float = SYNC_MAX_S,
) -> float:
    """Clock offset ``tau`` (s) of the optical system against the IMUs: optical time = IMU time + tau.

    Method-independent (uses only raw gyroscopes and optical quaternions, no estimator output): the
    optical angular-rate magnitude over each pair of consecutive valid frames (placed at their
    midpoint) is compared with the gyroscope-rate magnitude (frame-invariant, so it also holds for the
    foam IMUs) at ``t - tau``; ``tau`` minimises the summed squared difference over all segments, on a
    1 ms grid within ``+-max_offset_s``.
    """
    series = []
    fs = 1.0 / float(np.median(np.diff(t_omc)))
    for g, q in zip(gyr, q_omc, strict=True):
        ok = np.isfinite(q).all(axis=1)
        pair_ok = ok[:-1] & ok[1:]
        qn = np.where(ok[:, None], q, np.array([1.0, 0.0, 0.0, 0.0]))
        qn = qn / np.linalg.norm(qn, axis=1, keepdims=True)
        dq = qmult(qconj(qn[:-1]), qn[1:])
        rate = 2 * np.arcsin(np.clip(np.linalg.norm(dq[:, 1:], axis=1), 0.0, 1.0)) * fs
        tm = 0.5 * (t_omc[:-1] + t_omc[1:])
        series.append((tm[pair_ok], rate[pair_ok], np.linalg.norm(g, axis=1)))
    taus = np.arange(-max_offset_s, max_offset_s + 1e-9, 1e-3)
    cost = [
        sum(float(np.sum((np.interp(tm - tau, t_imu, g) - r) ** 2)) for tm, r, g in series) for tau in taus
    ]
    return float(taus[int(np.argmin(cost))])


def load_diodem(
    rigid: bool = True,
    trial: str = "trial1",
    rate_hz: float = DIODEM_RATE_HZ,
    sync: bool = True,
    interval_convention: bool = True,
    pairs: tuple[tuple[int, int], ...] | None = None,
) -> list[PairTrial]:
    """DIODEM pairs s2-s3, s3-s4, s4-s5 (or ``pairs``; rigid or foam-mounted IMUs), upsampled to
    ``rate_hz``.

    ``sync``: shift the optical truth by the clock offset of :func:`estimate_sync_offset_s` (estimated
    once per IMU file from all five segments; the same for every method scored), plus half a sample
    step at ``rate_hz`` when ``interval_convention`` (see below).

    ``interval_convention``: every estimator scored here (VQF, the report's complementary filter, the
    1D correction on VQF) integrates sample ``k`` of the gyroscope over the step *ending* at ``t_k``
    (``q_k = q_{k-1} * exp(w_k dt)``): it reads the rate as the mean over ``(t_k - dt, t_k]``, centred
    at ``t_k - dt/2``. :func:`estimate_sync_offset_s` places each gyroscope magnitude at ``t_k`` (an
    instantaneous sample). Read with the estimators' convention the same alignment is ``dt/2`` later
    (5 ms at 100 Hz); without it every method's output leads its truth by ``dt/2`` (measured: the
    estimate-minus-truth hinge angle regresses on the relative rate with 5 ms on all three rigid pairs).
    ``False`` reproduces the instantaneous reading.
    """
    base = DATA_ROOT / "diodem" / trial
    imu_path = base / ("imu_rigid.csv" if rigid else "imu_nonrigid.csv")
    omc_path = base / "omc.csv"
    imu = _read_csv(imu_path, skiprows=2)
    omc = _read_csv(omc_path, skiprows=2)
    fs_imu, fs_omc = _sampling_hz(imu_path), _sampling_hz(omc_path)  # 40 / 30 Hz in trial1
    t_imu = np.arange(len(imu)) / fs_imu
    t_omc = np.arange(len(omc)) / fs_omc
    t = np.arange(0.0, t_imu[-1] + 1e-9, 1.0 / rate_hz)
    tau = 0.0
    if sync:
        segs = range(1, 6)
        tau = estimate_sync_offset_s(
            t_imu,
            [_cols(imu, imu_path, [f"seg{k}_gyr_{c}" for c in "xyz"]) for k in segs],
            t_omc,
            [_cols(omc, omc_path, [f"seg{k}_quat_{c}" for c in "wxyz"]) for k in segs],
        )
        if interval_convention:
            tau += 0.5 / rate_hz
    t_truth = t + tau
    trials = []
    for a, b in DIODEM_PAIRS if pairs is None else pairs:
        sens = {}
        truth = {}
        valid = (t_truth >= 0) & (t_truth <= t_omc[-1])
        for k in (a, b):
            acc = _cols(imu, imu_path, [f"seg{k}_acc_{c}" for c in "xyz"])
            gyr = _cols(imu, imu_path, [f"seg{k}_gyr_{c}" for c in "xyz"])
            sens[k] = Imu(_interp_rows(t_imu, acc, t), _interp_rows(t_imu, gyr, t))
            q = _cols(omc, omc_path, [f"seg{k}_quat_{c}" for c in "wxyz"])
            ok = np.isfinite(q).all(axis=1)
            if ok.sum() < 2:
                raise ValueError(f"{omc_path}: seg{k} has fewer than 2 valid optical rows")
            truth[k] = slerp_series(t_omc[ok], normalize(q[ok]), np.clip(t_truth, t_omc[0], t_omc[-1]))
            # distance to the nearest valid optical row
            t_ok = t_omc[ok]
            pos = np.clip(np.searchsorted(t_ok, t_truth), 1, len(t_ok) - 1)
            near = np.minimum(np.abs(t_truth - t_ok[pos - 1]), np.abs(t_ok[pos] - t_truth))
            valid &= near <= 0.1
        kind = "rigid" if rigid else "foam"
        where = "" if trial == "trial1" else f"{trial} "  # trial1's names as in docs/accuracy.md
        trials.append(
            PairTrial(
                name=f"diodem {where}{kind} s{a}-s{b}",
                t=t,
                upper=sens[a],
                forearm=sens[b],
                q_true_upper=truth[a],
                q_true_forearm=truth[b],
                valid=valid,
                metric="relative",
                meta={
                    "dataset": "diodem",
                    "kind": kind,
                    "pair": f"s{a}-s{b}",
                    "sync_offset_ms": f"{tau * 1e3:.0f}",
                    "trial": trial,
                    # the truth is read half a step later than the instantaneous alignment
                    "interval_convention": str(bool(sync and interval_convention)).lower(),
                },
            )
        )
    return trials


def load_openaxes(runs: list[str] | None = None) -> list[PairTrial]:
    """OpenAXES runs (default: every run present, :func:`openaxes_runs`; here circle-100/-150/-250):
    radius (``upper``) and carpus (``forearm``), 125 Hz."""
    trials = []
    for run in openaxes_runs() if runs is None else runs:
        base = DATA_ROOT / "openaxes" / run
        imus = {}
        truths = {}
        for part in ("radius", "carpus"):
            p = base / f"imu_{part}.csv"
            df = _read_csv(p)
            imus[part] = Imu(
                _cols(df, p, ["acc_x", "acc_y", "acc_z"]), _cols(df, p, ["gyr_x", "gyr_y", "gyr_z"])
            )
            pt = base / f"truth_{part}.csv"
            dft = _read_csv(pt)
            truths[part] = (
                _cols(dft, pt, ["TIME"])[:, 0] * 1e-6,
                normalize(_cols(dft, pt, [f"QUATERNION_{i}" for i in range(4)])),
            )
        n = min(
            len(imus["radius"].acc),
            len(imus["carpus"].acc),
            len(truths["radius"][1]),
            len(truths["carpus"][1]),
        )
        t = truths["radius"][0][:n] - truths["radius"][0][0]
        trials.append(
            PairTrial(
                name=f"openaxes {run}",
                t=t,
                upper=Imu(imus["radius"].acc[:n], imus["radius"].gyr[:n]),
                forearm=Imu(imus["carpus"].acc[:n], imus["carpus"].gyr[:n]),
                q_true_upper=truths["radius"][1][:n],
                q_true_forearm=truths["carpus"][1][:n],
                valid=np.isfinite(truths["radius"][1][:n]).all(axis=1)
                & np.isfinite(truths["carpus"][1][:n]).all(axis=1),
                metric="joint_angle",
                meta={"dataset": "openaxes", "run": run},
            )
        )
    return trials


def load_broad() -> list[SingleTrial]:
    """The BROAD trials present, with their group (undisturbed / disturbed)."""
    from scipy.io import loadmat

    base = DATA_ROOT / "broad"
    trials = []
    for p in sorted(base.glob("*.mat")):
        m = loadmat(p)
        for key in ("imu_acc", "imu_gyr", "opt_quat", "movement", "sampling_rate"):
            if key not in m:
                raise ValueError(f"{p}: missing field {key!r}")
        fs = float(np.squeeze(m["sampling_rate"]))
        acc = np.asarray(m["imu_acc"], float)
        gyr = np.asarray(m["imu_gyr"], float)
        q = np.asarray(m["opt_quat"], float)
        mov = np.asarray(m["movement"]).ravel().astype(bool)
        group = "disturbed" if "_disturbed_" in p.name else "undisturbed"
        trials.append(SingleTrial(p.stem, np.arange(len(acc)) / fs, Imu(acc, gyr), q, mov, group))
    return trials


def broad_groups() -> dict[str, str]:
    """trials.json as loaded (for documentation)."""
    return json.loads((DATA_ROOT / "broad" / "trials.json").read_text())
