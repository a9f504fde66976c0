"""``armtrack demo``: the web app on two simulated Myos (the README's main command)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from armtrack.cli.errors import UserError

if TYPE_CHECKING:
    from armtrack.pipeline.live_sources import SimLiveSource


def add_server_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``demo`` and ``live``: where to serve and whether to open a browser."""
    p.add_argument("--port", type=int, default=8080, help="TCP port of the web app (default: 8080)")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface to serve on (default: 127.0.0.1, this machine only); any other needs a token",
    )
    p.add_argument(
        "--token",
        default=None,
        help="access token required on a non-loopback --host (default: a random one, printed in the URL)",
    )
    p.add_argument("--no-browser", action="store_true", help="do not open a browser tab")
    p.add_argument(
        "--recordings",
        default="recordings",
        help="folder for the Record button's files (default: recordings)",
    )


def check_server_args(args: argparse.Namespace) -> None:
    """Reject impossible ports before starting anything."""
    if not 0 < args.port < 65536:
        raise UserError(f"--port {args.port}: expected a TCP port 1..65535")
    if args.token is not None and len(args.token) < 8:
        raise UserError("--token: use at least 8 characters")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``demo`` command."""
    p = sub.add_parser(
        "demo",
        help="the live 3D arm, angle plots and buttons on two simulated Myos (no hardware needed)",
        description=(
            "Serve the armtrack web app on two simulated Myos moving a simulated arm in real time at "
            "50 Hz (noise, drifting gyro bias, jitter, dropped packets), and open it in the browser. "
            "Same app as 'armtrack live'."
        ),
    )
    add_server_options(p)
    p.add_argument("--seed", type=int, default=0, help="simulator seed (default: 0)")
    p.set_defaults(func=run)


#: The demo's packet losses per band: single packets, and bursts (mean 5 packets) starting per packet.
DEMO_DROP_PROB = 0.01
DEMO_BURST_PROB = 0.002


def demo_source(seed: int, seconds: float | None = None) -> SimLiveSource:
    """The demo's two simulated Myos: the simulator's defaults, plus packets lost as two real bands on
    one radio lose them (about 2 %: single losses and bursts of 5 on average; the real Myo Data
    Capture sessions lost 0-17 %)."""
    from armtrack.pipeline.live_sources import SimLiveSource
    from armtrack.sources.simulator import SimConfig

    config = SimConfig().with_sensors(drop_prob=DEMO_DROP_PROB, burst_prob=DEMO_BURST_PROB)
    return SimLiveSource(seed=seed, seconds=seconds, config=config)


def run(args: argparse.Namespace) -> int:
    """Serve the app on the simulator until Ctrl-C."""
    check_server_args(args)
    from armtrack.app.main import run_app

    seed = args.seed

    def source() -> SimLiveSource:
        return demo_source(seed)

    source.__name__ = "sim"
    run_app(
        source,
        host=args.host,
        port=args.port,
        show=not args.no_browser,
        token=args.token,
        recordings_dir=args.recordings,
    )
    return 0
