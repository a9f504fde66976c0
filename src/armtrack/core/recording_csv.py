"""The armtrack recording CSV (wide format) and generic numeric tables: reader, writer, validation.

Wide format (see ``docs/file-formats.md``): one row per common timestamp, columns ::

    t, upper_acc_x, upper_acc_y, upper_acc_z, upper_gyr_x, upper_gyr_y, upper_gyr_z,
    [upper_quat_w, upper_quat_x, upper_quat_y, upper_quat_z], [upper_mag_x, upper_mag_y, upper_mag_z],
    forearm_... (the same)

in SI units: ``t`` in s, ``acc`` in m/s^2, ``gyr`` in rad/s, ``quat`` scalar first
``q_world_from_sensor``, ``mag`` in microtesla. Either sensor may be absent. Lines starting with ``#``
are metadata (``# rate_hz: 50``); blank lines are ignored. Column order is free; names and values may
carry surrounding whitespace; CRLF line endings are fine.

Nothing is skipped or altered: every problem raises :class:`RecordingFormatError` naming the file, the
1-based line number and what was expected. Plausibility checks catch the usual unit mistakes (gyro in
deg/s, accelerometer in g, non-unit quaternions).

A file whose metadata says ``# format: armtrack-long-v1`` (or whose header has ``t_host`` and
``sensor``) is the live recorder's long format; :func:`read_recording` hands it to
:func:`armtrack.core.recording_long.read_long_recording`.
"""

from __future__ import annotations

import difflib
import io
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from armtrack.core.quat import qconj, qmult, qrotate, quat_from_rotvec
from armtrack.core.recording import GRAVITY_M_S2, SENSOR_NAMES, Recording, SensorData

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Largest plausible gyro magnitude in rad/s: the Myo's full scale is 2000 deg/s = 34.9 rad/s.
GYRO_MAX_RAD_S = 35.0
#: Largest accepted deviation of a quaternion's norm from 1.
QUAT_NORM_TOL = 0.01
#: Median accelerometer magnitude must lie in this range (m/s^2); at rest it reads 9.81.
ACC_MEDIAN_RANGE_M_S2 = (4.0, 20.0)

_AXES = ("x", "y", "z")
_QUAT_AXES = ("w", "x", "y", "z")


class RecordingFormatError(ValueError):
    """A recording or table file that cannot be read as it stands.

    The message reads ``<path>:<line>: <what is wrong and what was expected>``; ``line`` is 1-based as
    an editor shows it, or ``None`` for problems of the whole file.
    """

    def __init__(self, path: str | os.PathLike[str], line: int | None, message: str):
        self.path = str(path)
        self.line = line
        self.detail = message
        loc = self.path if line is None else f"{self.path}:{line}"
        super().__init__(f"{loc}: {message}")


# --------------------------------------------------------------------------------------------------
# Text layer shared by all armtrack CSV flavours
# --------------------------------------------------------------------------------------------------


@dataclass
class TextTable:
    """A CSV file split into metadata, header and raw data lines (nothing parsed yet)."""

    path: Path
    meta: dict[str, str]
    header_line: int  # 1-based
    names: list[str]
    data_lines: list[str]
    data_line_numbers: IntArray  # 1-based line number of each data line
    ends_with_newline: bool


