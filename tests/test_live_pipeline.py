"""The live pipeline on synthetic samples: alignment, angles, flags, sinks, the guided calibration."""

from __future__ import annotations

import asyncio
import math
import sys
from collections.abc import AsyncIterator
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.core.anatomy import (
    Q_SEGMENT_FROM_SENSOR_DEFAULT,
    Q_WORLD_FROM_REF,
    quat_humerus_from_forearm,
    quat_ref_from_humerus,
)
from armtrack.core.quat import heading_quat, qconj, qmult, qrotate
from armtrack.core.recording import GRAVITY_M_S2
from armtrack.core.sample import ImuSample
from armtrack.pipeline.live import LivePipeline, run_live
from armtrack.pipeline.live_calib import GuidedCalibration
from armtrack.pipeline.live_solver import VqfArmSolver, feed_in_order
from armtrack.pipeline.live_sources import BandEvent, pace

DT = 0.02


def static_quats(plane: float, elev: float, rot: float, flex: float, pron: float, heading: float = 0.0):
    """True ``q_world_from_sensor`` of both bands for a static pose (rad), default mounting."""
    q_world_from_ref = qmult(heading_quat(heading), Q_WORLD_FROM_REF)
    q_world_from_hum = qmult(q_world_from_ref, quat_ref_from_humerus(plane, elev, rot))
    q_world_from_fore = qmult(q_world_from_hum, quat_humerus_from_forearm(flex, pron))
    return (
        qmult(q_world_from_hum, Q_SEGMENT_FROM_SENSOR_DEFAULT),
        qmult(q_world_from_fore, Q_SEGMENT_FROM_SENSOR_DEFAULT),
    )


def sample(sensor: str, t: float, q: np.ndarray, onboard: bool = True) -> ImuSample:
    acc = qrotate(qconj(q), np.array([0.0, 0.0, GRAVITY_M_S2]))  # specific force at rest, sensor frame
    return ImuSample(sensor, t, acc, np.zeros(3), q if onboard else None)


class ListSource:
    """Items with given arrival times, yielded without pacing."""

    name = "list"
    rate_hz = 50.0

    def __init__(self, items: list[tuple[float, object]]) -> None:
        self.items = items

    async def stream(self) -> AsyncIterator[tuple[float, object]]:
        for item in self.items:
            yield item


def static_items(q_u, q_f, seconds: float, *, clock_offset_f: float = 0.37, t0_host: float = 100.0):
    """Interleaved samples; the forearm's device clock has its own offset; arrivals jittered."""
    rng = np.random.default_rng(1)
    items: list[tuple[float, object]] = [(t0_host, BandEvent("upper", "connected"))]
    items.append((t0_host, BandEvent("forearm", "connected")))
    for k in range(int(seconds / DT)):
        t = k * DT
        items.append((t0_host + t + 0.004 + rng.uniform(0, 0.006), sample("upper", t, q_u)))
        items.append(
            (t0_host + t + 0.011 + rng.uniform(0, 0.006), sample("forearm", t + clock_offset_f, q_f))
        )
    return items


def run_items(items, **kw) -> LivePipeline:
    pipe = LivePipeline(ListSource(items), **kw)
    pipe.connected = lambda sensor, now_s=None: pipe.bands[sensor].connected  # arrival times are synthetic
    for t, item in items:
        pipe.handle(t, item)
    return pipe


@settings(max_examples=12, deadline=None)
@given(
    flex=st.floats(0.0, 2.4),
    pron=st.floats(-1.0, 1.0),
    plane=st.floats(-0.5, 1.5),
    elev=st.floats(0.3, 1.8),
    heading=st.floats(-math.pi, math.pi),
)
def test_static_pose_angles_match_truth(flex, pron, plane, elev, heading) -> None:
    """Heading-free quantities of a static pose: shoulder elevation, the elbow angle, segment lengths.

    Without motion nothing ties the two 6D headings together (and the bands' onboard quaternions do
    not share a heading reference), so flexion/pronation are checked in the moving tests below.
    """
    q_u, q_f = static_quats(plane, elev, 0.2, flex, pron, heading)
    pipe = run_items(static_items(q_u, q_f, 3.0), solver=VqfArmSolver(DT, heading_correction=False))
    f = pipe.latest
    assert f is not None and f.upper_connected and f.forearm_connected
    assert f.shoulder_elevation_deg == pytest.approx(math.degrees(elev), abs=2.0)
    # forward kinematics: segment lengths are kept
    e, w = np.array(f.elbow_pos_m), np.array(f.wrist_pos_m)
    cal = pipe.solver.calibration
    assert np.linalg.norm(e) == pytest.approx(cal.upper_arm_length_m, abs=1e-9)
    assert np.linalg.norm(w - e) == pytest.approx(cal.forearm_length_m, abs=1e-9)


