"""Accuracy of the live solver's heading correction on the real hinges, fed as two bands deliver.

    .venv/bin/python -m bench.live_accuracy [--arrivals jitter ble] [--pairs rigid foam] [--loss 0.03]
                                            [--sim-seeds 0 1]

The DIODEM pairs (``bench.accuracy.data``, resampled to 50 Hz, the Myo's rate) are streamed sample by
sample into :class:`armtrack.pipeline.live_solver.VqfArmSolver` in the order two bands' packets
would arrive, and the corrected forearm heading at each forearm sample is scored as the benchmark
scores it (relative orientation against the optical truth, after 5 s). Both bands sample at the
recording's instants; their packets arrive

* ``jitter``: 10 ms + N(0, 1.5 ms) later, per band (the simulator's model), or
* ``ble``: at the next BLE connection event, every 7.5 ms, each band's events at their own phase,

always in order per band. ``--loss FRACTION`` adds, per arrival model, the paired solver with each
band losing that fraction of its packets on its own, in bursts of 40 ms on average
(:func:`bench.accuracy.variants.burst_losses`; the solver sees the gaps in the band's sample
times), scored where both bands' samples arrived. Two ways of feeding the heading corrector are
compared, side by side in one
run: ``paired``, the solver as it is (each forearm sample with the upper arm at its instant,
:mod:`armtrack.pipeline.live_pairing`), and ``newest``, each forearm sample with whichever upper
sample arrived last (the solver before round 18). The corrector runs synchronously here (the live
app runs it in a thread, a few samples behind), so the figures do not depend on the machine. For
reference: ``process --online``'s default path on the same 50 Hz files (``bench.accuracy.variants``,
"at 50 Hz"). ``--sim-seeds`` adds the simulator's Myo arm: the frames' ISB angle errors, as the
pipeline makes frames and with the upper arm unpropagated (docs/live.md). No assertions: figures
only. The real pairs need ``../shared/data`` (or ``ARMTRACK_DATA``).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from bench.accuracy import data, metrics
from bench.accuracy.variants import LOSS_BURST_S, burst_losses

from armtrack.core.quat import heading_quat, qmult
from armtrack.core.sample import ImuSample
from armtrack.kinematics.joint_model import OnlineElbowOrHingeCorrector
from armtrack.pipeline.live_solver import VqfArmSolver, feed_in_order

FloatArray = np.ndarray
ARRIVALS = ("jitter", "ble")
FEEDS = ("paired", "newest")


class SyncCorrector:
    """The live default corrector, run at once on each submitted pair (no thread)."""

    status = ""

    def __init__(self, dt_s: float) -> None:
        self.corrector = OnlineElbowOrHingeCorrector(dt_s)

    @property
    def delta_rad(self) -> float:
        return self.corrector.delta_rad if self.corrector.initialized else 0.0

    def submit(self, q_u, q_f, gyr_u, gyr_f, acc_u, acc_f, dt_s) -> None:
        self.corrector.update(q_u, q_f, gyr_u, gyr_f, acc_u, acc_f, dt_s)

    def close(self) -> None:
        pass


def arrival_order(
    tr: data.PairTrial, arrivals: str, seed: int = 0, arrived: dict[str, np.ndarray] | None = None
) -> list[tuple[str, int]]:
    """(sensor, sample index) in the order the host would receive them; ``arrived``: per band, which
    samples arrive at all (default: every one)."""
    rng = np.random.default_rng(seed)
    events = []
    for k, name in enumerate(("upper", "forearm")):
        if arrivals == "jitter":
            arrive = tr.t + 0.01 + np.clip(rng.normal(0.0, 0.0015, len(tr.t)), -0.006, 0.006)
        else:
            phase = rng.uniform(0.0, 0.0075)
            arrive = np.ceil((tr.t + 0.004 - phase) / 0.0075) * 0.0075 + phase
        arrive = np.maximum.accumulate(arrive)  # one link delivers in order
        got = np.ones(len(tr.t), dtype=bool) if arrived is None else arrived[name]
        events += [(float(a), k, i, name) for i, a in enumerate(arrive) if got[i]]
    return [(name, i) for _, _, i, name in sorted(events)]


def live_error_deg(tr: data.PairTrial, arrivals: str, feed: str, loss: float = 0.0) -> float:
    """The corrected relative orientation's error (deg) with the corrector fed ``feed``-wise, each
    band losing ``loss`` of its packets (scored where both arrived)."""
    n = len(tr.t)
    arrived = {
        name: burst_losses(n, loss, LOSS_BURST_S / tr.dt, np.random.default_rng(k + 1))
        if loss > 0
        else np.ones(n, bool)
        for k, name in enumerate(("upper", "forearm"))
    }
    sync = SyncCorrector(tr.dt)
    solver = VqfArmSolver(tr.dt)
    solver.close()
    solver.heading = sync if feed == "paired" else None
    q_u, q_f, delta = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros(n)
    upper_seen = False
    last: dict[str, int] = {}
    for name, i in arrival_order(tr, arrivals, arrived=arrived):
        imu = tr.upper if name == "upper" else tr.forearm
        sample = ImuSample(sensor=name, t_s=float(tr.t[i]), acc_m_s2=imu.acc[i], gyr_rad_s=imu.gyr[i])
        step = None if name not in last else float(tr.t[i] - tr.t[last[name]])
        last[name] = i
        solver.update_sensor(sample, dt_s=step, t_s=float(tr.t[i]))
        if name == "upper":
            q_u[i] = solver.q_world_from("upper")
            upper_seen = True
            continue
        q_f[i] = solver.q_world_from("forearm", corrected=False)
        if feed == "newest" and upper_seen:  # the solver before round 18
            sync.submit(
                solver.q_world_from("upper"),
                q_f[i],
                solver.latest_gyr("upper"),
                imu.gyr[i],
                solver.latest_acc("upper"),
                imu.acc[i],
                step,
            )
        delta[i] = sync.delta_rad
    q_c = qmult(heading_quat(delta), q_f)
    both = arrived["upper"] & arrived["forearm"]
    return metrics.relative_error_deg(
        tr.t[both], q_u[both], q_c[both], tr.q_true_upper[both], tr.q_true_forearm[both], tr.valid[both]
    )


def simulated_frame_errors(
    seed: int, seconds: float = 120.0, propagate: bool = True, warmup_s: float = 10.0
) -> FloatArray:
    """The live solver on the simulator's ``random`` motion: per forearm sample, the frame's elbow
    flexion, pronation and shoulder elevation errors (deg) after ``warmup_s``, ``(M, 3)``; ``propagate`` as
    the pipeline makes frames (the upper arm's newest sample propagated to the forearm's time by at
    most two periods either way), else the solver's frame with the upper arm as it is."""
    from armtrack.sources.simulator import SimulatedMyoPair

    dt = 0.02
    pair, solver = SimulatedMyoPair(seed=seed), VqfArmSolver(dt)
    est, t_est, truths = [], [], []
    t_upper = None
    for chunk in pair.iter_chunks():
        truths.append(chunk.truth)
        for s in feed_in_order(solver, chunk.samples):
            if s.sensor != "forearm":
                t_upper = s.t_s
                continue
            if len(est) % 50 == 0:
                solver.heading.flush()  # the corrector has seen every pair so far: repeatable
            ex = {}
            if propagate and t_upper is not None:
                ex["upper"] = float(np.clip(s.t_s - t_upper, -2 * dt, 2 * dt))
            f = solver.frame(s.t_s, ex)
            est.append((f.elbow_flexion_deg, f.elbow_pronation_deg, f.shoulder_elevation_deg))
            t_est.append(s.t_s)
        if chunk.truth.t[-1] > seconds:
            break
    solver.reset()
    t, t_est = np.concatenate([c.t for c in truths]), np.array(t_est)
    names = ("elbow_flexion_rad", "elbow_pronation_rad", "shoulder_elevation_rad")
    truth = np.stack(
        [np.interp(t_est, t, np.degrees(np.concatenate([getattr(c, k) for c in truths]))) for k in names],
        axis=1,
    )
    err = np.abs(np.array(est) - truth)
    return np.minimum(err, 360 - err)[t_est > warmup_s]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arrivals", nargs="+", choices=ARRIVALS, default=list(ARRIVALS))
    ap.add_argument("--pairs", nargs="+", choices=("rigid", "foam"), default=["rigid", "foam"])
    ap.add_argument(
        "--loss",
        type=float,
        default=0.0,
        help="also each band losing this fraction of its packets, in 40 ms bursts (e.g. 0.03)",
    )
    ap.add_argument(
        "--sim-seeds",
        nargs="*",
        type=int,
        default=[],
        help="also the simulator's random motion (120 s per seed): the frames' angle errors",
    )
    args = ap.parse_args(argv)
    if args.sim_seeds:
        print("| simulator, random, 120 s | flexion | pronation | elevation (MAE / p95, deg) |")
        print("|---|---|---|---|")
        for seed in args.sim_seeds:
            for propagate in (True, False):
                err = simulated_frame_errors(seed, propagate=propagate)
                how = "pipeline frames" if propagate else "solver frame, upper as it is"
                cells = " | ".join(
                    f"{err[:, k].mean():.2f} / {np.percentile(err[:, k], 95):.2f}" for k in range(3)
                )
                print(f"| seed {seed}, {how} | {cells} |", flush=True)
        print()
    if not data.available():
        print(f"data directory {data.DATA_ROOT} not found", file=sys.stderr)
        return 2 if not args.sim_seeds else 0
    trials = [tr for kind in args.pairs for tr in data.load_diodem(rigid=kind == "rigid", rate_hz=50.0)]
    runs = [(a, f, 0.0) for a in args.arrivals for f in FEEDS]
    if args.loss > 0:
        runs += [(a, "paired", args.loss) for a in args.arrivals]
    cols = [f"{a}, {f}" + (f", {100 * x:g} % lost" if x else "") for a, f, x in runs]
    print("| pair (50 Hz) | " + " | ".join(cols) + " |")
    print("|---|" + "---|" * len(cols))
    for tr in trials:
        row = [live_error_deg(tr, a, f, x) for a, f, x in runs]
        print(f"| {tr.name} | " + " | ".join(f"{v:.2f}" for v in row) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
