"""The calibration file: a small, human-readable, versioned JSON.

:func:`calibration_to_dict` / :func:`save_calibration` write ``{"version": 1, ...}`` with the
quaternions as ``[w, x, y, z]`` lists, the reference heading in degrees (``heading_ref_deg``), the
segment lengths in m, side, method and the JSON-able ``quality``; :func:`calibration_from_dict` /
:func:`load_calibration` read it back, with errors that name the file and the key.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from armtrack.kinematics.calibration.model import SIDES, Calibration

FloatArray = NDArray[np.float64]

CALIBRATION_VERSION = 1


def calibration_to_dict(cal: Calibration) -> dict[str, Any]:
    """The JSON-able form (``{"version": 1, ...}``, quaternions as ``[w, x, y, z]`` lists)."""
    return {
        "version": CALIBRATION_VERSION,
        "side": cal.side,
        "method": cal.method,
        "q_humerus_from_upper_sensor_wxyz": [round(float(v), 9) for v in cal.q_humerus_from_upper_sensor],
        "q_forearm_from_forearm_sensor_wxyz": [round(float(v), 9) for v in cal.q_forearm_from_forearm_sensor],
        "heading_ref_deg": round(math.degrees(cal.heading_ref_rad), 6),
        "upper_arm_length_m": cal.upper_arm_length_m,
        "forearm_length_m": cal.forearm_length_m,
        "quality": _jsonable(cal.quality),
    }


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, float, np.integer, np.floating)):
        f = float(v)
        return f if np.isfinite(f) else None
    return str(v)


def save_calibration(cal: Calibration, path: str | Path) -> None:
    """Write ``cal`` as a small human-readable JSON file (see :func:`calibration_to_dict`)."""
    Path(path).write_text(json.dumps(calibration_to_dict(cal), indent=2) + "\n", encoding="utf-8")


def calibration_from_dict(d: Any, source: str = "<dict>") -> Calibration:
    """Parse the JSON form; errors name ``source`` and the key expected."""
    if not isinstance(d, dict):
        raise ValueError(f'{source}: expected a JSON object with "version": {CALIBRATION_VERSION}')
    if d.get("version") != CALIBRATION_VERSION:
        raise ValueError(f"{source}: key 'version' must be {CALIBRATION_VERSION}, got {d.get('version')!r}")

    def need(key: str) -> Any:
        if key not in d:
            raise ValueError(f"{source}: missing key {key!r}")
        return d[key]

    def quat(key: str) -> FloatArray:
        v = need(key)
        try:
            q = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            q = np.zeros(0)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 0.5:
            raise ValueError(
                f"{source}: key {key!r} must be a quaternion [w, x, y, z] of 4 numbers, got {v!r}"
            )
        return q

    def num(key: str) -> float:
        v = need(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{source}: key {key!r} must be a number, got {v!r}")
        return float(v)

    side = need("side")
    if side not in SIDES:
        raise ValueError(f"{source}: key 'side' must be one of {SIDES}, got {side!r}")
    quality = d.get("quality", {})
    if not isinstance(quality, dict):
        raise ValueError(f"{source}: key 'quality' must be an object, got {quality!r}")
    try:
        return Calibration(
            q_humerus_from_upper_sensor=quat("q_humerus_from_upper_sensor_wxyz"),
            q_forearm_from_forearm_sensor=quat("q_forearm_from_forearm_sensor_wxyz"),
            heading_ref_rad=math.radians(num("heading_ref_deg")),
            upper_arm_length_m=num("upper_arm_length_m"),
            forearm_length_m=num("forearm_length_m"),
            side=side,
            method=str(d.get("method", "file")),
            quality=quality,
        )
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from exc


def load_calibration(path: str | Path) -> Calibration:
    """Read a calibration JSON written by :func:`save_calibration`; errors name the file and key."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{path}: cannot read calibration file ({exc.strerror})") from exc
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from exc
    return calibration_from_dict(d, str(path))