def test_moving_arm_angles_match_truth_with_heading_correction() -> None:
    """Simulated Myos (drifting bias, 40 deg apart in onboard heading): ISB elbow angles after warm-up
    (the loop `bench/live_accuracy.py` prints figures from; the solver's frame, unpropagated)."""
    repo = str(Path(__file__).resolve().parents[1])
    if repo not in sys.path:
        sys.path.insert(0, repo)
    from bench.live_accuracy import simulated_frame_errors

    err = simulated_frame_errors(3, seconds=60.0, propagate=False, warmup_s=15.0)
    assert err[:, 0].mean() < 3.0 and err[:, 1].mean() < 4.0, err.mean(axis=0)


def test_one_frame_per_forearm_sample_and_counts() -> None:
    q_u, q_f = static_quats(0.0, 0.5, 0.0, 1.0, 0.0)
    items = static_items(q_u, q_f, 2.0)
    pipe = run_items(items)
    n = int(2.0 / DT)
    assert pipe.frames == n
    assert pipe.bands["upper"].samples == n and pipe.bands["forearm"].samples == n
    assert pipe.bands["forearm"].gaps == 0
    assert len(pipe.history) == n


def test_calibration_and_reset_heading_set_the_reference_heading() -> None:
    heading = 1.1
    q_u, q_f = static_quats(0.0, 0.0, 0.0, 0.0, 0.0, heading)  # anatomical pose facing `heading`
    pipe = run_items(static_items(q_u, q_f, 2.0), solver=VqfArmSolver(DT, heading_correction=False))
    pipe.solver.calibrate_static()
    f = pipe.solver.frame(0.0)
    assert f.calibrated
    assert f.elbow_flexion_deg == pytest.approx(0.0, abs=1.5)
    assert f.elbow_pronation_deg == pytest.approx(0.0, abs=1.5)
    assert f.shoulder_elevation_deg == pytest.approx(0.0, abs=1.5)
    # the reference faces where the humerus's anterior axis points in the solver's (6D) world
    q_hum = qmult(
        pipe.solver.q_world_from("upper"), qconj(pipe.solver.calibration.q_humerus_from_upper_sensor)
    )
    anterior = qrotate(q_hum, np.array([1.0, 0.0, 0.0]))
    assert f.extra["ref_heading_rad"] == pytest.approx(math.atan2(anterior[1], anterior[0]), abs=0.02)
    # the arm raised forward 90 deg: reset heading makes its direction forward (plane of elevation 90)
    q_u2, q_f2 = static_quats(math.pi / 2, math.pi / 2, 0.0, 0.0, 0.0, heading + 0.5)
    pipe2 = run_items(static_items(q_u2, q_f2, 2.0), solver=VqfArmSolver(DT, heading_correction=False))
    pipe2.solver.reset_heading()
    f2 = pipe2.solver.frame(0.0)
    assert f2.shoulder_plane_deg == pytest.approx(90.0, abs=2.0)
    assert f2.shoulder_elevation_deg == pytest.approx(90.0, abs=2.0)


