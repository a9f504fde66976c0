"""A Myo-like sensor model: what one armband makes of its ideal signals.

Per sample, in this order (every part switchable through :class:`SensorModel`):

* **accelerometer** (Myo scale: g): ideal specific force / 9.80665 + white noise, saturated to the
  int16 range of a +-16 g scale (``[-32768, 32767] / 2048`` g), quantised to 1/2048 g;
* **gyroscope** (deg/s): ideal rate + bias + white noise, saturated at +-2000 deg/s, quantised to
  1/16 deg/s. The bias starts at a random constant (uniform in +-``gyr_bias_init_deg_s`` per axis)
  and drifts as a random walk (``gyr_bias_rw_deg_s_sqrt_s`` deg/s per sqrt(s));
* **onboard quaternion** like the Myo's: the true ``q_world_from_sensor`` (tilt correct), turned
  about world z by a heading offset plus a drift ``onboard_yaw_drift_deg_min * t`` (deg/min; 0 = none),
  quantised to 1/16384 per component (not renormalised: as the device sends it, sign ``w >= 0``);
* **timestamps**: the device samples at exact instants ``t_true``; the host stamps each packet at
  ``t_true + latency_s + jitter`` with Gaussian jitter of std ``timestamp_jitter_s``, clipped to
  +-min(4 std, 0.45 period) so stamps stay in order (default latency 10 ms, a BLE delivery delay;
  it also keeps the first stamps positive);
* **soft-tissue wobble** (``soft_tissue_deg``, default 0 = rigid): the band turns on the muscle
  relative to its bone, a damped spring (``soft_tissue_hz``, ``soft_tissue_damping``) driven by the
  segment's angular acceleration (:mod:`.soft_tissue`); it changes the band's true orientation, so
  the simulator applies it before this model (the ideal signals handed to :meth:`MyoSensorState.apply`
  already contain it);
* **band slip** (``slip_deg``, default 0 = none): the band turns about its segment's long axis (the
  band's x) by ``slip_deg`` between ``slip_at_s`` and ``slip_at_s + slip_s`` (minimum-jerk profile)
  and stays there, as a Myo slides round the arm during a long session; like the wobble it changes
  the band's true orientation and is applied by the simulator before this model;
* **dropped packets**: each packet is lost with probability ``drop_prob``; in addition a burst of
  losses starts with probability ``burst_prob`` per packet and lasts a geometric number of packets
  of mean ``burst_len_mean``. Lost packets simply do not appear.

Default noise levels follow the Myo's MPU-9150: accelerometer noise density 400 ug/sqrt(Hz) over a
~44 Hz low-pass is ~2.7 mg, rounded up to 4 mg for band wobble; gyroscope total RMS noise 0.06 deg/s
(datasheet, 100 Hz low-pass).

:class:`MyoSensorState` carries the state that must continue across chunks (bias random walk,
an unfinished burst of losses, the wobble's spring) so a live twin can generate one chunk after another.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armtrack.core.quat import canonical, heading_quat, qmult
from armtrack.core.recording import GRAVITY_M_S2
from armtrack.sources.simulator.soft_tissue import SoftTissueState

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

ACC_LSB_PER_G = 2048.0
GYR_LSB_PER_DEG_S = 16.0
QUAT_LSB = 16384.0
INT16_MIN, INT16_MAX = -32768, 32767


@dataclass(frozen=True)
class SensorModel:
    """Documented parameters of one simulated Myo (see module docstring; 0 switches a part off)."""

    acc_noise_g: float = 0.004
    gyr_noise_deg_s: float = 0.06
    gyr_bias_init_deg_s: float = 1.0
    gyr_bias_rw_deg_s_sqrt_s: float = 0.01
    acc_range_g: float = 16.0
    gyr_range_deg_s: float = 2000.0
    quantise: bool = True
    onboard_quat: bool = True
    onboard_yaw_drift_deg_min: float = 1.0
    onboard_heading_offset_deg: float = 0.0
    timestamp_jitter_s: float = 0.0015
    latency_s: float = 0.01
    drop_prob: float = 0.0
    burst_prob: float = 0.0
    burst_len_mean: float = 5.0
    #: RMS wobble of the band on the muscle at typical motion, deg (0 = rigidly mounted)
    soft_tissue_deg: float = 0.0
    #: natural frequency of the band-on-tissue spring, Hz
    soft_tissue_hz: float = 7.0
    #: damping ratio of the band-on-tissue spring
    soft_tissue_damping: float = 0.4
    #: band slip about its segment's long axis (the band's x), deg (0 = the band stays put)
    slip_deg: float = 0.0
    #: time (s) at which the slip starts
    slip_at_s: float = 0.0
    #: duration (s) of the slip (minimum-jerk from 0 to ``slip_deg``)
    slip_s: float = 2.0

    def __post_init__(self) -> None:
        for name in (
            "acc_noise_g",
            "gyr_noise_deg_s",
            "gyr_bias_init_deg_s",
            "gyr_bias_rw_deg_s_sqrt_s",
            "timestamp_jitter_s",
            "latency_s",
            "soft_tissue_deg",
            "slip_at_s",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"SensorModel.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("drop_prob", "burst_prob"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"SensorModel.{name} must lie in [0, 1), got {getattr(self, name)}")
        if self.burst_len_mean < 1.0:
            raise ValueError("SensorModel.burst_len_mean must be >= 1 packet")
        if self.acc_range_g <= 0 or self.gyr_range_deg_s <= 0:
            raise ValueError("SensorModel ranges must be positive")
        if not self.soft_tissue_hz > 0 or not self.soft_tissue_damping > 0:
            raise ValueError(
                "SensorModel.soft_tissue_hz and soft_tissue_damping must be positive, got "
                f"{self.soft_tissue_hz} Hz and {self.soft_tissue_damping}"
            )

        if not self.slip_s > 0:
            raise ValueError(f"SensorModel.slip_s must be positive, got {self.slip_s}")

    @property
    def slips(self) -> bool:
        """Whether the band slips on its segment during the session (``slip_deg`` != 0)."""
        return self.slip_deg != 0.0

    def slip_rad(self, t_s: ArrayLike) -> FloatArray:
        """The slip angle (rad) about the band's x at instants ``t_s`` (minimum-jerk, then held)."""
        s = np.clip((np.asarray(t_s, dtype=float) - self.slip_at_s) / self.slip_s, 0.0, 1.0)
        # p(s) = 10 s^3 - 15 s^4 + 6 s^5, evaluated as 1 - p(1 - s) past the middle: near s = 1 the
        # direct form rounds above 1 before it ends there (not monotone by 1e-15)
        lo = np.minimum(s, 1.0 - s)
        p_lo = lo**3 * (10.0 - 15.0 * lo + 6.0 * lo * lo)
        return np.deg2rad(self.slip_deg) * np.where(s <= 0.5, p_lo, 1.0 - p_lo)

    @classmethod
    def ideal(cls) -> SensorModel:
        """No noise, bias, drift, jitter, latency, drops, saturation or quantisation (ranges ~infinite)."""
        return cls(
            acc_noise_g=0.0,
            gyr_noise_deg_s=0.0,
            gyr_bias_init_deg_s=0.0,
            gyr_bias_rw_deg_s_sqrt_s=0.0,
            acc_range_g=1e9,
            gyr_range_deg_s=1e12,
            quantise=False,
            onboard_yaw_drift_deg_min=0.0,
            timestamp_jitter_s=0.0,
            latency_s=0.0,
        )

    def with_(self, **changes: float | bool) -> SensorModel:
        """A copy with some parameters changed."""
        return replace(self, **changes)  # type: ignore[arg-type]


