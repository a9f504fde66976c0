"""OpenAXES: where the joint-angle error comes from (signed error per joint-angle bin, every method).

    python -m bench.accuracy.openaxes_bias

The metric compares rotation angles of the IMUs' relative orientation with the links' (the IMU-to-link
alignment is not given). Prints, per run and method, the mean *signed* error, its standard deviation
and the mean signed error in bins of the true joint angle. A constant positive error in every bin
(including near 0 deg, where the links are aligned) is an offset between the frames the two estimates
live in and the links', carried by every method alike. ``bench.accuracy.sensor_frames`` splits it:
about +0.3 deg is the IMUs' mounting twist about the hinge, the rest the accelerometers' own
misalignment to their gyroscopes (1.4-3 deg; about the hinge axis it shifts the joint angle).
"""

from __future__ import annotations

import sys

import numpy as np
from bench.accuracy import anchors, data, metrics

from armtrack.core.quat import qconj, qmult, rotation_angle

METHODS = ("vqf_pair", "vqf_1d_corr", "armtrack_offline", "armtrack_online")
BINS_DEG = ((0, 5), (5, 30), (30, 60), (60, 90), (90, 130))


def main() -> int:
    if not data.available():
        print(f"data directory {data.DATA_ROOT} not found", file=sys.stderr)
        return 2
    head = " | ".join(f"{lo}-{hi} deg" for lo, hi in BINS_DEG)
    print(f"| run | method | mean signed | sd | {head} |")
    print("|---" * (4 + len(BINS_DEG)) + "|")
    for tr in data.load_openaxes():
        m = tr.valid & (tr.t >= tr.t[0] + metrics.SKIP_S)
        a_true = np.rad2deg(rotation_angle(qmult(qconj(tr.q_true_upper), tr.q_true_forearm)))
        for name in METHODS:
            q_u, q_f = getattr(anchors, name)(tr)
            err = np.rad2deg(rotation_angle(qmult(qconj(q_u), q_f))) - a_true
            cells = []
            for lo, hi in BINS_DEG:
                sel = m & (a_true >= lo) & (a_true < hi)
                cells.append(f"{np.mean(err[sel]):+.2f}" if sel.any() else "-")
            stats = f"{np.mean(err[m]):+.2f} | {np.std(err[m]):.2f}"
            print(f"| {tr.name} | {name} | {stats} | {' | '.join(cells)} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
