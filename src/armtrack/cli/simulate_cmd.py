"""``armtrack simulate``: a recording of two simulated Myos on a moving arm, with its ground truth."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from armtrack.cli.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` command."""
    from armtrack.sources.simulator import list_motions
    from armtrack.sources.simulator.motions import list_stress_motions

    p = sub.add_parser(
        "simulate",
        help="simulate two Myos on an arm performing a named motion",
        description=(
            "Simulate an arm (3-DoF shoulder, elbow flexion, forearm pronation) performing a named, "
            "seeded motion, with one Myo-like IMU per segment (50 Hz, jitter, noise, drifting gyro "
            "bias, quantisation, saturation, onboard quaternion with drifting yaw). Writes an armtrack "
            "recording CSV (SI units) and, optionally, the ground truth."
        ),
    )
    p.add_argument(
        "--motion",
        default="random",
        choices=list_motions() + list_stress_motions(),
        help="motion to perform (default: random; the last four stress the elbow's heading correction)",
    )
    p.add_argument("--seconds", type=float, default=30.0, help="duration in seconds (default: 30)")
    p.add_argument("--out", required=True, type=Path, help="recording CSV to write")
    p.add_argument("--truth", type=Path, help="also write the ground truth CSV here")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument(
        "--yaw-drift-deg-min",
        type=float,
        default=None,
        help="drift rate of the onboard quaternion's yaw, deg/min (default: the simulator's)",
    )
    p.add_argument("--drop", type=float, default=None, help="probability of a dropped packet (default: none)")
    for band in ("upper", "forearm"):
        p.add_argument(
            f"--slip-{band}-deg",
            type=float,
            default=0.0,
            help=f"the {band} band turns round its segment's long axis by this angle, deg (default: 0)",
        )
    p.add_argument(
        "--slip-at-s",
        type=float,
        default=None,
        help="when the slide starts, s (it lasts 2 s; default: half way through the session)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Simulate and write the files."""
    from armtrack.cli.files import check_output_file
    from armtrack.core.recording_csv import write_recording, write_table_csv
    from armtrack.sources.simulator import SimConfig, simulate, truth_to_table

    if args.seconds <= 0:
        raise UserError(f"--seconds must be positive, got {args.seconds}")
    config = SimConfig()
    if args.yaw_drift_deg_min is not None:
        config = config.with_sensors(onboard_yaw_drift_deg_min=args.yaw_drift_deg_min)
    if args.drop is not None:
        if not 0 <= args.drop < 1:
            raise UserError(f"--drop must be a probability in [0, 1), got {args.drop}")
        config = config.with_sensors(drop_prob=args.drop)
    slip_at_s = args.seconds / 2 if args.slip_at_s is None else args.slip_at_s
    if not 0 <= slip_at_s < args.seconds:
        raise UserError(f"--slip-at-s must lie in [0, --seconds), got {slip_at_s}")
    config = replace(
        config,
        upper_sensor=config.upper_sensor.with_(slip_deg=args.slip_upper_deg, slip_at_s=slip_at_s),
        forearm_sensor=config.forearm_sensor.with_(slip_deg=args.slip_forearm_deg, slip_at_s=slip_at_s),
    )
    rec, truth = simulate(args.motion, args.seconds, seed=args.seed, config=config)
    check_output_file(args.out)
    if args.truth:
        check_output_file(args.truth, args.out, option="--truth")
    write_recording(rec, args.out)
    if args.truth:
        write_table_csv(
            args.truth, truth_to_table(truth), meta={"source": "simulator", "motion": args.motion}
        )
    return 0
