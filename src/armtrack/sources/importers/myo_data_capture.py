"""Import Thalmic's Myo Data Capture sessions into a :class:`Recording` (SI units).

A session is a set of files ``<kind>-<unix s>.csv`` in one directory; the suffix identifies the
session. Used here:

* ``accelerometer-<ts>.csv``: ``timestamp,x,y,z`` in g            -> ``acc_m_s2`` (x 9.80665)
* ``gyro-<ts>.csv``:          ``timestamp,x,y,z`` in deg/s        -> ``gyr_rad_s`` (x pi/180)
* ``orientation-<ts>.csv``:   ``timestamp,x,y,z,w`` scalar LAST   -> ``quat_wxyz`` (optional file)

``timestamp`` is microseconds since the Unix epoch, stamped by the host. In the real files the three
streams carry identical timestamps row by row; they are merged on the timestamp (an inner join; samples
present in only some streams are counted in metadata ``unmatched_samples`` and warned about, never
silently lost). ``t`` of the recording is seconds since the session's first sample; metadata
``t0_unix_us`` keeps the absolute start (exact integer).

Host batching occasionally gives two consecutive samples the same timestamp. Both are real samples;
the earlier ones of such a run are re-timed one nominal period (20 ms, the Myo's 50 Hz IMU rate) apart
before the shared stamp (or spread evenly after the previous sample if that does not fit), counted in
``retimed_duplicate_timestamps`` and warned about. Dropouts (steps > 2.5 median steps) are counted in
``gaps`` metadata; they are not filled.

The recording's ``rate_hz`` metadata is the Myo's IMU rate, 50 Hz, not the host stamps' median step:
the host stamps notifications on arrival, in BLE bursts, and in the real sessions here their median
step is 21.0 ms (47.6 Hz) while the sessions hold 50.1 samples per second with no sample lost. A
filter run at the median's period turns every rotation 5 % too far: over 1 s windows against the
Myo's own onboard fusion, causal VQF is 2.53 / 5.13 / 4.16 deg off at the median's period and
0.69 / 5.07 / 2.99 at 20 ms (the three sessions, ``../shared/data/myo-data-capture``; docs/accuracy.md,
"Round 20"). The timestamps are kept as recorded.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from armtrack.core.quat import quat_wxyz_from_xyzw
from armtrack.core.recording import GRAVITY_M_S2, SENSOR_NAMES, Recording, SensorData
from armtrack.core.recording_csv import (
    RecordingFormatError,
    check_sensor_units,
    check_unique_names,
    parse_numeric,
    read_text_table,
)
from armtrack.core.recording_long import MAX_GAP_S, merge_onto_base

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: The Myo's nominal IMU sample period (50 Hz).
MYO_IMU_PERIOD_S = 0.02
#: ``rate_hz`` metadata of every imported recording: the Myo's IMU rate (module docstring)
MYO_RATE_META = f"{1.0 / MYO_IMU_PERIOD_S:g}"
_FILE_RE = re.compile(r"^(accelerometer|gyro|orientation|orientationEuler|emg)-(\d+)\.csv$")
_COLUMNS = {
    "accelerometer": ["timestamp", "x", "y", "z"],
    "gyro": ["timestamp", "x", "y", "z"],
    "orientation": ["timestamp", "x", "y", "z", "w"],
}


class MyoDataCaptureError(ValueError):
    """A Myo Data Capture directory or session that cannot be imported as asked."""


def list_sessions(directory: str | os.PathLike[str]) -> list[str]:
    """Session ids (the ``<unix s>`` suffixes) that have an accelerometer or gyro file, sorted."""
    d = Path(directory)
    if not d.is_dir():
        raise MyoDataCaptureError(f"{d}: not a directory (expected a Myo Data Capture session directory)")
    ids = set()
    for f in d.iterdir():
        m = _FILE_RE.match(f.name)
        if m and m.group(1) in ("accelerometer", "gyro"):
            ids.add(m.group(2))
    return sorted(ids)


@dataclass
class _Stream:
    path: Path
    ts_us: IntArray
    values: FloatArray
    lines: IntArray


def _read_stream(path: Path, kind: str) -> _Stream:
    table = read_text_table(path)
    check_unique_names(table)
    want = _COLUMNS[kind]
    names = [n.lower() for n in table.names]
    if names != want:
        raise RecordingFormatError(
            path, table.header_line, f"header is {','.join(table.names)}; expected {','.join(want)}"
        )
    arr = parse_numeric(path, names, table.data_lines, table.data_line_numbers)
    if len(arr) == 0:
        raise RecordingFormatError(path, None, "no data rows after the header")
    ts = np.empty(len(arr), dtype=np.int64)
    for i, (line, no) in enumerate(zip(table.data_lines, table.data_line_numbers.tolist(), strict=True)):
        try:
            ts[i] = int(line.split(",", 1)[0])
        except ValueError:
            raise RecordingFormatError(
                path,
                no,
                f"timestamp {line.split(',', 1)[0].strip()!r} is not an integer (microseconds since epoch)",
            ) from None
    back = np.flatnonzero(np.diff(ts) < 0)
    if len(back):
        i = int(back[0])
        ln = table.data_line_numbers
        raise RecordingFormatError(
            path, int(ln[i + 1]), f"timestamp goes backwards: {ts[i + 1]} here, {ts[i]} at line {int(ln[i])}"
        )
    return _Stream(path, ts, arr[:, 1:], table.data_line_numbers)


def _occurrence_keys(ts: IntArray) -> list[tuple[int, int]]:
    """``(timestamp, k)`` with ``k`` counting repeats of the same timestamp (for joining duplicates)."""
    keys = []
    prev, k = None, 0
    for v in ts.tolist():
        k = k + 1 if v == prev else 0
        keys.append((v, k))
        prev = v
    return keys


def _retime_duplicates(ts_us: IntArray, period_s: float) -> tuple[FloatArray, int]:
    """Seconds since the first sample with runs of equal stamps spread out (see module docstring)."""
    t = (ts_us - ts_us[0]).astype(float) * 1e-6
    n_fixed = 0
    i = 0
    n = len(t)
    while i < n:
        j = i
        while j + 1 < n and ts_us[j + 1] == ts_us[i]:
            j += 1
        k = j - i + 1
        if k > 1:
            end = t[j]
            prev = t[i - 1] if i > 0 else -math.inf
            cand = end - period_s * np.arange(k - 1, -1, -1)
            if cand[0] <= prev:
                cand = prev + (end - prev) * np.arange(1, k + 1) / k
            t[i : j + 1] = cand
            n_fixed += k - 1
        i = j + 1
    return t, n_fixed


def import_myo_data_capture(
    directory: str | os.PathLike[str], session: str | None = None, sensor: str = "upper"
) -> Recording:
    """One Myo Data Capture session as a single-sensor :class:`Recording` named ``sensor`` (SI units).

    ``session`` is the ``<unix s>`` suffix; required when the directory holds several sessions (the
    error lists them). See the module docstring for units, merging, re-timing and gap metadata.
    """
    if sensor not in SENSOR_NAMES:
        raise MyoDataCaptureError(f"sensor must be one of {', '.join(SENSOR_NAMES)}, got {sensor!r}")
    d = Path(directory)
    sessions = list_sessions(d)
    if not sessions:
        raise MyoDataCaptureError(
            f"{d}: no Myo Data Capture files (accelerometer-<ts>.csv, gyro-<ts>.csv) found"
        )
    if session is None:
        if len(sessions) > 1:
            raise MyoDataCaptureError(
                f"{d}: holds {len(sessions)} sessions; choose one with --session: {', '.join(sessions)}"
            )
        session = sessions[0]
    session = str(session)
    if session not in sessions:
        raise MyoDataCaptureError(f"{d}: no session {session!r}; sessions here: {', '.join(sessions)}")
    streams: dict[str, _Stream] = {}
    for kind in ("accelerometer", "gyro", "orientation"):
        f = d / f"{kind}-{session}.csv"
        if f.exists():
            streams[kind] = _read_stream(f, kind)
        elif kind != "orientation":
            raise MyoDataCaptureError(
                f"{d}: session {session} has no {f.name} (needed: accelerometer and gyro)"
            )
    meta: dict[str, str] = {
        "source": f"Myo Data Capture session {session} ({d.name})",
        "sensor_session": session,
    }
    base = streams["accelerometer"]
    if all(np.array_equal(s.ts_us, base.ts_us) for s in streams.values()):
        rows = {k: np.arange(len(base.ts_us)) for k in streams}
        ts = base.ts_us
    else:
        keys = {k: _occurrence_keys(s.ts_us) for k, s in streams.items()}
        common = set(keys["accelerometer"])
        for k in streams:
            common &= set(keys[k])
        rows = {
            k: np.array([i for i, key in enumerate(keys[k]) if key in common], dtype=np.int64)
            for k in streams
        }
        ts = base.ts_us[rows["accelerometer"]]
        unmatched = {k: len(s.ts_us) - len(rows[k]) for k, s in streams.items()}
        meta["unmatched_samples"] = ", ".join(f"{k}: {v}" for k, v in unmatched.items())
        warnings.warn(
            f"{d}: session {session}: streams have different timestamps; kept the {len(ts)} samples "
            f"present in all of them (left out: {meta['unmatched_samples']})",
            UserWarning,
            stacklevel=2,
        )
        if len(ts) == 0:
            raise MyoDataCaptureError(f"{d}: session {session}: the streams share no timestamps")
    t, n_fixed = _retime_duplicates(ts, MYO_IMU_PERIOD_S)
    if n_fixed:
        meta["retimed_duplicate_timestamps"] = str(n_fixed)
        warnings.warn(
            f"{d}: session {session}: {n_fixed} samples shared a timestamp with the next one "
            f"(host batching); re-timed {MYO_IMU_PERIOD_S * 1e3:.0f} ms apart",
            UserWarning,
            stacklevel=2,
        )
    meta["t0_unix_us"] = str(int(ts[0]))
    meta["rate_hz"] = MYO_RATE_META
    if len(t) > 1:
        step = float(np.median(np.diff(t)))
        big = np.diff(t) > 2.5 * step
        meta["median_step_s"] = f"{step:.6f}"
        meta["gaps"] = (
            f"{int(big.sum())} steps > {2.5 * step * 1e3:.0f} ms, longest {float(np.max(np.diff(t))):.3f} s"
        )
    acc = streams["accelerometer"].values[rows["accelerometer"]] * GRAVITY_M_S2
    gyr = streams["gyro"].values[rows["gyro"]] * (math.pi / 180.0)
    quat = None
    if "orientation" in streams:
        quat = quat_wxyz_from_xyzw(streams["orientation"].values[rows["orientation"]])
    data = SensorData(acc_m_s2=acc, gyr_rad_s=gyr, quat_wxyz=quat)
    lines = streams["accelerometer"].lines[rows["accelerometer"]]
    check_sensor_units(
        streams["gyro"].path, t, data, lines,
        lambda kind, axis: f"{kind}_{axis} (converted from {'g' if kind == 'acc' else 'deg/s'})",
    )  # fmt: skip
    return Recording(t=t, sensors={sensor: data}, meta=meta)


def merge_two_sessions(upper: Recording, forearm: Recording, *, max_gap_s: float = MAX_GAP_S) -> Recording:
    """Two single-sensor Myo sessions (upper-arm band, forearm band) as one two-sensor recording.

    The bands' host timestamps share the PC clock (``t0_unix_us`` metadata). The time base is the upper
    band's samples within the overlap of both sessions; the forearm is interpolated onto them (linear
    for acc/gyr, slerp for the quaternion). Upper samples where the forearm has a dropout longer than
    ``max_gap_s`` are left out (counted in metadata, warned). ``t`` is seconds since the upper session's
    first sample. Raises :class:`MyoDataCaptureError` if the sessions do not overlap.
    """
    recs = {"upper": upper, "forearm": forearm}
    for name, r in recs.items():
        if len(r.sensors) != 1:
            raise MyoDataCaptureError(
                f"{name} recording must hold one sensor, has {', '.join(r.sensors) or 'none'}"
            )
        if "t0_unix_us" not in r.meta:
            raise MyoDataCaptureError(
                f"{name} recording has no t0_unix_us metadata (import it with import_myo_data_capture)"
            )
    t0u = int(upper.meta["t0_unix_us"])
    times = {n: r.t + (int(r.meta["t0_unix_us"]) - t0u) * 1e-6 for n, r in recs.items()}
    data = {n: next(iter(r.sensors.values())) for n, r in recs.items()}
    meta = {
        "source": f"Myo Data Capture sessions upper {upper.meta.get('sensor_session', '?')}, "
        f"forearm {forearm.meta.get('sensor_session', '?')}",
        "t0_unix_us": str(t0u),
        "upper_session": upper.meta.get("sensor_session", ""),
        "forearm_session": forearm.meta.get("sensor_session", ""),
        "rate_hz": MYO_RATE_META,
    }
    for n, r in recs.items():
        for key in ("gaps", "retimed_duplicate_timestamps", "unmatched_samples"):
            if key in r.meta:
                meta[f"{n}_{key}"] = r.meta[key]
    try:
        return merge_onto_base(
            "upper", times, data, max_gap_s=max_gap_s, meta=meta, source="merge_two_sessions: "
        )
    except ValueError as e:
        raise MyoDataCaptureError(str(e)) from None
