"""``armtrack demo`` / ``armtrack live`` argument handling (the servers themselves: test_browser_demo)."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from armtrack.cli import demo_cmd, live_cmd
from armtrack.cli.errors import UserError


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="armtrack")
    sub = p.add_subparsers(dest="command")
    demo_cmd.register(sub)
    live_cmd.register(sub)
    return p


def test_defaults_serve_on_loopback_with_a_browser() -> None:
    a = parser().parse_args(["demo"])
    assert (a.host, a.port, a.no_browser, a.token) == ("127.0.0.1", 8080, False, None)
    assert a.func is demo_cmd.run
    b = parser().parse_args(["live", "--scan", "--no-browser", "--port", "9001"])
    assert b.scan and b.no_browser and b.port == 9001 and b.func is live_cmd.run


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["demo", "--port", "0"], "--port 0"), (["demo", "--token", "short"], "at least 8")],
)
def test_bad_server_options_are_user_errors(argv: list[str], message: str) -> None:
    args = parser().parse_args(argv)
    with pytest.raises(UserError, match=message):
        args.func(args)


def test_help_texts_name_the_options(capsys: pytest.CaptureFixture[str]) -> None:
    for cmd in ("demo", "live"):
        with pytest.raises(SystemExit):
            parser().parse_args([cmd, "--help"])
        out = capsys.readouterr().out
        assert "--no-browser" in out and "--token" in out and "127.0.0.1" in out
    with pytest.raises(SystemExit):
        parser().parse_args(["live", "--help"])
    assert "--scan" in capsys.readouterr().out


def test_the_demos_simulated_myos_lose_packets_as_real_ones_do() -> None:
    """About 2 % per band (``--help`` says "dropped packets"), each band on its own."""
    src = demo_cmd.demo_source(seed=0, seconds=60.0)
    times: dict[str, list[float]] = {"upper": [], "forearm": []}
    for s in src._samples():
        times[s.sensor].append(s.t_s)
    for name, t in times.items():
        steps = np.diff(t)
        lost = float(np.sum(np.maximum(np.round(steps / 0.02), 1) - 1)) / (len(t) + 1)
        assert 0.005 < lost < 0.05, (name, lost)
    assert times["upper"] != times["forearm"]