def read_text_table(path: str | os.PathLike[str]) -> TextTable:
    """Split a CSV file into ``# key: value`` metadata, the header and the data lines.

    Raises :class:`RecordingFormatError` for a missing, unreadable or empty file or one without header.
    Header names are stripped of whitespace (case kept).
    """
    p = Path(path)
    if not p.exists():
        raise RecordingFormatError(p, None, "file not found")
    if p.is_dir():
        raise RecordingFormatError(p, None, "is a directory, expected a CSV file")
    try:
        text = p.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise RecordingFormatError(p, None, f"not a UTF-8 text file ({e.reason} at byte {e.start})") from e
    except OSError as e:
        raise RecordingFormatError(p, None, f"cannot read: {e.strerror}") from e
    lines = text.splitlines()
    meta: dict[str, str] = {}
    header_line = 0
    names: list[str] = []
    data: list[str] = []
    numbers: list[int] = []
    for i, line in enumerate(lines, start=1):
        s = line.strip()
        if not s:
            continue
        if s[0] == "#":
            body = s[1:].strip()
            if ":" in body:
                key, value = body.split(":", 1)
                meta[key.strip()] = value.strip()
            continue
        if not header_line:
            header_line = i
            names = [n.strip() for n in line.split(",")]
            if _looks_numeric(names):
                raise RecordingFormatError(
                    p,
                    i,
                    f"no header line: the first line is data ({s[:60]!r}); expected column names "
                    "such as 't,upper_acc_x,upper_acc_y,...'",
                )
            continue
        data.append(line)
        numbers.append(i)
    if not header_line:
        what = "only metadata lines, no header" if meta or lines else "file is empty"
        raise RecordingFormatError(p, None, f"{what}; expected a header line of column names")
    return TextTable(
        path=p,
        meta=meta,
        header_line=header_line,
        names=names,
        data_lines=data,
        data_line_numbers=np.asarray(numbers, dtype=np.int64),
        ends_with_newline=text.endswith(("\n", "\r")),
    )


def _looks_numeric(fields: list[str]) -> bool:
    try:
        for f in fields:
            float(f)
    except ValueError:
        return False
    return True


def check_unique_names(table: TextTable) -> None:
    """Raise if a header names a column twice or has an empty name."""
    seen: set[str] = set()
    for k, n in enumerate(table.names, start=1):
        if not n:
            raise RecordingFormatError(table.path, table.header_line, f"column {k} of the header has no name")
        if n in seen:
            raise RecordingFormatError(
                table.path, table.header_line, f"column {n!r} appears twice in the header"
            )
        seen.add(n)


def parse_numeric(
    path: Path, names: list[str], lines: list[str], line_numbers: IntArray, *, allow_nan: bool = False
) -> FloatArray:
    """Parse comma-separated data lines into an ``(N, len(names))`` float array.

    Fast path with ``numpy.loadtxt``; on failure a line-by-line pass finds the first bad line and raises
    :class:`RecordingFormatError` naming line, column and value. Values parse with correct rounding, so
    ``repr``-written floats round-trip exactly. Non-finite values are rejected unless ``allow_nan``.
    """
    k = len(names)
    if not lines:
        return np.empty((0, k))
    try:
        arr = np.loadtxt(io.StringIO("\n".join(lines)), delimiter=",", dtype=float, ndmin=2, comments=None)
        if arr.shape != (len(lines), k):
            raise ValueError("shape")
    except ValueError:
        _diagnose(path, names, lines, line_numbers)
        raise  # pragma: no cover - _diagnose always raises for input loadtxt rejects
    if not allow_nan:
        bad = ~np.isfinite(arr)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raw = lines[r].split(",")[c].strip()
            raise RecordingFormatError(
                path, int(line_numbers[r]), f"column {names[c]!r} has value {raw!r}; expected a finite number"
            )
    return arr


def _diagnose(path: Path, names: list[str], lines: list[str], line_numbers: IntArray) -> None:
    k = len(names)
    for line, no in zip(lines, line_numbers, strict=True):
        fields = line.split(",")
        if len(fields) != k:
            raise RecordingFormatError(
                path, int(no), f"found {len(fields)} fields, expected {k} (one per header column)"
            )
        for name, f in zip(names, fields, strict=True):
            try:
                float(f)
            except ValueError:
                what = "is empty" if not f.strip() else f"has value {f.strip()!r}"
                raise RecordingFormatError(
                    path, int(no), f"column {name!r} {what}; expected a number"
                ) from None
    raise RecordingFormatError(path, None, "numpy could not parse the data but no bad line was found")


def format_meta_lines(meta: Mapping[str, object]) -> list[str]:
    """``# key: value`` lines; keys and values must be single-line, keys without ``:``."""
    out = []
    for key, value in meta.items():
        k, v = str(key).strip(), str(value).strip()
        breaks = any(x and x.splitlines() != [x] for x in (k, v))  # any line boundary, not only \n, \r
        if not k or ":" in k or breaks:
            raise ValueError(f"metadata {key!r}: {value!r} cannot be written as one '# key: value' line")
        out.append(f"# {k}: {v}")
    return out


