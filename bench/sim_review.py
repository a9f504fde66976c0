"""A stress review of the elbow angle on the simulator: many seeded cases, bands anywhere round the arm.

``bench/sim_accuracy.py`` runs the simulator's standard motions with the default mounting. This
review draws cases the standard table does not hold: each case is a motion (the standard ones plus
four made here to stress the elbow's heading correction, below), a seed, and for half of the cases
both bands twisted about their segment by a random angle (users put Myos on with the pod anywhere
round the arm), a random carrying angle, and sometimes soft-tissue wobble. Every case is processed
offline and online from accelerometer and gyroscope alone (``process`` default method), and its
elbow-angle MAE (deg, against the simulator's truth) is written, also split into the first 15 s and
the rest (the online start-up is its own problem).

The stress motions (:data:`armtrack.sources.simulator.motions.STRESS_MOTIONS`):

- ``planar_still``: the upper arm held still (raised 20-90 deg in a random plane), the elbow flexing
  between near-straight and 90-140 deg, pronation held: planar motion, the mirror twin's home;
- ``planar_pron``: the same with pronation/supination moving with the flexion;
- ``curl_nopron``: biceps curls with the upper arm hanging still and the forearm not turning;
- ``reach_vary``: reaches in random planes and heights, the elbow extending on the way out.

Output: one JSON line per case and mode (``--out FILE``), and a summary per motion and mounting
(cases over the issue's targets, 2 deg offline and 3 deg online, and the sum of MAEs) on stdout.
Cases are drawn from ``--first-seed``; the same seeds give the same cases. Compare two versions of
the code by running this with each on ``PYTHONPATH`` and ``--compare A.jsonl B.jsonl``.

    .venv/bin/python bench/sim_review.py --cases 100 --out /tmp/review.jsonl [--modes on off]
    .venv/bin/python bench/sim_review.py --compare /tmp/base.jsonl /tmp/new.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from armtrack.pipeline.process import process_recording
from armtrack.sources.simulator import SimConfig, list_motions, simulate
from armtrack.sources.simulator.motions import STRESS_MOTIONS

#: Targets of issue 3 on the simulator: elbow-angle MAE, deg.
TARGET_DEG = {"off": 2.0, "on": 3.0}
#: The start-up window reported apart, s.
START_S = 15.0


def draw_case(seed: int) -> dict:
    """Case ``seed``: motion, mounting and sensor conditions, drawn from the seed alone."""
    rng = np.random.default_rng([7919, seed])
    motions = [m for m in list_motions() if m != "rest"] + list(STRESS_MOTIONS)
    twisted = bool(rng.random() < 0.5)
    return {
        "seed": seed,
        "motion": motions[int(rng.integers(len(motions)))],
        "twisted": twisted,
        "upper_twist_rad": float(rng.uniform(-np.pi, np.pi)) if twisted else 0.0,
        "forearm_twist_rad": float(rng.uniform(-np.pi, np.pi)) if twisted else 0.0,
        "carrying_rad": float(np.deg2rad(rng.uniform(5.0, 20.0))),
        "soft_tissue_deg": float(rng.choice([0.0, 0.0, 1.0, 2.0])),
    }


def case_config(case: dict) -> SimConfig:
    """The simulator configuration of ``case`` (sensor noise, bias and drift as the default)."""
    return (
        SimConfig()
        .with_geometry(
            upper_twist_rad=case["upper_twist_rad"],
            forearm_twist_rad=case["forearm_twist_rad"],
            carrying_rad=case["carrying_rad"],
        )
        .with_sensors(soft_tissue_deg=case["soft_tissue_deg"])
    )


def run_case(args: tuple[dict, float, tuple[str, ...]]) -> list[dict]:
    """Elbow-angle MAE of one case in each mode: whole recording, first ``START_S`` and after."""
    case, seconds, modes = args
    rec, truth = simulate(case["motion"], seconds, seed=case["seed"], config=case_config(case))
    for sensor in rec.sensors.values():
        sensor.quat_wxyz = None  # accelerometer and gyroscope alone
    truth_deg = np.degrees(truth.elbow_angle_rad)
    start = rec.t - rec.t[0] < START_S
    rows = []
    for mode in modes:
        cols = process_recording(rec, "default", online=mode == "on").columns
        err = np.abs(cols["elbow_angle_deg"] - truth_deg)
        rows.append(
            {
                **case,
                "mode": mode,
                "mae": float(np.mean(err)),
                "mae_start": float(np.mean(err[start])),
                "mae_after": float(np.mean(err[~start])) if np.any(~start) else float("nan"),
            }
        )
    return rows


def summary(rows: list[dict]) -> str:
    """Markdown: per mode, motion and mounting, cases over target / cases, and the sum of MAEs."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["mode"], r["motion"], "twisted" if r["twisted"] else "default")].append(r)
    out = ["| mode | motion | bands | over / cases | sum MAE | worst |", "|---|---|---|---|---|---|"]
    for key in sorted(groups):
        g = groups[key]
        over = sum(r["mae"] > TARGET_DEG[key[0]] for r in g)
        worst = max(g, key=lambda r: r["mae"])
        out.append(
            f"| {key[0]} | {key[1]} | {key[2]} | {over} / {len(g)} | {sum(r['mae'] for r in g):.1f} "
            f"| {worst['mae']:.1f} (seed {worst['seed']}) |"
        )
    for mode in sorted({r["mode"] for r in rows}):
        g = [r for r in rows if r["mode"] == mode]
        over = sum(r["mae"] > TARGET_DEG[mode] for r in g)
        start = sum(r["mae_start"] for r in g)
        out.append(
            f"\n{mode}: {over} of {len(g)} over {TARGET_DEG[mode]:g} deg; sum of MAE "
            f"{sum(r['mae'] for r in g):.1f} (first {START_S:g} s {start:.1f})"
        )
    return "\n".join(out)