@dataclass
class RawMyo:
    """One chunk of one sensor's output at Myo scale, before conversion to SI.

    All arrays cover every true sample instant (``N`` rows); ``arrived`` says which packets reached
    the host. ``acc_g`` in g, ``gyr_deg_s`` in deg/s, ``quat_wxyz`` the onboard quaternion or None,
    ``t_host_s`` the host stamps, ``gyr_bias_deg_s`` the true bias, deg/s.
    """

    t_true_s: FloatArray
    t_host_s: FloatArray
    acc_g: FloatArray
    gyr_deg_s: FloatArray
    quat_wxyz: FloatArray | None
    gyr_bias_deg_s: FloatArray
    arrived: BoolArray

    @property
    def acc_m_s2(self) -> FloatArray:
        """Accelerometer in m/s^2."""
        return self.acc_g * GRAVITY_M_S2

    @property
    def gyr_rad_s(self) -> FloatArray:
        """Gyroscope in rad/s."""
        return np.deg2rad(self.gyr_deg_s)


def _quantise(x: FloatArray, lsb_per_unit: float, lo: int, hi: int) -> FloatArray:
    return np.clip(np.round(x * lsb_per_unit), lo, hi) / lsb_per_unit


class MyoSensorState:
    """Seeded, stateful sensor model of one band; call :meth:`apply` on consecutive chunks."""

    def __init__(self, model: SensorModel, rate_hz: float, rng: np.random.Generator) -> None:
        if rate_hz <= 0:
            raise ValueError("rate_hz must be positive")
        self.model = model
        self.rate_hz = float(rate_hz)
        self.rng = rng
        self.bias_deg_s = rng.uniform(-1.0, 1.0, 3) * model.gyr_bias_init_deg_s
        self._burst_left = 0
        self._t_last: float | None = None
        #: the band's wobble on the tissue (state carried across chunks), None when rigid
        self.soft_tissue: SoftTissueState | None = None
        if model.soft_tissue_deg > 0:
            self.soft_tissue = SoftTissueState(
                model.soft_tissue_deg, model.soft_tissue_hz, model.soft_tissue_damping, rate_hz
            )

    def _drops(self, n: int) -> BoolArray:
        m = self.model
        lost = self.rng.random(n) < m.drop_prob if m.drop_prob > 0 else np.zeros(n, dtype=bool)
        cover = np.zeros(n + 1, dtype=np.int64)
        if self._burst_left > 0:
            k = min(self._burst_left, n)
            cover[0] += 1
            cover[k] -= 1
            self._burst_left -= k
        if m.burst_prob > 0:
            starts = np.flatnonzero(self.rng.random(n) < m.burst_prob)
            lengths = self.rng.geometric(1.0 / m.burst_len_mean, len(starts))
            ends = starts + lengths
            np.add.at(cover, starts, 1)
            np.add.at(cover, np.minimum(ends, n), -1)
            if len(ends):
                self._burst_left = max(self._burst_left, int(ends.max()) - n)
        lost |= np.cumsum(cover[:n]) > 0
        return ~lost

    def _bias(self, t_true: FloatArray) -> FloatArray:
        m = self.model
        n = len(t_true)
        if m.gyr_bias_rw_deg_s_sqrt_s == 0 or n == 0:
            self._t_last = float(t_true[-1]) if n else self._t_last
            return np.broadcast_to(self.bias_deg_s, (n, 3)).copy()
        t_prev = t_true[0] - 1.0 / self.rate_hz if self._t_last is None else self._t_last
        dt = np.diff(np.concatenate([[t_prev], t_true]))
        steps = self.rng.standard_normal((n, 3)) * (m.gyr_bias_rw_deg_s_sqrt_s * np.sqrt(dt))[:, None]
        bias = self.bias_deg_s + np.cumsum(steps, axis=0)
        self.bias_deg_s = bias[-1].copy()
        self._t_last = float(t_true[-1])
        return bias

    def apply(
        self, t_true: ArrayLike, acc_m_s2: ArrayLike, gyr_rad_s: ArrayLike, q_world_from_sensor: ArrayLike
    ) -> RawMyo:
        """Turn ideal signals at instants ``t_true`` (s, SI, sensor frame) into Myo output."""
        m = self.model
        t_true = np.asarray(t_true, dtype=float)
        n = len(t_true)
        acc_g = np.asarray(acc_m_s2, dtype=float) / GRAVITY_M_S2
        if m.acc_noise_g > 0:
            acc_g = acc_g + self.rng.standard_normal((n, 3)) * m.acc_noise_g
        bias = self._bias(t_true)
        gyr = np.rad2deg(np.asarray(gyr_rad_s, dtype=float)) + bias
        if m.gyr_noise_deg_s > 0:
            gyr = gyr + self.rng.standard_normal((n, 3)) * m.gyr_noise_deg_s
        if m.quantise:
            acc_lim = m.acc_range_g * ACC_LSB_PER_G
            acc_g = _quantise(acc_g, ACC_LSB_PER_G, max(INT16_MIN, -acc_lim), min(INT16_MAX, acc_lim))
            gyr_lim = min(m.gyr_range_deg_s * GYR_LSB_PER_DEG_S, INT16_MAX)
            gyr = _quantise(gyr, GYR_LSB_PER_DEG_S, -gyr_lim, gyr_lim)
        else:
            acc_g = np.clip(acc_g, -m.acc_range_g, m.acc_range_g)
            gyr = np.clip(gyr, -m.gyr_range_deg_s, m.gyr_range_deg_s)
        quat = None
        if m.onboard_quat:
            yaw = np.deg2rad(m.onboard_heading_offset_deg + m.onboard_yaw_drift_deg_min * t_true / 60.0)
            quat = canonical(qmult(heading_quat(yaw), np.asarray(q_world_from_sensor, dtype=float)))
            if m.quantise:
                quat = _quantise(quat, QUAT_LSB, INT16_MIN, INT16_MAX)
        t_host = t_true + m.latency_s
        if m.timestamp_jitter_s > 0:
            clip = min(4.0 * m.timestamp_jitter_s, 0.45 / self.rate_hz)
            t_host = t_host + np.clip(self.rng.standard_normal(n) * m.timestamp_jitter_s, -clip, clip)
        return RawMyo(
            t_true_s=t_true,
            t_host_s=t_host,
            acc_g=acc_g,
            gyr_deg_s=gyr,
            quat_wxyz=quat,
            gyr_bias_deg_s=bias,
            arrived=self._drops(n),
        )