def write_lines_atomic(path: str | os.PathLike[str], lines: list[str]) -> None:
    """Write text lines (``\\n`` endings) to ``path`` via a temporary file and an atomic rename."""
    p = Path(path)
    tmp = p.with_name(f".{p.name}.tmp{os.getpid()}")
    with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(lines))
        fh.write("\n")
    os.replace(tmp, p)


def _format_rows(arr: FloatArray) -> list[str]:
    return [",".join(map(repr, row)) for row in arr.tolist()]


# --------------------------------------------------------------------------------------------------
# Generic tables (results, ground truth)
# --------------------------------------------------------------------------------------------------


def write_table_csv(
    path: str | os.PathLike[str], columns: Mapping[str, FloatArray], meta: Mapping[str, object] | None = None
) -> None:
    """Write equal-length 1-D numeric columns as a CSV (``repr`` precision; NaN written as ``nan``)."""
    if not columns:
        raise ValueError("write_table_csv needs at least one column")
    arrays = []
    n = None
    for name, col in columns.items():
        a = np.asarray(col, dtype=float)
        if a.ndim != 1:
            raise ValueError(f"column {name!r} must be 1-D, got shape {a.shape}")
        if n is not None and len(a) != n:
            raise ValueError(f"column {name!r} has {len(a)} rows, expected {n}")
        if "," in name or not name.strip():
            raise ValueError(f"column name {name!r} is empty or contains a comma")
        n = len(a)
        arrays.append(a)
    arr = np.stack(arrays, axis=1)
    lines = [*format_meta_lines(meta or {}), ",".join(columns), *_format_rows(arr)]
    write_lines_atomic(path, lines)


def read_table_csv(path: str | os.PathLike[str]) -> tuple[dict[str, FloatArray], dict[str, str]]:
    """Read a numeric CSV table: ``({column: (N,) array}, metadata)``; ``nan`` allowed, empty fields not."""
    table = read_text_table(path)
    check_unique_names(table)
    arr = parse_numeric(table.path, table.names, table.data_lines, table.data_line_numbers, allow_nan=True)
    return {n: arr[:, k].copy() for k, n in enumerate(table.names)}, table.meta


# --------------------------------------------------------------------------------------------------
# Wide recording format
# --------------------------------------------------------------------------------------------------


def wide_column_names(sensor: str, quat: bool = False, mag: bool = False) -> list[str]:
    """The wide-format columns of one sensor, in the order :func:`write_recording` writes them."""
    names = [f"{sensor}_acc_{a}" for a in _AXES] + [f"{sensor}_gyr_{a}" for a in _AXES]
    if quat:
        names += [f"{sensor}_quat_{a}" for a in _QUAT_AXES]
    if mag:
        names += [f"{sensor}_mag_{a}" for a in _AXES]
    return names


_KNOWN_WIDE = ["t", *[n for s in SENSOR_NAMES for n in wide_column_names(s, quat=True, mag=True)]]


#: Columns only a result table of ``armtrack process`` has: their presence tells a result from a recording.
RESULT_MARKER_COLUMNS: frozenset[str] = frozenset(
    {"rel_quat_w", "elbow_angle_deg", "upper_roll_deg", "elbow_flexion_deg", "shoulder_elevation_deg"}
)


def is_long_format(table: TextTable) -> bool:
    """Whether a file is the live recorder's long format (by metadata or header)."""
    fmt = table.meta.get("format", "")
    names = {n.lower() for n in table.names}
    return fmt.startswith("armtrack-long") or {"t_host", "sensor"} <= names


def read_recording(path: str | os.PathLike[str]) -> Recording:
    """Read an armtrack recording (wide CSV, or the long format, detected automatically).

    Raises :class:`RecordingFormatError` with file, line and expectation for anything malformed or
    implausible (see module docstring). Nothing is skipped.
    """
    table = read_text_table(path)
    if is_long_format(table):
        from armtrack.core.recording_long import read_long_recording

        return read_long_recording(path)
    return _wide_from_table(table)