def test_forearm_drop_marks_frames_and_keeps_the_view_alive() -> None:
    q_u, q_f = static_quats(0.0, 0.5, 0.0, 1.0, 0.0)
    pipe = LivePipeline(ListSource([]))
    t_host = 10.0
    frames = []
    for k in range(100):
        t = k * DT
        t_host = 10.0 + t
        frames.append(pipe.handle(t_host, sample("upper", t, q_u)))
        if k < 50:
            frames.append(pipe.handle(t_host + 0.001, sample("forearm", t, q_f)))
    with_forearm = [f for f in frames if f is not None and f.forearm_connected]
    without = [f for f in frames if f is not None and not f.forearm_connected]
    assert len(with_forearm) == 50
    # after stale_s without forearm samples, every upper sample produces a frame flagged accordingly
    expected = 50 - math.ceil(pipe.stale_s / DT) - 1
    assert len(without) >= expected
    assert all(f.upper_connected for f in without)
    pipe.handle(t_host, BandEvent("upper", "disconnected"))
    assert not pipe.connected("upper", t_host)


class RecordingSink:
    def __init__(self) -> None:
        self.items: list[object] = []

    def submit(self, item: object) -> None:
        self.items.append(item)


class BrokenSink:
    def submit(self, item: object) -> None:
        raise OSError("consumer gone")


def test_sinks_get_frames_raw_sinks_get_samples_and_broken_sinks_are_counted() -> None:
    q_u, q_f = static_quats(0.0, 0.5, 0.0, 1.0, 0.0)
    frames_sink, raw_sink = RecordingSink(), RecordingSink()
    items = static_items(q_u, q_f, 1.0)
    pipe = LivePipeline(ListSource(items), [BrokenSink(), frames_sink])
    pipe.add_raw_sink(raw_sink)
    stats = asyncio.run(pipe.run())
    assert stats.frames == len(frames_sink.items)
    # one frame per forearm sample, plus one on the very first upper sample (forearm not seen yet)
    assert sum(f.forearm_connected for f in frames_sink.items) == 50
    assert stats.frames == 51 and not frames_sink.items[0].forearm_connected
    assert stats.sink_errors == stats.frames
    assert [i for i in raw_sink.items if isinstance(i, ImuSample)] == [
        i for _, i in items if isinstance(i, ImuSample)
    ]
    assert stats.latency_p99_s >= stats.latency_median_s >= 0.0


def test_run_live_stops_after_seconds_and_paces_in_real_time() -> None:
    q_u, q_f = static_quats(0.0, 0.5, 0.0, 1.0, 0.0)
    samples = [i for _, i in static_items(q_u, q_f, 10.0, clock_offset_f=0.0) if isinstance(i, ImuSample)]

    class Paced:
        name, rate_hz = "paced", 50.0

        def stream(self):
            return pace(samples, speed=10.0)

    frames: list[object] = []
    stats = asyncio.run(run_live(Paced(), [], seconds=0.3, on_frame=frames.append))
    # 0.3 s wall at 10x speed is ~3 s of samples (~150 forearm samples), far from the 500 available;
    # how many of them a loaded machine solves in 0.3 s is not this test's business (15 seen under load)
    assert 0 < stats.frames < 400
    assert len(frames) == stats.frames


class FakeSolver:
    def __init__(self) -> None:
        self.calibrated = 0
        self.flexion_calibrated = 0

    def latest_acc(self, sensor: str) -> np.ndarray:
        return np.array([0.0, 0.0, GRAVITY_M_S2])

    def q_world_from(self, sensor: str) -> np.ndarray:
        return np.array([1.0, 0.0, 0.0, 0.0])

    def calibrate_static(self) -> None:
        self.calibrated += 1

    def calibrate_flexion(self, movement) -> None:
        assert {"gyr_upper", "q_world_from_forearm"} <= set(movement)
        self.flexion_calibrated += 1


def test_guided_calibration_steps() -> None:
    cal, solver = GuidedCalibration(), FakeSolver()
    still, moving = np.zeros(3), np.array([0.0, 0.0, 1.0])
    cal.start()
    t = 0.0
    for _ in range(50):  # 1 s still, then a movement restarts the count
        cal.update(t, still, still, 0.0, solver)
        t += DT
    cal.update(t, moving, still, 0.0, solver)
    assert cal.step == "still" and "hold still" in cal.message.lower()
    for _ in range(110):
        t += DT
        cal.update(t, still, still, 0.0, solver)
    assert cal.step == "flex" and solver.calibrated == 1
    for flex in [*np.linspace(0, 100, 40), *np.linspace(100, 5, 40)]:
        t += DT
        cal.update(t, moving, moving, float(flex), solver)
    assert cal.step == "done", cal.message
    assert "0 .. 100" in cal.message
    assert solver.flexion_calibrated == 1


