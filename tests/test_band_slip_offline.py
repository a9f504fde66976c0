"""Offline, a band that slides round the arm: the 2-DoF correction finds where the flexion axis moved
in the upper band's frame (per-minute twist search) and corrects the parts on their own.

Thresholds: the no-slide figures of the same simulated motions (report's elbow angle, offline
0.03-0.3 deg per 50 s) plus margin; with one set of axes for the whole recording the slide costs
1.8-7.8 deg per 50 s (docs/accuracy.md, "Long sessions").
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.kinematics import elbow2dof as E
from armtrack.kinematics import heading_model as hm
from armtrack.kinematics.elbow2dof import offline as E_offline
from armtrack.pipeline.process import process_recording
from armtrack.sources.simulator import SimConfig, simulate


def _config(upper_deg: float, forearm_deg: float, at_s: float) -> SimConfig:
    base = SimConfig()
    return SimConfig(
        rate_hz=base.rate_hz,
        geometry=base.geometry,
        upper_sensor=base.upper_sensor.with_(slip_deg=upper_deg, slip_at_s=at_s),
        forearm_sensor=base.forearm_sensor.with_(slip_deg=forearm_deg, slip_at_s=at_s),
    )


def _run(motion: str, seed: int, config: SimConfig, seconds: float = 300.0):
    rec, truth = simulate(motion, seconds, seed=seed, config=config)
    for s in rec.sensors.values():
        s.quat_wxyz = None  # 6D
    res = process_recording(rec, "default")
    err = np.abs(res.columns["elbow_angle_deg"] - np.degrees(truth.elbow_angle_rad))
    return res, err, res.columns["t"]


@pytest.mark.parametrize(
    ("motion", "seed", "at_s"),
    [("random", 0, 120.0), ("drinking", 5, 150.0), ("random", 1, 200.0)],  # late: 100 s before the end
)
def test_offline_correction_splits_at_a_slide_and_says_so(motion, seed, at_s, monkeypatch):
    cfg = _config(25.0, -20.0, at_s)
    res, err, t = _run(motion, seed, cfg)
    moved = [n for n in res.notes if "flexion axis moved" in n]
    assert len(moved) == 1, res.notes
    found = re.search(r"moved by (\d+) deg .* (\d+) s after", moved[0])
    assert found, moved[0]
    deg, at = float(found[1]), float(found[2])
    assert 17 <= deg <= 33 and at_s - 15 <= at <= at_s + 20
    away = (np.abs(t - at_s - 1.0) > 20.0) & (t > 10.0)
    assert np.mean(err[away]) < 1.0
    # one set of axes for the whole recording (the correction before the split) is clearly worse:
    # 0.34 / 3.97 / 0.27 against 0.09 / 0.22 / 0.07 deg (it was 1.02 / 4.00 / 1.86 before the
    # orientation residual weighed the flexion twist's uncertainty, which two mountings make large)
    monkeypatch.setattr(E_offline, "slide_splits", lambda *a, **k: [])  # where the correction looks it up
    _, err_one, _ = _run(motion, seed, cfg)
    assert np.mean(err_one[away]) > 2.5 * np.mean(err[away])


@pytest.mark.parametrize(("motion", "seed"), [("random", 1), ("drinking", 2), ("arm_raise", 3)])
def test_no_split_when_the_bands_stay_put(motion, seed):
    res, err, _ = _run(motion, seed, SimConfig())
    assert not [n for n in res.notes if "flexion axis moved" in n], res.notes
    assert np.mean(err) < 1.0


def test_short_recordings_are_one_part(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("searched")

    monkeypatch.setattr(E_offline, "slide_splits", boom)  # where the correction looks it up
    _run("random", 0, SimConfig(), seconds=2 * E.SLIDE_BLOCK_S - 5.0)  # no search below two blocks


def _blocks(alphas, gaps, per_block: int = 12):
    """Window costs whose per-block minimum sits at ``alphas`` (rad), identified per ``gaps``."""
    agrid = E._twist_grid()
    rows = []
    for a, g in zip(alphas, gaps, strict=True):
        d = np.array([E._twist_diff(a, x) for x in agrid])
        rows += [g / per_block * (d / np.deg2rad(20.0)) ** 2] * per_block
    wcost = np.array(rows)
    t_win = E.WINDOW_S * np.arange(len(wcost))
    block, alpha, gap = E.block_twists(t_win, wcost)
    return block, alpha, gap, wcost


def test_block_twists_recover_each_blocks_twist():
    truth = np.deg2rad([90.0, 90.0, 67.5, 67.5])
    _, alpha, gap, _ = _blocks(truth, [40.0] * 4)
    np.testing.assert_allclose(alpha, truth, atol=np.deg2rad(1.0))
    assert np.all(gap >= E.MIN_ALPHA_GAP)


def test_twist_moves_need_a_confirming_block_and_identified_blocks():
    a, b = np.deg2rad(90.0), np.deg2rad(60.0)
    moved = _blocks([a, a, b, b, b], [40.0] * 5)
    moves = E._twist_moves(*moved[:3], moved[3])
    assert len(moves) == 1 and moves[0][0] == 2 * 12 and abs(np.rad2deg(moves[0][1]) - 30.0) < 1.5
    odd = _blocks([a, a, b, a, a], [40.0] * 5)
    assert E._twist_moves(*odd[:3], odd[3]) == []  # one odd block
    weak = _blocks([a, a, b, b, b], [40.0, 40.0, 1.0, 1.0, 1.0])
    assert E._twist_moves(*weak[:3], weak[3]) == []  # the later blocks do not identify a twist
    # an odd block, then blocks near the old twist again: no move (not the small step after it)
    back = _blocks(np.deg2rad([90.0, 90.0, 101.5, 93.0, 93.0, 93.0]), [40.0] * 6)
    assert E._twist_moves(*back[:3], back[3]) == []
    # the first block is the odd one: nothing splits from it
    first = _blocks(np.deg2rad([102.0, 90.0, 90.0, 90.0, 90.0]), [40.0] * 5)
    assert E._twist_moves(*first[:3], first[3]) == []


def test_a_slide_inside_a_block_is_confirmed_by_the_next_one():
    """The block holding the slide has a twist between the two; the next block confirms the move."""
    blocks = _blocks(np.deg2rad([90.0, 90.0, 90.0, 79.0, 64.8]), [40.0] * 5)
    moves = E._twist_moves(*blocks[:3], blocks[3])
    assert len(moves) == 1
    w, ang = moves[0]
    assert 2 * 12 <= w <= 4 * 12 and abs(np.rad2deg(ang) - 25.2) < 1.5


@settings(max_examples=50, deadline=None)
@given(a=st.floats(-10, 10), b=st.floats(-10, 10), k=st.integers(-3, 3))
def test_twist_difference_is_a_signless_axis_angle(a, b, k):
    d = E._twist_diff(a, b)
    assert 0.0 <= d <= np.pi / 2 + 1e-12
    assert abs(d - E._twist_diff(b, a + k * np.pi)) < 1e-9
    ua = np.array([0.0, np.cos(a), np.sin(a)])
    ub = np.array([0.0, np.cos(b), np.sin(b)])
    assert abs(d - hm.axis_angle_signless(ua, ub)) < 1e-6


def test_cli_simulates_a_slide_and_process_notes_it_offline(tmp_path):
    """End to end through the CLI: the offline result's header says where the flexion axis moved."""
    from armtrack.cli.main import main
    from armtrack.core.recording_csv import read_table_csv

    rec, out = tmp_path / "rec.csv", tmp_path / "out.csv"
    args = ["simulate", "--seconds", "240", "--seed", "0", "--out", str(rec)]
    assert main([*args, "--slip-upper-deg", "25", "--slip-at-s", "110"]) == 0
    assert main(["process", str(rec), "--out", str(out), "--quiet"]) == 0
    _, meta = read_table_csv(out)
    notes = [v for k, v in meta.items() if k.startswith("note_")]
    moved = [n for n in notes if "flexion axis moved" in n]
    assert len(moved) == 1 and "corrected with their own axes" in moved[0], notes
    found = re.search(r"moved by (\d+) deg .* (\d+) s after", moved[0])
    assert found and 17 <= int(found[1]) <= 33 and 95 <= int(found[2]) <= 130, moved[0]