def _wide_from_table(table: TextTable) -> Recording:
    p, hl = table.path, table.header_line
    table.names = [n.lower() for n in table.names]
    check_unique_names(table)
    names = table.names
    unknown = [n for n in names if n not in _KNOWN_WIDE]
    if unknown and any(n in RESULT_MARKER_COLUMNS for n in unknown):
        raise RecordingFormatError(
            p,
            hl,
            "this is a result table ('armtrack process' output or simulator truth: it has columns such as "
            f"{next(n for n in unknown if n in RESULT_MARKER_COLUMNS)!r}), not a recording; "
            "give the recording CSV it was made from",
        )
    if unknown:
        parts = []
        for n in unknown:
            close = difflib.get_close_matches(n, _KNOWN_WIDE, n=1, cutoff=0.6)
            parts.append(f"{n!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise RecordingFormatError(
            p,
            hl,
            f"unknown column{'s' if len(parts) > 1 else ''} {', '.join(parts)}; expected t and "
            "<sensor>_{acc,gyr,mag}_{x,y,z}, <sensor>_quat_{w,x,y,z} with sensor upper or forearm",
        )
    if "t" not in names:
        raise RecordingFormatError(p, hl, "missing required column 't' (time in seconds)")
    present = [s for s in SENSOR_NAMES if any(n.startswith(f"{s}_") for n in names)]
    if not present:
        raise RecordingFormatError(p, hl, "no sensor columns; expected upper_* and/or forearm_* columns")
    for s in present:
        need = wide_column_names(s)
        missing = [n for n in need if n not in names]
        if missing:
            raise RecordingFormatError(
                p,
                hl,
                f"sensor {s!r} is missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)}; "
                f"a sensor needs acc x,y,z and gyr x,y,z ({', '.join(need)})",
            )
        for kind, axes in (("quat", _QUAT_AXES), ("mag", _AXES)):
            cols = [f"{s}_{kind}_{a}" for a in axes]
            have = [c for c in cols if c in names]
            if have and len(have) != len(cols):
                raise RecordingFormatError(
                    p,
                    hl,
                    f"sensor {s!r} has {', '.join(have)} but not "
                    f"{', '.join(c for c in cols if c not in have)}; "
                    f"{kind} needs all of {','.join(axes)}",
                )
    arr = parse_numeric(p, names, table.data_lines, table.data_line_numbers)
    if len(arr) == 0:
        raise RecordingFormatError(p, None, "no data rows after the header")
    col = {n: k for k, n in enumerate(names)}
    lines = table.data_line_numbers

    def block(prefix: str, axes: tuple[str, ...]) -> FloatArray | None:
        if f"{prefix}_{axes[0]}" not in col:
            return None
        return arr[:, [col[f"{prefix}_{a}"] for a in axes]].copy()

    t = arr[:, col["t"]].copy()
    check_time(p, t, lines, "t")
    sensors: dict[str, SensorData] = {}
    for s in present:
        data = SensorData(
            acc_m_s2=block(f"{s}_acc", _AXES),  # type: ignore[arg-type]
            gyr_rad_s=block(f"{s}_gyr", _AXES),  # type: ignore[arg-type]
            quat_wxyz=block(f"{s}_quat", _QUAT_AXES),
            mag_uT=block(f"{s}_mag", _AXES),
        )
        check_sensor_units(p, t, data, lines, lambda kind, axis, s=s: f"{s}_{kind}_{axis}")
        sensors[s] = data
    return Recording(t=t, sensors=sensors, meta=dict(table.meta))


