"""Throughput of ``armtrack process`` on a one-hour two-sensor recording at 50 Hz.

Prints sample pairs per second for each method and the ratio of each to VQF's own batch call alone
on the same data (two sensors), measured side by side in one run. Target: the default pipeline
(offline: offline VQF + heading correction + calibration + angles) costs at most 2x VQF's own offline
batch call, ``offlineVQF`` (the arm layer is never the bottleneck); the verdict is printed. ``--online``
is reported as the share of the live sample period it uses per sample pair.

    .venv/bin/python bench/throughput.py [--seconds 3600] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import vqf

from armtrack.pipeline.process import process_recording
from armtrack.sources.simulator import simulate


def _best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=3600.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    t0 = time.perf_counter()
    rec, _ = simulate("random", args.seconds, seed=1)
    print(
        f"simulated {len(rec)} sample pairs ({args.seconds:.0f} s at {rec.rate_hz:.0f} Hz) in "
        f"{time.perf_counter() - t0:.1f} s"
    )
    dt = rec.dt_s

    def vqf_batch_online() -> None:
        for s in rec.sensors.values():
            vqf.VQF(dt).updateBatch(np.ascontiguousarray(s.gyr_rad_s), np.ascontiguousarray(s.acc_m_s2))

    def vqf_offline() -> None:
        for s in rec.sensors.values():
            vqf.offlineVQF(np.ascontiguousarray(s.gyr_rad_s), np.ascontiguousarray(s.acc_m_s2), None, dt)

    runs = {
        "VQF updateBatch alone (2 sensors)": vqf_batch_online,
        "VQF offlineVQF alone (2 sensors)": vqf_offline,
        "armtrack process --method default": lambda: process_recording(rec, "default", online=False),
        "armtrack process --method default --online": lambda: process_recording(rec, "default", online=True),
        "armtrack process --method report": lambda: process_recording(rec, "report"),
    }
    # interleaved (one round of every run, ``--repeat`` rounds; the best of each): the ratios compare
    # runs made under the same machine load, which on a shared machine drifts over minutes; the slow
    # --online run (~1 min per hour of data) once, after the rounds
    slow = "armtrack process --method default --online"
    times = {name: float("inf") for name in runs}
    for _ in range(args.repeat):
        for name, fn in runs.items():
            if name != slow:
                times[name] = min(times[name], _best_of(fn, 1))
    times[slow] = _best_of(runs[slow], 1)
    base_online = times["VQF updateBatch alone (2 sensors)"]
    base_offline = times["VQF offlineVQF alone (2 sensors)"]
    n = len(rec)
    print("\n| run | seconds | sample pairs/s | ratio to VQF updateBatch | ratio to offlineVQF |")
    print("|---|---:|---:|---:|---:|")
    for name, sec in times.items():
        print(f"| {name} | {sec:.2f} | {n / sec:,.0f} | {sec / base_online:.2f} | {sec / base_offline:.2f} |")
    ratio = times["armtrack process --method default"] / base_offline
    verdict = "met" if ratio <= 2.0 else "MISSED"
    print(f"\ntarget (the default pipeline, offline): <= 2x offlineVQF alone: {ratio:.2f}x, {verdict}")
    per_pair_us = times["armtrack process --method default --online"] / n * 1e6
    budget_us = rec.dt_s * 1e6
    print(
        f"--online (live use): {per_pair_us:.1f} us per sample pair ="
        f" {100 * per_pair_us / budget_us:.2f} % of"
        f" the {budget_us / 1e3:.0f} ms sample period; its heading corrector is a per-sample causal filter in"
        " Python, so --online has no batch-speed target (it is "
        f"{times['armtrack process --method default --online'] / base_online:.0f}x VQF updateBatch)"
    )


if __name__ == "__main__":
    main()
