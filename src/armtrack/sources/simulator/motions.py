"""Named, seeded arm motions as smooth joint-angle trajectories.

A motion is a :class:`JointTrajectory`: for each of the five degrees of freedom (:data:`KNOT_DOFS`;
evaluated as the ISB angles :data:`DOFS` of :mod:`armtrack.core.anatomy`, radians) a list of knots
``(t_k, v_k)`` joined by minimum-jerk segments ``v0 + (v1 - v0) (10 s^3 - 15 s^4 + 6 s^5)`` (Flash
& Hogan 1985: how people move point to point). Velocity and acceleration vanish at every knot, so
the trajectory is C2 and any two trajectories can be chained seamlessly (:meth:`JointTrajectory.then`).
Between two knots a value moves monotonically, so a trajectory never leaves the range spanned by its knots.

Every motion starts with about two seconds of rest (a static start helps filters initialise), is
seeded by a ``numpy.random.Generator`` and varies with it (amplitudes and speeds drawn within
physical ranges). Motions: ``rest``, ``elbow_flexion``, ``reach_forward``, ``arm_raise`` (elevation
up to ~170 deg: crosses 90 deg of pitch), ``drinking``, ``random`` (whole range of motion) and
``low_elevation`` (random, elevation and elbow flexion below 80 deg); and, outside that standard
set, four that stress the elbow's heading correction (:data:`STRESS_MOTIONS`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Degrees of freedom, in column order of :meth:`JointTrajectory.evaluate` (all radians).
DOFS: tuple[str, ...] = (
    "shoulder_plane",
    "shoulder_elevation",
    "shoulder_rotation",
    "elbow_flexion",
    "elbow_pronation",
)

#: Coordinates of the knots: as :data:`DOFS` but with the shoulder's *axial* rotation
#: ``shoulder_axial = rotation + plane`` instead of ISB ``rotation``. In the Y-X-Y sequence the first
#: turn by ``plane`` also turns the arm about its own axis, so the neutral (elbow hinge axis
#: horizontal when the arm is raised, as people move) is ``rotation = -plane``, i.e. axial 0 in
#: every plane. :meth:`JointTrajectory.evaluate` returns ISB ``rotation = axial - plane``.
KNOT_DOFS: tuple[str, ...] = (
    "shoulder_plane",
    "shoulder_elevation",
    "shoulder_axial",
    "elbow_flexion",
    "elbow_pronation",
)

#: Physical range of motion per knot coordinate in degrees (right arm; pronation 0 = palm
#: forward; axial positive = internal rotation from neutral).
ROM_DEG: dict[str, tuple[float, float]] = {
    "shoulder_plane": (-30.0, 130.0),
    "shoulder_elevation": (5.0, 170.0),
    "shoulder_axial": (-60.0, 80.0),
    "elbow_flexion": (0.0, 145.0),
    "elbow_pronation": (-10.0, 160.0),
}

#: Length of the static start of every motion, seconds.
REST_START_S = 2.0


def min_jerk(s: ArrayLike) -> FloatArray:
    """Minimum-jerk blend ``10 s^3 - 15 s^4 + 6 s^5`` of ``s`` clipped to ``[0, 1]``."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass
class JointTrajectory:
    """Per-DOF knots joined by minimum-jerk segments (see module docstring).

    ``knots_t[i]`` (strictly increasing, seconds) and ``knots_v[i]`` (radians) belong to
    ``KNOT_DOFS[i]`` (shoulder *axial* rotation, not ISB rotation, see :data:`KNOT_DOFS`). Before
    the first knot and after the last one the value is held.
    """

    knots_t: list[FloatArray]
    knots_v: list[FloatArray]

    def __post_init__(self) -> None:
        if len(self.knots_t) != len(KNOT_DOFS) or len(self.knots_v) != len(KNOT_DOFS):
            raise ValueError(f"need knots for {len(KNOT_DOFS)} DOFs {KNOT_DOFS}")
        for name, tk, vk in zip(KNOT_DOFS, self.knots_t, self.knots_v, strict=True):
            if len(tk) == 0 or len(tk) != len(vk):
                raise ValueError(f"{name}: need as many knot times as values (and at least one)")
            if np.any(np.diff(tk) <= 0):
                raise ValueError(f"{name}: knot times must be strictly increasing")

    @property
    def end_s(self) -> float:
        """Time of the last knot of any DOF (after it every value is held)."""
        return float(max(tk[-1] for tk in self.knots_t))

    @property
    def start_s(self) -> float:
        """Time of the first knot of any DOF."""
        return float(min(tk[0] for tk in self.knots_t))

    def final_pose(self) -> FloatArray:
        """The held pose after :attr:`end_s` in knot coordinates (:data:`KNOT_DOFS`), ``(5,)`` rad."""
        return np.array([vk[-1] for vk in self.knots_v])

    def evaluate(self, t: ArrayLike) -> FloatArray:
        """ISB joint angles ``(N, 5)`` rad at times ``t`` ``(N,)`` s, columns in :data:`DOFS` order."""
        t = np.asarray(t, dtype=float)
        out = np.empty((*t.shape, len(DOFS)))
        for i, (tk, vk) in enumerate(zip(self.knots_t, self.knots_v, strict=True)):
            if len(tk) == 1:
                out[..., i] = vk[0]
                continue
            j = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
            t0, t1 = tk[j], tk[j + 1]
            v0, v1 = vk[j], vk[j + 1]
            out[..., i] = v0 + (v1 - v0) * min_jerk((t - t0) / (t1 - t0))
        out[..., 2] -= out[..., 0]  # axial -> ISB rotation
        return out

    def then(self, other: JointTrajectory, transition_s: float) -> JointTrajectory:
        """This trajectory followed by ``other``, shifted to begin ``transition_s`` after :attr:`end_s`.

        The transition from this final pose to ``other``'s first pose is a minimum-jerk move; the
        result stays C2 because every knot has zero velocity and acceleration.
        """
        if transition_s <= 0:
            raise ValueError("transition_s must be positive")
        shift = self.end_s + transition_s - other.start_s
        knots_t, knots_v = [], []
        for tk, vk, tk2, vk2 in zip(self.knots_t, self.knots_v, other.knots_t, other.knots_v, strict=True):
            # hold this DOF until the common end, then move to the other's first knot
            t_hold = [self.end_s] if tk[-1] < self.end_s else []
            knots_t.append(np.concatenate([tk, t_hold, tk2 + shift]))
            knots_v.append(np.concatenate([vk, [vk[-1]] * len(t_hold), vk2]))
        return JointTrajectory(knots_t, knots_v)

    def trimmed(self, before_s: float) -> JointTrajectory:
        """Drop knots no longer needed to evaluate times ``>= before_s`` (values there unchanged)."""
        knots_t, knots_v = [], []
        for tk, vk in zip(self.knots_t, self.knots_v, strict=True):
            first = max(int(np.searchsorted(tk, before_s, side="right")) - 1, 0)
            knots_t.append(tk[first:].copy())
            knots_v.append(vk[first:].copy())
        return JointTrajectory(knots_t, knots_v)