def test_guided_calibration_finds_a_twisted_band_on_simulated_myos() -> None:
    """Hold still (arm hanging), then a drinking motion: the upper band's twist comes from the elbow axes."""
    from armtrack.core.quat import angle_between
    from armtrack.sources.simulator import SimConfig, SimulatedMyoPair

    cfg = SimConfig().with_geometry(upper_twist_rad=math.radians(60.0))
    pair = SimulatedMyoPair(cfg, seed=2, motions=("rest", "drinking"), segment_s=8.0)
    solver, guide = VqfArmSolver(DT), GuidedCalibration()
    truth = None
    for chunk in pair.iter_chunks():
        truth = chunk.truth
        for smp in feed_in_order(solver, chunk.samples):
            if smp.sensor != "forearm":
                continue
            if smp.t_s > 3.0 and guide.step == "idle":
                guide.start()
            solver.heading.flush()  # deterministic: the corrector has seen every sample so far
            f = solver.frame(smp.t_s)
            guide.update(
                smp.t_s, solver.latest_gyr("upper"), solver.latest_gyr("forearm"), f.elbow_angle_deg, solver
            )
        if guide.step in ("done", "failed") or chunk.truth.t[-1] > 40:
            break
    cal = solver.calibration
    solver.reset()  # stops the heading worker
    assert guide.step == "done", guide.history
    err = angle_between(cal.q_humerus_from_upper_sensor, truth.q_humerus_from_upper_sensor)
    assert math.degrees(err) < 10.0, (math.degrees(err), guide.history)


def test_guided_calibration_times_out_without_enough_elbow_motion() -> None:
    cal, solver = GuidedCalibration(still_s=0.1), FakeSolver()
    cal.start()
    for k in range(10):
        cal.update(k * DT, np.zeros(3), np.zeros(3), 0.0, solver)
    assert cal.step == "flex"
    cal.update(100.0, np.ones(3), np.ones(3), 10.0, solver)
    assert cal.step == "failed" and "only" in cal.message and solver.flexion_calibrated == 0


def test_background_heading_corrector_processes_everything_without_blocking() -> None:
    pytest.importorskip("armtrack.kinematics.heading")
    from armtrack.pipeline.live_heading import BackgroundHeadingCorrector

    q_u, q_f = static_quats(0.0, 0.5, 0.0, 1.0, 0.0)
    bg = BackgroundHeadingCorrector(DT, queue_size=1000)
    acc_u = qrotate(qconj(q_u), np.array([0.0, 0.0, GRAVITY_M_S2]))
    acc_f = qrotate(qconj(q_f), np.array([0.0, 0.0, GRAVITY_M_S2]))
    for _ in range(200):
        bg.submit(q_u, q_f, np.zeros(3), np.zeros(3), acc_u, acc_f, DT)
    bg.flush()
    assert bg.updates == 200 and bg.dropped == 0 and not bg.error
    # at rest nothing constrains the heading: the offset is the start heading, not a correction
    from armtrack.kinematics.elbow_range import LeastFlexionHeading

    start = LeastFlexionHeading()
    start.update(q_u, q_f)
    assert not bg.initialized and bg.delta_rad == pytest.approx(start.heading_rad, abs=1e-9)
    assert "the start guess that bends the elbow least" in bg.status
    bg.close()


def test_make_source_replays_a_recording_file_and_rejects_unknown_names(tmp_path) -> None:
    from armtrack.core.recording_csv import write_recording
    from armtrack.pipeline.live import run_live_blocking
    from armtrack.pipeline.live_sources import ReplayLiveSource, make_source
    from armtrack.sources.simulator import simulate

    rec, _truth = simulate("elbow_flexion", 4.0, seed=0)
    path = tmp_path / "rec.csv"
    write_recording(rec, path)
    src = make_source(str(path), speed=20.0)
    assert isinstance(src, ReplayLiveSource)
    frames: list = []
    stats = run_live_blocking(src, [], on_frame=frames.append)
    assert stats.frames == len(frames) >= 0.9 * len(rec)
    assert np.nanmax([f.elbow_flexion_deg for f in frames]) > 30.0  # the elbow moved, and the frames show it
    with pytest.raises(FileNotFoundError, match="'sim', 'myo' or an existing recording file"):
        make_source(str(tmp_path / "missing.csv"))


