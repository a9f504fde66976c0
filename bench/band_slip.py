"""A band that slides round the arm mid-session: the online elbow-angle error before and after.

    .venv/bin/python bench/band_slip.py [--seconds 400] [--at 150] [--upper-deg 25] [--forearm-deg -20]

Simulated sessions (``random`` and ``drinking``, seeds 0 and 5) with the bands' slide
(``SensorModel.slip_deg``, over 2 s) against the same sessions with the bands staying put; prints
the report's elbow-angle MAE (deg) of ``process --online`` per 50 s window (and of offline ``process``
on the sessions with the slide), and the process notes that say the axes moved (time, deg), online
or offline. Figures, never asserted (see docs/accuracy.md, "Long sessions"). ``--motions`` picks
other simulated motions (``elbow_flexion``: an upper arm hanging still, where a slide is not seen).
"""

from __future__ import annotations

import argparse
import itertools
import re
from dataclasses import replace

import numpy as np

from armtrack.pipeline.process import process_recording
from armtrack.sources.simulator import SimConfig, simulate

WINDOW_S = 50.0


def run(
    motion: str, seed: int, seconds: float, config: SimConfig, online: bool = True
) -> tuple[list[float], list[str]]:
    rec, truth = simulate(motion, seconds, seed=seed, config=config)
    for s in rec.sensors.values():
        s.quat_wxyz = None  # 6D: the onboard heading is not used
    res = process_recording(rec, "default", online=online)
    err = np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    t = res.columns["t"]
    edges = np.arange(0.0, seconds + 1e-9, WINDOW_S)
    per = [float(np.mean(err[(t >= a) & (t < b)])) for a, b in itertools.pairwise(edges)]
    return per, [n for n in res.notes if "moved by" in n]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=400.0)
    ap.add_argument("--at", type=float, default=150.0, help="when the slide starts (s)")
    ap.add_argument("--upper-deg", type=float, default=25.0)
    ap.add_argument("--forearm-deg", type=float, default=-20.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 5])
    ap.add_argument("--motions", nargs="+", default=["random", "drinking"])
    a = ap.parse_args(argv)
    base = SimConfig()
    slid = replace(
        base,
        upper_sensor=base.upper_sensor.with_(slip_deg=a.upper_deg, slip_at_s=a.at),
        forearm_sensor=base.forearm_sensor.with_(slip_deg=a.forearm_deg, slip_at_s=a.at),
    )
    n_win = int(a.seconds // WINDOW_S)
    head = " | ".join(f"{k * WINDOW_S:.0f}-{(k + 1) * WINDOW_S:.0f}" for k in range(n_win))
    print(
        f"Online elbow-angle MAE (deg) per {WINDOW_S:.0f} s; slide of {a.upper_deg:g} / {a.forearm_deg:g} deg"
    )
    print(f"(upper / forearm band) at {a.at:g} s\n")
    print(f"| motion | seed | bands | {head} | axes-moved notes |")
    print("|---|---|---|" + "---|" * n_win + "---|")
    for motion in a.motions:
        for seed in a.seeds:
            for label, cfg, online in (
                ("stay put", base, True),
                ("slide", slid, True),
                ("slide, offline", slid, False),
            ):
                per, notes = run(motion, seed, a.seconds, cfg, online)
                found = (re.search(r"moved by (\d+) deg .* (\d+) s after", n) for n in notes)
                moved = "; ".join(f"{m[1]} deg at {m[2]} s" for m in found if m) or "none"
                print(
                    f"| {motion} | {seed} | {label} | "
                    + " | ".join(f"{v:.2f}" for v in per)
                    + f" | {moved} |",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
