"""``armtrack calibrate``: a sensor-to-segment calibration JSON from a recording.

The user marks the parts of a recording where they held a static pose or made a functional movement
(``--hanging 0:3`` = from 0 s to 3 s); without any, the calibration comes from the recording's
natural motion (the same automatic calibration ``armtrack process`` uses). The JSON is what
``armtrack process --calibration`` and the live app read.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from armtrack.cli.errors import UserError


def _interval(text: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected START:END in seconds, e.g. 0:3, got {text!r}") from exc
    if not b > a:
        raise argparse.ArgumentTypeError(f"END must be after START in {text!r}")
    return a, b


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` command."""
    p = sub.add_parser(
        "calibrate",
        help="make a sensor-to-segment calibration JSON from a recording",
        description=(
            "Calibrate where the two bands sit on the arm from parts of a recording: static poses "
            "(--hanging: arm hanging, elbow straight; --tpose: arm out to the side, palm down) and "
            "functional movements (--flexion: elbow flexion-extension; --pronation: forearm "
            "rotation). Intervals are START:END in seconds of the recording's time. With none given, "
            "the calibration comes from the recording's natural motion. Writes a small JSON for "
            "'armtrack process --calibration'."
        ),
    )
    p.add_argument("recording", type=Path, help="two-sensor recording CSV")
    p.add_argument("--out", required=True, type=Path, help="calibration JSON to write")
    for name, what in (
        ("hanging", "arm hanging still, elbow extended"),
        ("tpose", "arm abducted 90 deg, elbow extended, palm down, still"),
        ("flexion", "elbow flexion-extension movements"),
        ("pronation", "forearm pronation-supination movements"),
    ):
        p.add_argument(f"--{name}", type=_interval, metavar="START:END", help=what)
    p.add_argument("--side", choices=("right", "left"), default="right", help="arm wearing the bands")
    p.add_argument("--height-m", type=float, default=None, help="body height for segment lengths (m)")
    p.add_argument(
        "--forearm-lag",
        default="auto",
        metavar="auto|MS",
        help="how late the forearm band's stream is against the upper band's, in ms (negative: early); "
        "auto (default): found from the joint centre's acceleration and applied where the recording "
        "determines it, as 'armtrack process' does; 0: pair the streams as stamped",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Read the recording, calibrate, write the JSON and print what was found."""
    from armtrack.cli.files import load_recording
    from armtrack.cli.process_cmd import forearm_lag_s
    from armtrack.kinematics import calibration as C
    from armtrack.pipeline.process import heading_consistent_orientations, paired_at_lag

    rec = load_recording(args.recording)
    if not {"upper", "forearm"} <= set(rec.sensors):
        raise UserError(f"{args.recording}: calibration needs both sensors, the file has {rec.sensor_names}")
    rec, lag_notes = paired_at_lag(rec, forearm_lag_s(args.forearm_lag))
    for note in lag_notes:
        print(f"note: {note}")
    q_u, q_f = heading_consistent_orientations(rec)

    def part(interval: tuple[float, float], name: str) -> np.ndarray:
        mask = (rec.t >= interval[0]) & (rec.t <= interval[1])
        if mask.sum() < 10:
            raise UserError(
                f"--{name} {interval[0]:g}:{interval[1]:g}: fewer than 10 samples in that interval "
                f"(the recording spans {rec.t[0]:.2f} to {rec.t[-1]:.2f} s)"
            )
        return mask

    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    try:
        if not any((args.hanging, args.tpose, args.flexion, args.pronation)):
            cal = C.auto_calibration(rec, q_u, q_f, side=args.side)
        else:
            cal = C.Calibration(side=args.side)
            if args.hanging and args.tpose:
                h, tp = part(args.hanging, "hanging"), part(args.tpose, "tpose")
                cal = C.calibrate_two_poses(
                    (su.acc_m_s2[h], sf.acc_m_s2[h]),
                    (su.acc_m_s2[tp], sf.acc_m_s2[tp]),
                    q_u[tp],
                    side=args.side,
                )
            elif args.hanging or args.tpose:
                pose = "hanging" if args.hanging else "tpose"
                m = part(args.hanging or args.tpose, pose)
                cal = C.calibrate_static(pose, su.acc_m_s2[m], sf.acc_m_s2[m], q_u[m], q_f[m], side=args.side)
            movements = {}
            for name in ("flexion", "pronation"):
                interval = getattr(args, name)
                if interval:
                    m = part(interval, name)
                    movements[name] = {
                        "gyr_upper": su.gyr_rad_s[m],
                        "gyr_forearm": sf.gyr_rad_s[m],
                        "acc_upper": su.acc_m_s2[m],
                        "acc_forearm": sf.acc_m_s2[m],
                        "q_world_from_upper": q_u[m],
                        "q_world_from_forearm": q_f[m],
                    }
            if movements:
                cal = C.calibrate_functional(**movements, base=cal, side=args.side)
    except ValueError as exc:
        raise UserError(f"{args.recording}: {exc}") from exc
    if args.height_m is not None:
        cal = cal.with_lengths(height_m=args.height_m)
    from armtrack.cli.files import check_output_file

    check_output_file(args.out, args.recording)
    C.save_calibration(cal, args.out)
    print(f"calibration ({cal.method}) written to {args.out}")
    message = cal.quality.get("message")
    if message:
        print(f"note: {message}")
    print(
        json.dumps({k: v for k, v in cal.quality.items() if k != "message"}, indent=None, default=str)[:400]
    )
    return 0
