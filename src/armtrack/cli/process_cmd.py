"""``armtrack process``: a recording in, the arm's orientation and joint angles out, row for row."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from armtrack.cli.errors import UserError
from armtrack.cli.progress import Progress


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``process`` command."""
    p = sub.add_parser(
        "process",
        help="estimate orientations and joint angles from a recording",
        description=(
            "Read an armtrack recording (wide or long CSV, SI units) and write one result row per input "
            "row: t, upper/forearm q_world_from_sensor, the relative orientation q_upper_from_forearm, "
            "the elbow angle between the sensors' x axes (the 2017 report's definition), the upper "
            "band's roll/pitch/yaw and, with two sensors, ISB joint angles and elbow/wrist positions."
        ),
    )
    p.add_argument("recording", type=Path, help="recording CSV")
    p.add_argument("--out", required=True, type=Path, help="result CSV to write")
    p.add_argument(
        "--method",
        choices=("default", "report"),
        default="default",
        help="default: VQF 6D + arm kinematics; report: the 2017 report's Euler complementary filter",
    )
    p.add_argument(
        "--online",
        action="store_true",
        help="strictly causal, as a live session would see it (default: offline, whole recording)",
    )
    p.add_argument(
        "--orientation",
        choices=("vqf", "onboard"),
        default="vqf",
        help="default method only: per-sensor orientation from VQF 6D (default) or the onboard quaternion",
    )
    p.add_argument(
        "--calibration",
        type=Path,
        help="sensor-to-segment calibration JSON (default: calibrate from the recording; "
        "with --online: the default Myo mounting)",
    )
    p.add_argument("--save-calibration", type=Path, help="write the calibration used to this JSON file")
    p.add_argument("--side", choices=("right", "left"), default="right", help="arm wearing the bands")
    p.add_argument("--height-m", type=float, help="body height for default segment lengths (m; default 1.75)")
    p.add_argument(
        "--joint",
        choices=("elbow", "hinge"),
        default="elbow",
        help="joint model for the heading-drift correction: elbow = flexion + pronation (2 DoF, "
        "a forearm-worn band; default; where a hinge explains the motion better it is used instead, "
        "and a note says so: offline for the recording, online for the stretches where the last "
        "minute was a hinge), hinge = 1 DoF only (IMUs not worn like a Myo on a joint that moves as "
        "a hinge)",
    )
    p.add_argument(
        "--no-heading-correction",
        action="store_true",
        help="keep each sensor's own 6D heading (the relative heading then drifts)",
    )
    p.add_argument(
        "--forearm-lag",
        default="auto",
        metavar="auto|MS",
        help="how late the forearm band's stream is against the upper band's, in ms (negative: early); "
        "auto (default): found from the joint centre's acceleration (where both segments turn) and "
        "applied where the recording determines it (at least 10 ms, its parts agreeing; --online: from "
        "10 s on), a note says what was found; 0: pair the streams as stamped. Default method with two "
        "sensors only",
    )
    p.add_argument("--quiet", action="store_true", help="no progress or summary output")
    p.set_defaults(func=run)


def forearm_lag_s(text: str) -> float | None:
    """``--forearm-lag``'s value in seconds (None for ``auto``)."""
    if text.strip().lower() == "auto":
        return None
    try:
        ms = float(text)
    except ValueError:
        raise UserError(f"--forearm-lag takes auto or a lag in ms (e.g. 12.5 or -8), got {text!r}") from None
    if not np.isfinite(ms) or abs(ms) > 1000.0:
        raise UserError(f"--forearm-lag must be auto or a lag in ms within +-1000, got {text!r}")
    return ms * 1e-3


def run(args: argparse.Namespace) -> int:
    """Read, process, write, summarise."""
    from armtrack.cli.files import check_output_file, load_recording
    from armtrack.core.recording_csv import write_table_csv
    from armtrack.pipeline.process import process_recording

    rec = load_recording(args.recording)

    check_output_file(args.out, args.recording, args.calibration)
    if args.save_calibration is not None:
        check_output_file(args.save_calibration, args.recording, args.out, option="--save-calibration")
    calibration = None
    if args.calibration is not None:
        from armtrack.kinematics.calibration.io import load_calibration

        try:
            calibration = load_calibration(args.calibration)
        except FileNotFoundError as exc:
            raise UserError(f"no such calibration file: {args.calibration}") from exc
        except ValueError as exc:
            raise UserError(str(exc)) from exc
    lag_s = forearm_lag_s(args.forearm_lag)
    if args.height_m is not None and not 0.5 < args.height_m < 2.5:
        raise UserError(f"--height-m must be a body height in metres (0.5-2.5), got {args.height_m}")
    progress = Progress(f"processing {args.recording.name}", quiet=args.quiet)
    try:
        result = process_recording(
            rec,
            method=args.method,
            online=args.online,
            orientation=args.orientation,
            progress=progress,
            calibration=calibration,
            side=args.side,
            height_m=args.height_m,
            joint=args.joint,
            heading_correction=not args.no_heading_correction,
            forearm_lag_s=lag_s,
        )
    except ValueError as exc:
        raise UserError(f"{args.recording}: {exc}") from exc
    if args.save_calibration is not None:
        if result.calibration is None:
            raise UserError("no calibration to save: the recording has only one sensor")
        from armtrack.kinematics.calibration.io import save_calibration

        save_calibration(result.calibration, args.save_calibration)
    progress.done()
    # the notes travel with the result (also under --quiet): one "# note_K: ..." header line each
    notes = {f"note_{k}": " ".join(n.split()) for k, n in enumerate(result.notes, start=1)}
    write_table_csv(args.out, result.columns, meta={**result.meta, "source": str(args.recording), **notes})
    if not args.quiet:
        _summary(result.columns, result.notes)
    return 0


def _summary(cols: dict[str, np.ndarray], notes: list[str]) -> None:
    n = len(cols["t"])
    lines = [f"{n} rows, {cols['t'][-1] - cols['t'][0]:.1f} s"]
    for name in ("elbow_angle_deg", "elbow_flexion_deg", "elbow_pronation_deg", "shoulder_elevation_deg"):
        if name in cols and np.isfinite(cols[name]).any():
            v = cols[name]
            lines.append(f"{name}: min {np.nanmin(v):.1f}, max {np.nanmax(v):.1f}, mean {np.nanmean(v):.1f}")
    for note in notes:
        lines.append(f"note: {note}")
    print("\n".join(lines))
