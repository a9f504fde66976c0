"""Frames for the replay page: from a result table (``armtrack process`` output) or a raw recording.

A file with result columns (``upper_quat_w`` ... without raw ``*_acc_*`` columns) is shown as it is;
a raw recording (wide CSV or the recorder's long format) is run through the live solver sample by
sample (the same numbers the live view would have shown), one frame per forearm sample.
"""

from __future__ import annotations

from pathlib import Path

from armtrack.core.frame import ArmFrame, frames_from_table
from armtrack.pipeline.live_solver import VqfArmSolver, feed_in_order
from armtrack.pipeline.live_sources import load_recording_file, samples_from_recording


def _is_result_table(path: Path) -> bool:
    with path.open(encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if line.startswith("#") or not line.strip():
                continue
            names = {n.strip() for n in line.split(",")}
            return "upper_quat_w" in names and not any(n.endswith("_acc_x") for n in names)
    return False


def load_replay_frames(path: str | Path) -> list[ArmFrame]:
    """All frames of ``path`` (see module docstring); raises ``FileNotFoundError`` / ``ValueError``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    if _is_result_table(path):
        from armtrack.core.recording_csv import read_table_csv

        table, meta = read_table_csv(path)
        return list(frames_from_table(table, calibrated=meta.get("calibrated", "") == "true"))
    rec = load_recording_file(path)
    solver = VqfArmSolver(rec.dt_s)
    frames: list[ArmFrame] = []
    trigger = "forearm" if "forearm" in rec.sensors else "upper"
    for s in feed_in_order(solver, samples_from_recording(rec)):
        if s.sensor == trigger:
            f = solver.frame(s.t_s)
            f.upper_connected = solver.ready("upper")
            f.forearm_connected = solver.ready("forearm")
            frames.append(f)
    if not frames:
        raise ValueError(f"{path}: no samples to replay")
    return frames