def test_angles_are_nan_until_both_bands_have_sent() -> None:
    q_u, q_f = static_quats(0.0, 0.5, 0.0, 1.0, 0.0)
    solver = VqfArmSolver(DT, heading_correction=False)
    solver.update_sensor(sample("forearm", 0.0, q_f))
    f = solver.frame(0.0)
    assert math.isnan(f.shoulder_elevation_deg) and math.isnan(f.elbow_flexion_deg)
    assert all(math.isnan(v) for v in f.upper_quat_wxyz) and not math.isnan(f.forearm_quat_wxyz[0])
    solver.update_sensor(sample("upper", 0.0, q_u))
    f = solver.frame(0.02)
    assert not math.isnan(f.shoulder_elevation_deg) and not math.isnan(f.elbow_flexion_deg)


def test_heading_status_says_learning_until_the_motion_gives_the_axes_then_corrected() -> None:
    """The user sees when the elbow's heading correction has started (and that it was off)."""
    from armtrack.sources.simulator import simulate

    rec, _ = simulate("random", 20.0, seed=2)
    solver = VqfArmSolver(rec.dt_s)
    assert solver.heading_status.startswith("elbow heading: learning")
    su, sf = rec.sensors["upper"], rec.sensors["forearm"]
    seen = set()
    for k, t in enumerate(rec.t):
        for name, s in (("upper", su), ("forearm", sf)):
            item = SimpleNamespace(sensor=name, t_s=t, acc_m_s2=s.acc_m_s2[k], gyr_rad_s=s.gyr_rad_s[k])
            solver.update_sensor(item)
        if k % 25 == 24:  # let the worker keep up (no dropped samples), then read what the user reads
            solver.heading.flush()
            status = solver.heading_status
            assert status.startswith("elbow heading: corrected") == solver.heading.corrector.initialized
            seen.add(status.split(":")[1].split()[0])
            if k == 49:  # 1 s in: too early for the axes
                assert status.startswith("elbow heading: learning"), status
    assert solver.heading.dropped == 0
    assert seen == {"learning", "corrected"}
    assert solver.heading_status == "elbow heading: corrected from the elbow's constraint"
    off = VqfArmSolver(rec.dt_s, heading_correction=False)
    assert off.heading_status.startswith("elbow heading: correction off")


def test_heading_status_reports_a_failing_update_only_while_it_fails() -> None:
    from armtrack.pipeline.live_heading import BackgroundHeadingCorrector

    class Flaky:
        initialized, delta_rad, calls = False, 0.0, 0

        def update(self, *args):
            self.calls += 1
            if self.calls == 2:
                raise RuntimeError("boom")
            self.initialized, self.delta_rad = self.calls > 3, 0.1 * self.calls

    bg = BackgroundHeadingCorrector(DT)
    bg.corrector = Flaky()
    z = np.zeros(3)
    for k in range(5):
        bg.submit(None, None, z, z, z, z, DT)
        bg.flush()
        if k == 1:
            assert bg.status == "elbow heading: the latest update failed (boom); angles uncorrected"
    assert bg.failures == 1 and bg.error == "" and bg.status.startswith("elbow heading: corrected")
    assert bg.delta_rad == pytest.approx(0.5)
    bg.close()


class _StartsCorrecting:
    """A stand-in corrector that starts correcting on its first sample, with ``axes_moves`` and
    ``axes_identified`` as the real one reports them."""

    delta_rad = 0.0

    def __init__(self, axes_identified: bool = True) -> None:
        self.initialized = False
        self.axes_identified = axes_identified
        self.axes_moves: list[tuple[float, float]] = []

    def update(self, *args):
        self.initialized = True


