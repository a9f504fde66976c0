"""DIODEM rigid s2-s3 online: how early would the axes have to be known? (diagnosis only)

    python -m bench.accuracy.online_bound

A causal estimator cannot correct the relative heading before it knows the hinge axes. This script
bounds what that costs on rigid s2-s3 (the one rigid online cell armtrack misses):

1. The error if the output were uncorrected VQF until ``t_init`` and, from then on, armtrack's online
   filter with the axes known from the start (``armtrack_online_known_axes``, better than any filter
   that starts at ``t_init``): the latest start that could still meet the best anchor.
2. How far from the final axes (offline, whole recording, refined) each axis estimator is on the
   first ``T`` seconds: qmt's Olsson estimator (gyroscopes and accelerometers, the 1D-correction
   anchor's), armtrack's gyroscope-only fit, and armtrack's fit refined on the corrected orientation.
"""

from __future__ import annotations

import contextlib
import io
import sys

import numpy as np
from bench.accuracy import anchors, data, metrics

from armtrack.kinematics.axis import estimate_hinge_axes
from armtrack.kinematics.heading import correct_heading_offline

T_INIT_S = (5.0, 6.0, 6.5, 7.0, 7.3, 8.0)
T_AXES_S = (6.0, 6.5, 7.0, 7.5, 8.0, 10.0, 20.0)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.rad2deg(np.arccos(min(1.0, abs(float(a @ b))))))


def main() -> int:
    if not data.available():
        print(f"data directory {data.DATA_ROOT} not found", file=sys.stderr)
        return 2
    import qmt

    tr = next(t for t in data.load_diodem(rigid=True) if t.name.endswith("s2-s3"))

    def score(q_u: np.ndarray, q_f: np.ndarray) -> float:
        return metrics.relative_error_deg(tr.t, q_u, q_f, tr.q_true_upper, tr.q_true_forearm, tr.valid)

    q_u, q_f_raw = anchors.vqf_pair(tr)
    _, q_f_known = anchors.armtrack_online_known_axes(tr)
    _, q_f_online = anchors.armtrack_online(tr)
    print(
        f"{tr.name}: best anchor (VQF + 1D corr.) {score(*anchors.vqf_1d_corr(tr)):.3f} deg;"
        f" armtrack online {score(q_u, q_f_online):.3f}; with axes known from the start"
        f" {score(q_u, q_f_known):.3f}\n"
    )
    print("| uncorrected until (s) | then known-axes online: error (deg) |\n|---|---|")
    for t_init in T_INIT_S:
        q = np.where((tr.t < t_init)[:, None], q_f_raw, q_f_known)
        print(f"| {t_init:.1f} | {score(q_u, q):.3f} |")
    q_uo, q_fo = anchors.offline_pair(tr)
    a = (tr.upper.acc, tr.forearm.acc)
    g = (tr.upper.gyr, tr.forearm.gyr)
    ref = correct_heading_offline(tr.t, q_uo, q_fo, g[0], g[1], a[0], a[1], dof=1).axes
    print("\n| first T s | Olsson (gyr + acc) | armtrack gyro-only | armtrack refined |\n|---|---|---|---|")
    for t_end in T_AXES_S:
        k = int(t_end / tr.dt)
        with contextlib.redirect_stdout(io.StringIO()):
            j1, j2 = qmt.jointAxisEstHingeOlsson(a[0][:k], a[1][:k], g[0][:k], g[1][:k])
        ours = estimate_hinge_axes(g[0][:k], g[1][:k], q_u[:k], q_f_raw[:k], dt_s=tr.dt)
        refined = correct_heading_offline(
            tr.t[:k], q_u[:k], q_f_raw[:k], g[0][:k], g[1][:k], a[0][:k], a[1][:k], dof=1
        ).axes
        cells = [
            max(_angle_deg(np.ravel(j1), ref.j_upper), _angle_deg(np.ravel(j2), ref.j_forearm)),
            max(_angle_deg(ours.j_upper, ref.j_upper), _angle_deg(ours.j_forearm, ref.j_forearm)),
            max(_angle_deg(refined.j_upper, ref.j_upper), _angle_deg(refined.j_forearm, ref.j_forearm)),
        ]
        print(f"| {t_end:.1f} | " + " | ".join(f"{c:.2f}" for c in cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