class PoseSequence:
    """Builds a synchronised trajectory: every DOF gets a knot at every step (degrees in, rad out)."""

    def __init__(self, start_pose_deg: dict[str, float]) -> None:
        missing = set(KNOT_DOFS) - set(start_pose_deg)
        if missing:
            raise ValueError(f"start pose lacks {sorted(missing)}")
        self.t = 0.0
        self.pose = {k: float(start_pose_deg[k]) for k in KNOT_DOFS}
        self._t: list[float] = [0.0]
        self._v: list[list[float]] = [[self.pose[k] for k in KNOT_DOFS]]

    def hold(self, seconds: float) -> PoseSequence:
        """Stay still for ``seconds``."""
        return self.move({}, seconds)

    def move(self, pose_deg: dict[str, float], seconds: float) -> PoseSequence:
        """Minimum-jerk move of the DOFs in ``pose_deg`` (others held) lasting ``seconds``."""
        if seconds <= 0:
            raise ValueError("a move must last a positive time")
        unknown = set(pose_deg) - set(KNOT_DOFS)
        if unknown:
            raise ValueError(f"unknown DOFs {sorted(unknown)}; expected some of {KNOT_DOFS}")
        self.pose.update({k: float(v) for k, v in pose_deg.items()})
        self.t += seconds
        self._t.append(self.t)
        self._v.append([self.pose[k] for k in KNOT_DOFS])
        return self

    def build(self) -> JointTrajectory:
        """The trajectory built so far."""
        tk = np.array(self._t)
        vk = np.deg2rad(np.array(self._v))
        return JointTrajectory(
            [tk.copy() for _ in KNOT_DOFS], [vk[:, i].copy() for i in range(len(KNOT_DOFS))]
        )


MotionFn = Callable[[float, np.random.Generator], JointTrajectory]


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def rest_pose(rng: np.random.Generator) -> dict[str, float]:
    """A relaxed hanging arm (degrees): slight elevation, elbow slightly bent, palm towards the thigh."""
    return {
        "shoulder_plane": _u(rng, 0.0, 60.0),
        "shoulder_elevation": _u(rng, 5.0, 12.0),
        "shoulder_axial": _u(rng, -10.0, 20.0),
        "elbow_flexion": _u(rng, 5.0, 20.0),
        "elbow_pronation": _u(rng, 60.0, 90.0),
    }