def _after_one_sample(corrector: _StartsCorrecting):
    """A background corrector running ``corrector``, after one sample."""
    from armtrack.pipeline.live_heading import BackgroundHeadingCorrector

    bg = BackgroundHeadingCorrector(DT)
    bg.corrector = corrector
    z = np.zeros(3)
    bg.submit(None, None, z, z, z, z, DT)
    bg.flush()
    return bg


def test_heading_status_says_when_the_axes_moved() -> None:
    bg = _after_one_sample(_StartsCorrecting())
    assert bg.status == "elbow heading: corrected from the elbow's constraint"
    bg.corrector.axes_moves.append((187.6, 14.2))
    assert bg.status.startswith(
        "elbow heading: corrected from the elbow's constraint; its axes moved by 14 deg"
    )
    assert "188 s into the session" in bg.status and "recalibrate" in bg.status
    bg.close()


def test_heading_status_says_when_the_axes_in_use_are_not_identified() -> None:
    """A correction running on axes the motion has not identified (a still upper arm) says so, and
    what motion would identify them."""
    bg = _after_one_sample(_StartsCorrecting(axes_identified=False))
    assert bg.status.startswith("elbow heading: corrected from the elbow's constraint, but the motion")
    assert "not identified the elbow's axes" in bg.status and "upper arm in several directions" in bg.status
    bg.corrector.axes_identified = True
    assert bg.status == "elbow heading: corrected from the elbow's constraint"
    bg.close()


class ExtrapolationProbe(VqfArmSolver):
    """The real solver, recording how far each frame propagates the other band."""

    def __init__(self) -> None:
        super().__init__(DT, heading_correction=False)
        self.asked: list[dict[str, float]] = []

    def frame(self, t_s, extrapolate_s=None):
        self.asked.append(dict(extrapolate_s or {}))
        return super().frame(t_s, extrapolate_s)


@pytest.mark.parametrize("late", ["forearm", "upper"])
def test_a_frame_propagates_the_upper_arm_to_the_forearm_samples_time_either_way(late) -> None:
    """A band's packets can come late (a BLE burst), so the upper band's newest sample can be newer
    than the forearm sample that makes the frame: it is then propagated back to that sample's time."""
    q_u, q_f = static_quats(0.0, 0.5, 0.0, 1.0, 0.0)
    items: list[tuple[float, object]] = [(100.0, BandEvent("upper", "connected"))]
    items.append((100.0, BandEvent("forearm", "connected")))
    for k in range(30):
        t = k * DT
        # from k = 10 the late band's packets come 28 ms (forearm) / 18 ms (upper) after their time
        delay = 0.028 if late == "forearm" else 0.018
        extra = {name: delay if (k >= 10 and name == late) else 0.0 for name in ("upper", "forearm")}
        items.append((100.0 + t + 0.005 + extra["upper"], sample("upper", t, q_u)))
        items.append((100.0 + t + 0.006 + extra["forearm"], sample("forearm", t, q_f)))
    items.sort(key=lambda it: it[0])
    probe = ExtrapolationProbe()
    run_items(items, solver=probe)
    got = np.array([a["upper"] for a in probe.asked[12:-1]])
    # the forearm late: the upper's newest sample is a period newer; the upper late: a period older
    np.testing.assert_allclose(got, -DT if late == "forearm" else DT, atol=2e-3)


def test_the_solver_says_whether_each_band_took_its_gyro_bias_from_a_rest() -> None:
    """VQF takes the bias from 1.5 s of stillness; a band that only ever moved has not."""
    q_u, q_f = static_quats(0.0, 0.5, 0.0, 1.0, 0.0)
    solver = VqfArmSolver(DT, heading_correction=False)
    for k in range(150):  # 3 s: the upper band still, the forearm band turning
        solver.update_sensor(sample("upper", k * DT, q_u))
        turning = sample("forearm", k * DT, q_f)
        solver.update_sensor(
            ImuSample("forearm", k * DT, turning.acc_m_s2, np.array([0.0, 0.0, 1.0]) * (1 + k % 7))
        )
        if k == 50:  # 1 s in: not yet
            assert not solver.bias_from_rest("upper")
    assert solver.bias_from_rest("upper") and not solver.bias_from_rest("forearm")
