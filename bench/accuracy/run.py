"""Real-data accuracy benchmark: armtrack (offline and online) beside the anchors, run in the same go.

    python -m bench.accuracy [--out DIR] [--only diodem|openaxes|broad] [--no-ring] [--no-sync]
                             [--instant-sync] [--no-other-pairs]

Prints a markdown table per dataset (one row per pair / run, one column per method; deg) and saves a
bar plot ``accuracy.png`` in ``--out`` (default ``bench/accuracy/out``). Metrics as in
``../shared/data/README.md``: DIODEM = mean angle of the relative-orientation error quaternion after
5 s; OpenAXES = mean |joint-angle error| after 5 s; BROAD = 6D inclination RMSE over movement phases.
On DIODEM the report's method (Euler angles, arm vectors) is scored by its arm-vector angle (between
the two sensors' x axes) against the same angle of the truth; on OpenAXES, whose IMU-to-link alignment
is unknown, by the joint angle of its relative orientation like every other method (the data README).
DIODEM's seg1-seg2, a ball joint in trial1, gets a table of its own (``--no-other-pairs`` skips it):
not one of the issue's pairs, it shows what each correction does where its joint model fails.
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from pathlib import Path

import numpy as np
from bench.accuracy import anchors, data, metrics

from armtrack.core.quat import qrotate

#: RING figures from ../shared/data/README.md (deg) — reported there, NOT run here; never scored as ours.
RING_REPORTED = {
    "diodem rigid s2-s3": 5.9,
    "diodem rigid s3-s4": 2.5,
    "diodem rigid s4-s5": 3.2,
    "diodem foam s2-s3": 8.9,
    "diodem foam s3-s4": 5.1,
    "diodem foam s4-s5": 5.8,
    "openaxes circle-100": 2.11,
    "openaxes circle-150": 2.44,
    "openaxes circle-250": 2.50,
}
RING_REPORTED_COL = "ring (README, reported, not run here)"
PAIR_METHODS = (
    "vqf",
    "vqf_1d_corr",
    "ring",
    "report",
    "armtrack_offline_heading",
    "armtrack_online_heading",
    "armtrack_offline",
    "armtrack_online",
    "armtrack_online_known_axes",
    "armtrack_process_default",
    "armtrack_online_default",
)


def _arm_vector_error_deg(tr: data.PairTrial, q_u, q_f) -> float:
    ex = np.array([1.0, 0.0, 0.0])

    def ang(a, b):
        return np.arccos(np.clip(np.sum(qrotate(a, ex) * qrotate(b, ex), axis=1), -1, 1))

    err = np.abs(ang(q_u, q_f) - ang(tr.q_true_upper, tr.q_true_forearm))
    m = tr.valid & (tr.t >= tr.t[0] + metrics.SKIP_S)
    return float(np.rad2deg(np.mean(err[m])))


def score_pair(tr: data.PairTrial, method: str) -> float:
    fn = {
        "vqf": anchors.vqf_pair,
        "vqf_1d_corr": anchors.vqf_1d_corr,
        "ring": anchors.ring_pair,
        "report": anchors.report,
        "armtrack_offline": anchors.armtrack_offline,
        "armtrack_online": anchors.armtrack_online,
        "armtrack_offline_heading": anchors.armtrack_offline_heading,
        "armtrack_online_heading": anchors.armtrack_online_heading,
        "armtrack_online_known_axes": anchors.armtrack_online_known_axes,
        "armtrack_process_default": anchors.armtrack_process_default,
        "armtrack_online_default": anchors.armtrack_online_default,
    }[method]
    q_u, q_f = fn(tr)
    if method == "report" and tr.metric == "relative":
        # DIODEM: the report gives no full relative orientation, only its arm-vector angle (README)
        return _arm_vector_error_deg(tr, q_u, q_f)
    f = metrics.relative_error_deg if tr.metric == "relative" else metrics.joint_angle_error_deg
    return f(tr.t, q_u, q_f, tr.q_true_upper, tr.q_true_forearm, tr.valid)


def run_pairs(trials: list[data.PairTrial], methods: tuple[str, ...]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for tr in trials:
        row = {}
        for m in methods:
            t0 = time.perf_counter()
            try:
                row[m] = score_pair(tr, m)
            except Exception as exc:  # an anchor that fails is reported, not fatal
                print(f"# {tr.name} / {m} failed: {exc!r}", file=sys.stderr)
                traceback.print_exc(limit=2, file=sys.stderr)
                row[m] = float("nan")
            print(
                f"# {tr.name:24s} {m:18s} {row[m]:7.2f} deg ({time.perf_counter() - t0:.1f} s)",
                file=sys.stderr,
            )
        if "ring" not in row:
            row[RING_REPORTED_COL] = RING_REPORTED.get(tr.name, float("nan"))
        out[tr.name] = row
    return out


def run_broad() -> dict[str, dict[str, float]]:
    import vqf

    from armtrack.estimation.vqf_estimator import VqfEstimator, offline_orientation

    rows: dict[str, dict[str, float]] = {}
    for tr in data.load_broad():
        dt = float(np.median(np.diff(tr.t)))
        res = {}
        acc, gyr = np.ascontiguousarray(tr.imu.acc), np.ascontiguousarray(tr.imu.gyr)
        # anchors: the vqf package called directly, its default parameters
        q_off = vqf.offlineVQF(gyr, acc, None, dt)["quat6D"]
        q_on = vqf.VQF(dt).updateBatch(gyr, acc)["quat6D"]
        res["offline_vqf"] = metrics.inclination_rmse_deg(q_off, tr.q_true, tr.movement)
        res["vqf"] = metrics.inclination_rmse_deg(q_on, tr.q_true, tr.movement)
        try:
            q_m = anchors.madgwick_6d(tr.imu.acc, tr.imu.gyr, dt)
            res["madgwick"] = metrics.inclination_rmse_deg(q_m, tr.q_true, tr.movement)
        except Exception as exc:
            print(f"# madgwick failed on {tr.name}: {exc!r}", file=sys.stderr)
            res["madgwick"] = float("nan")
        # armtrack's own estimator path (offline for files, causal live), run here, not assumed equal
        q_a_off = offline_orientation(tr.imu.acc, tr.imu.gyr, dt)
        q_a_on = VqfEstimator(dt).process(tr.imu.acc, tr.imu.gyr)
        res["armtrack_offline"] = metrics.inclination_rmse_deg(q_a_off, tr.q_true, tr.movement)
        res["armtrack_online"] = metrics.inclination_rmse_deg(q_a_on, tr.q_true, tr.movement)
        rows[f"{tr.group}: {tr.name}"] = res
    for group in ("undisturbed", "disturbed"):
        sel = [v for k, v in rows.items() if k.startswith(group)]
        if sel:
            rows[f"**mean {group}**"] = {m: float(np.mean([s[m] for s in sel])) for m in sel[0]}
    return rows


def markdown(title: str, rows: dict[str, dict[str, float]]) -> str:
    methods = list(next(iter(rows.values())).keys())
    lines = [f"### {title}", "", "| pair | " + " | ".join(methods) + " |", "|---" * (len(methods) + 1) + "|"]
    for name, row in rows.items():
        lines.append(f"| {name} | " + " | ".join(f"{row[m]:.2f}" for m in methods) + " |")
    return "\n".join(lines) + "\n"


def verdict(rows: dict[str, dict[str, float]]) -> str:
    """Per pair: best anchor, armtrack offline / online and whether the targets are met."""
    anchor_names = [m for m in ("vqf", "vqf_1d_corr", "ring", "report")]  # measured only
    lines = [
        "| pair | best anchor | offline (<= 0.8x) | online (<= 1x) | online, known axes (<= 1x) |",
        "|---|---|---|---|---|",
    ]
    for name, row in rows.items():
        vals = {m: row[m] for m in anchor_names if m in row and np.isfinite(row[m])}
        if not vals:
            continue
        best_m = min(vals, key=vals.get)
        best = vals[best_m]
        off, on = row.get("armtrack_offline", np.nan), row.get("armtrack_online", np.nan)
        known = row.get("armtrack_online_known_axes", np.nan)
        lines.append(
            f"| {name} | {best:.2f} ({best_m}) | {off:.2f} {'ok' if off <= 0.8 * best else 'MISS'} |"
            f" {on:.2f} {'ok' if on <= best else 'MISS'} | {known:.2f} {'ok' if known <= best else 'MISS'} |"
        )
    return "\n".join(lines) + "\n"


def plot(all_rows: dict[str, dict[str, dict[str, float]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(all_rows)
    fig, axes = plt.subplots(n, 1, figsize=(11, 3.2 * n), squeeze=False)
    for ax, (title, rows) in zip(axes[:, 0], all_rows.items(), strict=True):
        names = list(rows)
        methods = list(next(iter(rows.values())).keys())
        x = np.arange(len(names))
        w = 0.8 / len(methods)
        for i, m in enumerate(methods):
            ax.bar(x + i * w, [rows[k][m] for k in names], w, label=m)
        ax.set_xticks(x + 0.4 - w / 2, names, rotation=15, fontsize=7)
        ax.set_ylabel("error, deg")
        ax.set_title(title)
        ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "out")
    ap.add_argument("--only", choices=("diodem", "openaxes", "broad"))
    ap.add_argument(
        "--data",
        type=Path,
        help=f"the recordings' folder (default $ARMTRACK_DATA or {data.DATA_ROOT}); every DIODEM trial, "
        "OpenAXES run and BROAD file found there is scored",
    )
    ap.add_argument("--no-ring", action="store_true", help="skip RING even if imt-ring is installed")
    ap.add_argument(
        "--no-sync",
        action="store_true",
        help="DIODEM: do not shift the optical truth by the estimated clock offset",
    )
    ap.add_argument(
        "--instant-sync",
        action="store_true",
        help="DIODEM: align the truth to gyroscope samples read as instantaneous (the old alignment, "
        "dt/2 earlier than the estimators' interval convention)",
    )
    ap.add_argument(
        "--no-other-pairs",
        dest="other_pairs",
        action="store_false",
        help="DIODEM: skip seg1-seg2 (a ball joint in trial1, where no hinge or elbow model holds)",
    )
    args = ap.parse_args(argv)
    if args.data is not None:
        data.DATA_ROOT = args.data
    if not data.available():
        print(f"data directory {data.DATA_ROOT} not found", file=sys.stderr)
        return 2
    methods = tuple(m for m in PAIR_METHODS if m != "ring" or (not args.no_ring and anchors.ring_available()))
    results: dict[str, dict[str, dict[str, float]]] = {}
    if args.only in (None, "diodem"):
        sync = not args.no_sync
        for trial in data.diodem_trials():
            for rigid, label in ((True, "rigid IMUs"), (False, "foam-mounted IMUs")):
                if trial not in data.diodem_trials(rigid):
                    print(f"# DIODEM {trial}: no {label} file, skipped", file=sys.stderr)
                    continue
                trials = data.load_diodem(rigid, trial, sync=sync, interval_convention=not args.instant_sync)
                off = trials[0].meta["sync_offset_ms"]
                state = "removed" if sync else "kept"
                title = f"DIODEM {trial}, {label} (100 Hz, optical clock offset {off} ms {state})"
                results[title] = run_pairs(trials, methods)
                if args.other_pairs:
                    other = data.load_diodem(
                        rigid,
                        trial,
                        sync=sync,
                        interval_convention=not args.instant_sync,
                        pairs=data.DIODEM_OTHER_PAIRS,
                    )
                    title = f"DIODEM {trial}, {label}, seg1-seg2 (a ball joint in trial1: no hinge, no elbow)"
                    results[title] = run_pairs(other, methods)
    if args.only in (None, "openaxes") and data.openaxes_runs():
        results["OpenAXES (joint-angle error)"] = run_pairs(data.load_openaxes(), methods)
    if args.only in (None, "broad"):
        results["BROAD (6D inclination RMSE)"] = run_broad()
    results = {title: rows for title, rows in results.items() if rows}
    if not results:
        print(f"no recordings found under {data.DATA_ROOT}", file=sys.stderr)
        return 2
    for title, rows in results.items():
        print(markdown(title, rows))
        if not title.startswith("BROAD"):
            print(verdict(rows))
    png = args.out / "accuracy.png"
    plot(results, png)
    print(f"plot saved to {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