def rest(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """Standing still with the arm hanging for ``seconds``."""
    return PoseSequence(rest_pose(rng)).hold(max(seconds, REST_START_S)).build()


def elbow_flexion(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """Elbow flexion-extension cycles (0 to ~140 deg) with some pronation, arm hanging."""
    start = rest_pose(rng)
    seq = PoseSequence(start).hold(REST_START_S)
    while seq.t < seconds:
        top = _u(rng, 115.0, 142.0)
        pron_top = start["elbow_pronation"] + _u(rng, -40.0, 30.0)
        seq.move({"elbow_flexion": top, "elbow_pronation": pron_top}, _u(rng, 0.8, 1.6))
        seq.hold(_u(rng, 0.05, 0.4))
        seq.move(
            {"elbow_flexion": _u(rng, 0.0, 10.0), "elbow_pronation": start["elbow_pronation"]},
            _u(rng, 0.8, 1.6),
        )
        seq.hold(_u(rng, 0.05, 0.4))
    return seq.build()


def reach_forward(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """Reaching forward to shoulder height with the elbow extending, and back to rest."""
    start = rest_pose(rng)
    seq = PoseSequence(start).hold(REST_START_S)
    while seq.t < seconds:
        mid = {"shoulder_elevation": _u(rng, 30.0, 45.0), "elbow_flexion": _u(rng, 60.0, 90.0)}
        mid["shoulder_plane"] = _u(rng, 70.0, 95.0)
        seq.move(mid, _u(rng, 0.5, 0.8))
        reach = {
            "shoulder_plane": _u(rng, 75.0, 100.0),
            "shoulder_elevation": _u(rng, 65.0, 95.0),
            "shoulder_axial": _u(rng, -10.0, 15.0),
            "elbow_flexion": _u(rng, 5.0, 20.0),
            "elbow_pronation": _u(rng, 60.0, 100.0),
        }
        seq.move(reach, _u(rng, 0.5, 0.9)).hold(_u(rng, 0.3, 1.0))
        seq.move(start, _u(rng, 1.0, 1.6)).hold(_u(rng, 0.5, 1.5))
    return seq.build()


def arm_raise(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """Raising the straight arm above the head (elevation 155-170 deg) in planes from abduction to flexion."""
    start = rest_pose(rng)
    seq = PoseSequence(start).hold(REST_START_S)
    while seq.t < seconds:
        plane = _u(rng, 0.0, 100.0)
        up = {
            "shoulder_plane": plane,
            "shoulder_elevation": _u(rng, 155.0, 170.0),
            # abducting overhead needs external rotation; flexion overhead much less
            "shoulder_axial": _u(rng, -45.0, -15.0) * (1.0 - plane / 130.0),
            "elbow_flexion": _u(rng, 5.0, 25.0),
            "elbow_pronation": _u(rng, 40.0, 100.0),
        }
        seq.move({"shoulder_plane": plane}, _u(rng, 0.4, 0.8))
        seq.move(up, _u(rng, 1.5, 2.5)).hold(_u(rng, 0.3, 1.2))
        seq.move({**start, "shoulder_plane": plane}, _u(rng, 1.5, 2.5))
        seq.move(start, _u(rng, 0.4, 0.8)).hold(_u(rng, 0.5, 1.5))
    return seq.build()


def drinking(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """Reach for a cup on a table, bring it to the mouth, sip, put it back, return to rest."""
    start = rest_pose(rng)
    seq = PoseSequence(start).hold(REST_START_S)
    while seq.t < seconds:
        cup = {
            "shoulder_plane": _u(rng, 60.0, 85.0),
            "shoulder_elevation": _u(rng, 25.0, 45.0),
            "shoulder_axial": _u(rng, 0.0, 20.0),
            "elbow_flexion": _u(rng, 45.0, 75.0),
            "elbow_pronation": _u(rng, 70.0, 95.0),
        }
        mouth = {
            # hand medial, in front of the face: elbow forward and out, humerus rotated internally
            "shoulder_plane": _u(rng, 65.0, 85.0),
            "shoulder_elevation": _u(rng, 45.0, 60.0),
            "shoulder_axial": _u(rng, 30.0, 50.0),
            "elbow_flexion": _u(rng, 128.0, 142.0),
            "elbow_pronation": _u(rng, 60.0, 85.0),
        }
        seq.move(cup, _u(rng, 0.9, 1.4)).hold(_u(rng, 0.3, 0.6))
        seq.move(mouth, _u(rng, 1.0, 1.5)).hold(_u(rng, 0.2, 0.4))
        # tip the cup: a little more elevation/abduction and supination
        seq.move(
            {
                "shoulder_elevation": mouth["shoulder_elevation"] + _u(rng, 5.0, 15.0),
                "elbow_pronation": mouth["elbow_pronation"] - _u(rng, 10.0, 25.0),
            },
            _u(rng, 0.5, 0.9),
        ).hold(_u(rng, 0.5, 1.2))
        seq.move(mouth, _u(rng, 0.5, 0.9))
        seq.move(cup, _u(rng, 1.0, 1.5)).hold(_u(rng, 0.2, 0.5))
        seq.move(start, _u(rng, 0.9, 1.4)).hold(_u(rng, 0.5, 1.5))
    return seq.build()


def random_knots(
    rng: np.random.Generator,
    t_start: float,
    t_end: float,
    start_deg: float,
    lo_deg: float,
    hi_deg: float,
    speed_deg_s: tuple[float, float] = (40.0, 160.0),
) -> tuple[FloatArray, FloatArray]:
    """Random knots of one DOF from ``t_start`` (value ``start_deg``) until past ``t_end``.

    Targets are uniform in ``[lo_deg, hi_deg]``; each move takes ``|delta| / v`` seconds with a mean
    speed ``v`` uniform in ``speed_deg_s`` (peak 1.875 v), at least 0.4 s; one move in four is
    followed by a short pause. Returns times (s) and values (rad).
    """
    t, v = [t_start], [start_deg]
    while t[-1] < t_end:
        target = _u(rng, lo_deg, hi_deg)
        duration = max(abs(target - v[-1]) / _u(rng, *speed_deg_s), 0.4)
        t.append(t[-1] + duration)
        v.append(target)
        if rng.random() < 0.25:
            t.append(t[-1] + _u(rng, 0.2, 1.0))
            v.append(target)
    return np.array(t), np.deg2rad(np.array(v))


def _random_within(
    seconds: float, rng: np.random.Generator, rom: dict[str, tuple[float, float]]
) -> JointTrajectory:
    start = rest_pose(rng)
    knots_t, knots_v = [], []
    for name in KNOT_DOFS:
        lo, hi = rom[name]
        s = float(np.clip(start[name], lo, hi))
        tk, vk = random_knots(rng, REST_START_S, seconds, s, lo, hi)
        knots_t.append(np.concatenate([[0.0], tk]))
        knots_v.append(np.concatenate([[np.deg2rad(s)], vk]))
    return JointTrajectory(knots_t, knots_v)


def random_motion(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """Random smooth motion over the whole range of motion (:data:`ROM_DEG`), DOFs independent."""
    return _random_within(seconds, rng, ROM_DEG)


#: Range of motion of ``low_elevation`` (degrees): elevation and elbow flexion kept below 80 deg.
LOW_ELEVATION_ROM_DEG: dict[str, tuple[float, float]] = {
    **ROM_DEG,
    "shoulder_elevation": (5.0, 75.0),
    "elbow_flexion": (0.0, 75.0),
}


def low_elevation(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """Random smooth motion with shoulder elevation and elbow flexion below 80 deg (pitch far from 90)."""
    return _random_within(seconds, rng, LOW_ELEVATION_ROM_DEG)


def report_planar(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """The 2017 report's own experiments: the arm lifted forward in the sagittal plane and the elbow
    flexed, both below 80 deg, palm forward (no pronation) and no axial rotation.

    Every rotation is about the body's lateral axis, so with the bands worn as the report assumes
    (sensor y along that axis: ``upper_twist_rad = forearm_twist_rad = pi/2``) the Euler rates the
    report integrates equal the gyroscope's y rate: the conditions its method was made for.
    """
    start = {
        "shoulder_plane": 90.0,
        "shoulder_elevation": _u(rng, 15.0, 25.0),
        "shoulder_axial": 0.0,
        "elbow_flexion": _u(rng, 5.0, 15.0),
        "elbow_pronation": 0.0,
    }
    seq = PoseSequence(start).hold(REST_START_S)
    while seq.t < seconds:
        seq.move(
            {"shoulder_elevation": _u(rng, 15.0, 75.0), "elbow_flexion": _u(rng, 5.0, 75.0)},
            _u(rng, 1.5, 3.0),
        )
        seq.hold(_u(rng, 0.2, 1.0))
    return seq.build()


# ---------------------------------------------------------------- stress motions (bench/sim_review.py)


def _raised_and_held(
    rng: np.random.Generator, pronation_max_deg: float
) -> tuple[dict[str, float], PoseSequence]:
    """The stress motions' still, raised upper arm (degrees) and the sequence that reaches it from rest."""
    hold = {
        "shoulder_plane": _u(rng, 0.0, 100.0),
        "shoulder_elevation": _u(rng, 20.0, 90.0),
        "shoulder_axial": _u(rng, -20.0, 30.0),
        "elbow_flexion": _u(rng, 5.0, 20.0),
        "elbow_pronation": _u(rng, 0.0, pronation_max_deg),
    }
    return hold, PoseSequence(rest_pose(rng)).hold(REST_START_S).move(hold, 1.5).hold(0.5)


def planar_still(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """The upper arm held still and raised (20-90 deg in a random plane), the elbow flexing between
    near-straight and 90-140 deg, pronation held: planar motion, where the elbow's mirror twin fits."""
    _, seq = _raised_and_held(rng, pronation_max_deg=120.0)
    while seq.t < seconds:
        seq.move({"elbow_flexion": _u(rng, 90.0, 140.0)}, _u(rng, 0.8, 2.0)).hold(_u(rng, 0.05, 0.5))
        seq.move({"elbow_flexion": _u(rng, 0.0, 20.0)}, _u(rng, 0.8, 2.0)).hold(_u(rng, 0.05, 0.5))
    return seq.build()


def planar_pron(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """As :func:`planar_still`, with the forearm turning 30-100 deg as the elbow flexes."""
    hold, seq = _raised_and_held(rng, pronation_max_deg=60.0)
    while seq.t < seconds:
        top = {
            "elbow_flexion": _u(rng, 90.0, 140.0),
            "elbow_pronation": hold["elbow_pronation"] + _u(rng, 30.0, 100.0),
        }
        seq.move(top, _u(rng, 0.8, 2.0)).hold(_u(rng, 0.05, 0.5))
        down = {"elbow_flexion": _u(rng, 0.0, 20.0), "elbow_pronation": hold["elbow_pronation"]}
        seq.move(down, _u(rng, 0.8, 2.0)).hold(_u(rng, 0.05, 0.5))
    return seq.build()


def curl_nopron(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """Biceps curls: the upper arm hanging still, the forearm not turning."""
    start = rest_pose(rng)
    seq = PoseSequence(start).hold(REST_START_S)
    while seq.t < seconds:
        seq.move({"elbow_flexion": _u(rng, 100.0, 142.0)}, _u(rng, 0.8, 1.6)).hold(_u(rng, 0.05, 0.4))
        seq.move({"elbow_flexion": _u(rng, 0.0, 15.0)}, _u(rng, 0.8, 1.6)).hold(_u(rng, 0.05, 0.4))
    return seq.build()


def reach_vary(seconds: float, rng: np.random.Generator) -> JointTrajectory:
    """Reaches in random planes and heights, the elbow extending on the way out, back to rest."""
    start = rest_pose(rng)
    seq = PoseSequence(start).hold(REST_START_S)
    while seq.t < seconds:
        reach = {
            "shoulder_plane": _u(rng, 0.0, 120.0),
            "shoulder_elevation": _u(rng, 30.0, 120.0),
            "shoulder_axial": _u(rng, -30.0, 40.0),
            "elbow_flexion": _u(rng, 0.0, 40.0),
            "elbow_pronation": _u(rng, 20.0, 120.0),
        }
        seq.move({"elbow_flexion": _u(rng, 60.0, 110.0)}, _u(rng, 0.4, 0.8))
        seq.move(reach, _u(rng, 0.7, 1.4)).hold(_u(rng, 0.2, 1.0))
        seq.move(start, _u(rng, 1.0, 1.6)).hold(_u(rng, 0.3, 1.2))
    return seq.build()


#: Motions made to stress the elbow's heading correction (``bench/sim_review.py``): not in
#: :func:`list_motions` (the standard set the benchmarks and tests sweep), found by :func:`get_motion`.
STRESS_MOTIONS: dict[str, MotionFn] = {
    "planar_still": planar_still,
    "planar_pron": planar_pron,
    "curl_nopron": curl_nopron,
    "reach_vary": reach_vary,
}


#: Registry of named motions: ``MOTIONS[name](seconds, rng) -> JointTrajectory``.
MOTIONS: dict[str, MotionFn] = {
    "rest": rest,
    "elbow_flexion": elbow_flexion,
    "reach_forward": reach_forward,
    "arm_raise": arm_raise,
    "drinking": drinking,
    "random": random_motion,
    "low_elevation": low_elevation,
    "report_planar": report_planar,
}


def list_motions() -> list[str]:
    """Names of the standard motions."""
    return list(MOTIONS)


def list_stress_motions() -> list[str]:
    """Names of the stress motions (:data:`STRESS_MOTIONS`)."""
    return list(STRESS_MOTIONS)


def get_motion(name: str) -> MotionFn:
    """The motion called ``name``; ``KeyError`` naming the known motions otherwise."""
    try:
        return {**MOTIONS, **STRESS_MOTIONS}[name]
    except KeyError:
        known = ", ".join([*MOTIONS, *STRESS_MOTIONS])
        raise KeyError(f"unknown motion {name!r}; known motions: {known}") from None