def write_recording(rec: Recording, path: str | os.PathLike[str]) -> None:
    """Write ``rec`` as a wide armtrack recording CSV: metadata lines, header, one row per sample.

    Floats are written with ``repr`` (shortest exact form), so :func:`read_recording` gives back the
    identical numbers. Raises ``ValueError`` for non-finite values or sensor names other than
    ``upper``/``forearm`` (the reader would reject them).
    """
    names = ["t"]
    blocks: list[FloatArray] = [np.asarray(rec.t, dtype=float)[:, None]]
    for s in rec.sensor_names:
        if s not in SENSOR_NAMES:
            raise ValueError(f"sensor name {s!r} is not one of {SENSOR_NAMES}")
        d = rec.sensors[s]
        names += wide_column_names(s, quat=d.quat_wxyz is not None, mag=d.mag_uT is not None)
        blocks += [d.acc_m_s2, d.gyr_rad_s]
        blocks += [b for b in (d.quat_wxyz, d.mag_uT) if b is not None]
    arr = np.concatenate(blocks, axis=1) if len(rec.t) else np.empty((0, len(names)))
    if not np.all(np.isfinite(arr)):
        r, c = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(
            f"row {r}, column {names[c]!r} is {arr[r, c]}; a recording holds finite numbers only"
        )
    write_lines_atomic(path, [*format_meta_lines(rec.meta), ",".join(names), *_format_rows(arr)])


# --------------------------------------------------------------------------------------------------
# Validation shared by the wide and long readers
# --------------------------------------------------------------------------------------------------


def check_time(path: Path, t: FloatArray, lines: IntArray, name: str = "t") -> None:
    """Raise unless ``t`` is strictly increasing (names both lines and both times)."""
    if len(t) < 2:
        return
    dt = np.diff(t)
    bad = np.flatnonzero(~(dt > 0))
    if len(bad):
        i = int(bad[0])
        what = "duplicate timestamp" if dt[i] == 0 else "time goes backwards"
        raise RecordingFormatError(
            path,
            int(lines[i + 1]),
            f"{what}: {name} = {t[i + 1]!r} here but {name} = {t[i]!r} at line "
            f"{int(lines[i])}; {name} must be strictly increasing",
        )


ColumnName = Callable[[str, str], str]


def check_sensor_units(
    path: Path, t: FloatArray, data: SensorData, lines: IntArray, column: ColumnName
) -> None:
    """Plausibility of one sensor's SI values; raises :class:`RecordingFormatError` on unit mistakes.

    * any ``|gyr|`` component above 35 rad/s (2000 deg/s, the Myo's full scale) -> deg/s data;
    * median ``|acc|`` near 1 -> g; near 1000 -> mg; otherwise outside 4..20 m/s^2 -> implausible;
    * gyro integrated over 0.5 s windows of slow motion rotates the measured gravity direction ~57x too
      far but agrees once divided by 57.3 -> deg/s data (catches slow motion the 35 rad/s test misses);
    * quaternion norms off 1 by more than 0.01.

    ``column(kind, axis)`` names the file column for messages, e.g. ``("gyr", "x") -> "upper_gyr_x"``.
    """
    gyr = data.gyr_rad_s
    if len(gyr):
        big = np.abs(gyr) > GYRO_MAX_RAD_S
        if big.any():
            r, c = np.argwhere(big)[0]
            raise RecordingFormatError(
                path,
                int(lines[r]),
                f"{column('gyr', _AXES[c])} = {float(gyr[r, c]):g} exceeds {GYRO_MAX_RAD_S} rad/s "
                "(2000 deg/s, the Myo's full scale): the gyro looks like deg/s; "
                "multiply by pi/180 = 0.0174533",
            )
    acc = data.acc_m_s2
    if len(acc):
        med = float(np.median(np.linalg.norm(acc, axis=1)))
        hint = None
        if 0.5 <= med <= 2.0:
            hint = "looks like g; multiply by 9.80665"
        elif 500.0 <= med <= 2000.0:
            hint = "looks like milli-g; multiply by 0.00980665"
        elif not ACC_MEDIAN_RANGE_M_S2[0] <= med <= ACC_MEDIAN_RANGE_M_S2[1]:
            hint = "an accelerometer at rest reads 9.81 m/s^2 and an arm's median stays near it"
        if hint:
            cols = ",".join(column("acc", a) for a in _AXES)
            raise RecordingFormatError(
                path,
                None,
                f"median accelerometer magnitude ({cols}) is {med:.4g}, expected about 9.81 m/s^2: {hint}",
            )
    ev = gyro_scale_evidence(t, acc, gyr)
    if ev is not None and ev.looks_like_deg_s:
        cols = ",".join(column("gyr", a) for a in _AXES)
        raise RecordingFormatError(
            path,
            None,
            f"gyro ({cols}) looks like deg/s: over {ev.windows} slow-motion windows it rotates the "
            f"measured gravity direction by the wrong amount (median error "
            f"{math.degrees(ev.err_as_is_rad):.1f} deg as rad/s, {math.degrees(ev.err_as_deg_s_rad):.1f} "
            "deg if read as deg/s); multiply by pi/180",
        )
    q = data.quat_wxyz
    if q is not None and len(q):
        off = np.abs(np.linalg.norm(q, axis=1) - 1.0) > QUAT_NORM_TOL
        if off.any():
            r = int(np.flatnonzero(off)[0])
            cols = ",".join(column("quat", a) for a in _QUAT_AXES)
            raise RecordingFormatError(
                path,
                int(lines[r]),
                f"quaternion ({cols}) has norm {np.linalg.norm(q[r]):.6g}; expected a unit "
                f"quaternion (norm 1 +- {QUAT_NORM_TOL})",
            )


