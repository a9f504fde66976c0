"""Real Myo recordings (never seen in development of the estimators): armtrack's inclination agrees
with the Myo's own onboard fusion, whose tilt is reliable (its heading is not), on every session.

Skips when ../shared/data is absent.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armtrack.core.quat import inclination_heading_error, normalize, qconj, qmult, rotation_angle
from armtrack.pipeline.process import process_recording
from armtrack.sources.importers import import_myo_data_capture, list_sessions

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "myo-data-capture"
pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason="../shared/data/myo-data-capture is absent")


def _sessions() -> list[str]:
    return [str(s) for s in list_sessions(DATA)] if DATA.is_dir() else []


@pytest.mark.parametrize("session", _sessions())
@pytest.mark.parametrize("online", [False, True])
def test_inclination_agrees_with_the_myos_onboard_fusion(session: str, online: bool) -> None:
    rec = import_myo_data_capture(DATA, session=session)
    onboard = normalize(rec.sensors["upper"].quat_wxyz)
    cols = process_recording(rec, method="default", online=online).columns
    ours = np.stack([cols[f"upper_quat_{c}"] for c in "wxyz"], axis=1)
    assert len(ours) == len(rec.t) and np.all(np.isfinite(ours))
    incl, _ = inclination_heading_error(ours, onboard)
    settled = rec.t > rec.t[0] + 5.0  # both filters past their start-up
    # Two independent 6D fusions of the same sensor, with real dropouts (gaps up to 0.44 s). Measured:
    # median 1.8-2.1 deg offline, 2.0-2.7 online; 95th percentile 3.9-9.5. Which is closer to the
    # truth is unknown (no ground truth here): this catches axis, unit and convention errors, which
    # give tens of degrees.
    assert np.degrees(np.median(incl[settled])) < 3.5
    assert np.degrees(np.percentile(incl[settled], 95)) < 12.0


@pytest.mark.parametrize("session", _sessions())
@pytest.mark.parametrize("online", [False, True])
def test_each_seconds_rotation_agrees_with_the_myos_onboard_fusion(session: str, online: bool) -> None:
    """Heading-free: the rotation over every 1 s (50 samples) in the band's own frame, ours against the
    Myo's onboard fusion. A filter run at the wrong period turns every rotation too far or too short:
    at the host stamps' median step (21.0 ms instead of the Myo's 20 ms) the median was 2.05-3.07
    deg; at 20 ms, 0.48-1.00 (the two sessions with under 5 % of samples lost; the third lost 17 %)."""
    rec = import_myo_data_capture(DATA, session=session)
    assert rec.rate_hz == 50.0
    steps = np.round(np.diff(rec.t) * rec.rate_hz)
    lost = float(np.sum(np.maximum(steps, 1) - 1)) / len(rec.t)
    if lost > 0.05:
        pytest.skip(f"session {session} lost {100 * lost:.0f} % of its samples")
    onboard = normalize(rec.sensors["upper"].quat_wxyz)
    cols = process_recording(rec, method="default", online=online).columns
    ours = np.stack([cols[f"upper_quat_{c}"] for c in "wxyz"], axis=1)
    w = 50
    turn_onboard = qmult(qconj(onboard[:-w]), onboard[w:])
    turn_ours = qmult(qconj(ours[:-w]), ours[w:])
    diff = np.degrees(rotation_angle(qmult(qconj(turn_onboard), turn_ours)))
    assert np.median(diff) < 1.5