def compare(path_a: Path, path_b: Path, margin_deg: float = 0.3) -> str:
    """Cases that moved by more than ``margin_deg`` between two runs of the same seeds."""

    def load(p: Path) -> dict:
        return {(r["seed"], r["mode"]): r for r in map(json.loads, p.read_text().splitlines())}

    a, b = load(path_a), load(path_b)
    common = sorted(set(a) & set(b))
    better = [k for k in common if b[k]["mae"] < a[k]["mae"] - margin_deg]
    worse = [k for k in common if b[k]["mae"] > a[k]["mae"] + margin_deg]
    lines = [
        f"{len(common)} case-modes in both; {len(better)} better, {len(worse)} worse by > {margin_deg} deg"
    ]
    for k in sorted(worse + better, key=lambda k: b[k]["mae"] - a[k]["mae"]):
        r = b[k]
        twists = f"{r['upper_twist_rad']:+.2f}/{r['forearm_twist_rad']:+.2f}"
        lines.append(
            f"  {k[1]} seed {k[0]} {r['motion']} twists {twists}: {a[k]['mae']:.2f} -> {r['mae']:.2f}"
            f" (first {START_S:g} s {a[k]['mae_start']:.1f} -> {r['mae_start']:.1f})"
        )
    for mode in sorted({k[1] for k in common}):
        ks = [k for k in common if k[1] == mode]
        over_a = sum(a[k]["mae"] > TARGET_DEG[mode] for k in ks)
        over_b = sum(b[k]["mae"] > TARGET_DEG[mode] for k in ks)
        lines.append(
            f"{mode}: sum {sum(a[k]['mae'] for k in ks):.1f} -> {sum(b[k]['mae'] for k in ks):.1f};"
            f" over {over_a} -> {over_b}"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", type=int, default=100)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--modes", nargs="+", choices=("on", "off"), default=["on", "off"])
    ap.add_argument("--motion", help="only the cases drawn with this motion")
    ap.add_argument("--twisted", action="store_true", help="only the cases with twisted bands")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, help="write one JSON line per case and mode")
    ap.add_argument("--compare", type=Path, nargs=2, metavar=("A", "B"), help="compare two --out files")
    args = ap.parse_args()
    if args.compare:
        print(compare(*args.compare))
        return
    cases = [draw_case(s) for s in range(args.first_seed, args.first_seed + args.cases)]
    cases = [c for c in cases if (args.motion in (None, c["motion"])) and (c["twisted"] or not args.twisted)]
    jobs = [(c, args.seconds, tuple(args.modes)) for c in cases]
    rows: list[dict] = []
    out = args.out.open("w") if args.out else None
    with ProcessPoolExecutor(args.workers) as pool:
        for case_rows in pool.map(run_case, jobs):
            rows += case_rows
            for r in case_rows:
                if out:
                    out.write(json.dumps(r) + "\n")
                    out.flush()
                print(f"seed {r['seed']} {r['motion']} {r['mode']}: {r['mae']:.2f}", file=sys.stderr)
    if out:
        out.close()
    print(summary(rows))


if __name__ == "__main__":
    main()