@dataclass
class GyroScaleEvidence:
    """How well the gyro explains the rotation of the gravity direction, read as rad/s vs as deg/s."""

    windows: int
    err_as_is_rad: float
    err_as_deg_s_rad: float

    @property
    def looks_like_deg_s(self) -> bool:
        """Read as deg/s it fits far better (3x) and as rad/s it is clearly off (> 20 deg)."""
        return self.err_as_deg_s_rad < 0.3 * self.err_as_is_rad and self.err_as_is_rad > math.radians(20.0)


def gyro_scale_evidence(
    t: FloatArray, acc_m_s2: FloatArray, gyr: FloatArray, window_s: float = 0.5
) -> GyroScaleEvidence | None:
    """Compare gyro integration with the accelerometer's gravity direction over short windows.

    Windows of ``window_s`` where ``|acc|`` stays within 0.2 g of 1 g (slow motion: acc ~ gravity), the
    gravity direction turned by 5..90 deg and no step exceeds 3 median periods are used. In each, the
    gyro (as given, and scaled by pi/180) is integrated to predict the final gravity direction in the
    sensor frame (``g_end = conj(dq) g_start dq``); the median angular prediction errors are returned.
    ``None`` if fewer than 3 windows qualify (too little slow rotation to judge).
    """
    n = len(t)
    if n < 4:
        return None
    dt = np.diff(t)
    step = float(np.median(dt))
    if not step > 0:
        return None
    w = max(2, round(window_s / step))
    nw = (n - 1) // w
    if nw < 3:
        return None
    starts = np.arange(nw) * w
    idx = starts[:, None] + np.arange(w + 1)[None, :]
    accn = np.linalg.norm(acc_m_s2, axis=1)
    quasi = np.all(np.abs(accn[idx] - GRAVITY_M_S2) < 0.2 * GRAVITY_M_S2, axis=1)
    regular = np.all(dt[idx[:, :-1]] < 3 * step, axis=1)
    u0 = acc_m_s2[starts] / accn[starts, None]
    u1 = acc_m_s2[starts + w] / accn[starts + w, None]
    observed = _angle(u0, u1)
    sel = quasi & regular & (observed > math.radians(5.0)) & (observed < math.radians(90.0))
    if sel.sum() < 3:
        return None
    s0 = starts[sel]
    errs = []
    for scale in (1.0, math.pi / 180.0):
        q = np.tile([1.0, 0.0, 0.0, 0.0], (len(s0), 1))
        for j in range(w):
            q = qmult(q, quat_from_rotvec(gyr[s0 + j] * (scale * dt[s0 + j])[:, None]))
        pred = qrotate(qconj(q), u0[sel])
        errs.append(float(np.median(_angle(pred, u1[sel]))))
    return GyroScaleEvidence(windows=int(sel.sum()), err_as_is_rad=errs[0], err_as_deg_s_rad=errs[1])


def _angle(a: FloatArray, b: FloatArray) -> FloatArray:
    """Angle (rad) between unit-ish vectors row by row (atan2 form, accurate at small angles)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
