"""Sensors of the robot as built: a chassis IMU (gyroscope + accelerometer) and wheel encoders.

The formulas are the kernels of :mod:`mipctl._kernels.sensors` (kinematics and the error
model are described there and in ``docs/robot.md``); this module holds the parameters with
their validation and defaults, and thin NumPy wrappers.

Defaults (sources in ``docs/robot.md``): an MPU-6050 set to ±500 °/s and ±4 g at 200 Hz,
mounted on the chassis axis 0.15 m above the axle, with residual biases after a start-up
calibration; encoders with 360 counts per wheel revolution (12 counts per motor turn, both
edges of both channels, on a 30:1 gearbox) read at 200 Hz.

Auxiliary plant states the simulator integrates for the encoders: the absolute wheel angles
(φ_r, φ_l), with derivative :func:`wheel_angle_rates` and φ(0) = α(0) (zero counts at the
start).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from ._kernels import fix as KF
from ._kernels import imperfect as KI
from ._kernels import sensors as KS
from .errors import SensorError
from .fields import check_fields
from .limits import whole_steps

__all__ = ["IMU", "Encoders", "Sensors", "SensorError", "check_period", "wheel_angle_rates", "DEG",
           "startup_calibration", "PositionFix", "FIX_PRESETS"]

DEG = math.pi / 180.0
G0 = 9.80665  # standard gravity: the unit "g" of the datasheet


def check_period(name: str, period: float, dt: float) -> int:
    """Steps of ``dt`` per sample period; the period must be a whole multiple of ``dt``.

    >>> check_period("imu.period", 0.005, 0.001)
    5
    >>> check_period("imu.period", 0.0025, 0.001)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    mipctl.errors.SensorError: imu.period = 0.0025: must be a whole multiple of the simulation step dt = 0.001 ...
    """
    return whole_steps(name, period, dt, 1, SensorError, of=f"the simulation step dt = {dt!r}")


@dataclass(frozen=True)
class IMU:
    """A 6-axis IMU on the chassis; axes those of the chassis (x forward, y left, z up the
    pendulum).

    Attributes
    ----------
    position : (forward, lateral, height) of the sensor from the axle midpoint in the
        chassis frame [m]
    gyro_noise_density [rad/s/√Hz], gyro_bias_walk [rad/s/√s], gyro_lsb [rad/s per count],
    gyro_bias : mean constant bias (x, y, z) [rad/s]; gyro_bias_std : std of the constant
        bias drawn once per run [rad/s]
    accel_noise_density [m/s²/√Hz], accel_bias_walk [m/s²/√s], accel_lsb [m/s² per count],
    accel_bias [m/s²], accel_bias_std [m/s²] : likewise for the accelerometer
    adc_bits : ADC word length (readings clip at −2^(bits−1) and 2^(bits−1) − 1 counts)
    period : sample period [s]

    Examples
    --------
    >>> imu = IMU()
    >>> round(imu.gyro_range / DEG, 1), round(imu.accel_range / G0, 3)
    (500.3, 4.0)
    >>> IMU(gyro_lsb=0.0)
    Traceback (most recent call last):
    ...
    mipctl.errors.SensorError: imu.gyro_lsb = 0.0: must be finite and > 0
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.15)
    gyro_noise_density: float = 0.005 * DEG
    gyro_bias_walk: float = 0.0012 * DEG / 10.0
    gyro_lsb: float = DEG / 65.5
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_bias_std: float = 0.1 * DEG
    accel_noise_density: float = 400e-6 * G0
    accel_bias_walk: float = 1e-4
    accel_lsb: float = G0 / 8192.0
    accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_bias_std: float = 2e-3 * G0
    adc_bits: int = 16
    period: float = 0.005

    def __post_init__(self) -> None:
        check_fields(self, "imu", SensorError, integers=("adc_bits",),
                     zero_ok=("gyro_noise_density", "gyro_bias_walk", "gyro_bias_std", "accel_noise_density",
                              "accel_bias_walk", "accel_bias_std"),
                     vectors={"position": 3, "gyro_bias": 3, "accel_bias": 3})
        bits = self.adc_bits
        if bits != int(bits) or not 2 <= bits <= 32:
            raise SensorError(f"imu.adc_bits = {bits!r}: must be a whole number from 2 to 32")
        object.__setattr__(self, "adc_bits", int(bits))

    @property
    def gyro_range(self) -> float:
        """Positive full scale of the gyroscope [rad/s]."""
        return (2 ** (self.adc_bits - 1) - 1) * self.gyro_lsb

    @property
    def accel_range(self) -> float:
        """Positive full scale of the accelerometer [m/s²]."""
        return (2 ** (self.adc_bits - 1) - 1) * self.accel_lsb

    def noise_std(self) -> tuple[float, float]:
        """Per-sample white-noise std (gyro [rad/s], accelerometer [m/s²]) at this period."""
        return tuple(float(v) for v in KS.imu_noise_std(Sensors(imu=self).as_array()))


@dataclass(frozen=True)
class Encoders:
    """Quadrature encoders on both motor shafts, counted by the microcontroller.

    Attributes
    ----------
    cpr : counts per wheel revolution (counts per motor turn × gear ratio)
    polarity : (right, left) direction of counting, +1 or −1 (mirror-mounted motors)
    period : sample period [s]

    >>> Encoders(cpr=0)
    Traceback (most recent call last):
    ...
    mipctl.errors.SensorError: encoders.cpr = 0: must be finite and > 0
    """

    cpr: float = 360.0
    polarity: tuple[float, float] = (1.0, 1.0)
    period: float = 0.005

    def __post_init__(self) -> None:
        check_fields(self, "encoders", SensorError, vectors={"polarity": 2})
        for side, p in zip(("right", "left"), self.polarity):
            if p not in (1.0, -1.0):
                raise SensorError(f"encoders.polarity = {self.polarity!r}: the {side} entry must be +1 or -1")

    @property
    def resolution(self) -> float:
        """Angle of one count [rad]."""
        return 2.0 * math.pi / self.cpr


@dataclass(frozen=True)
class Sensors:
    """The robot's sensors: IMU and encoders (defaults: ``docs/robot.md``).

    Parameters
    ----------
    imu : IMU
        The chassis IMU (gyro and accelerometer).
    encoders : Encoders
        The two wheel encoders.

    Examples
    --------
    >>> s = Sensors()
    >>> s.as_array().shape
    (22,)
    >>> s.check_periods(0.001)
    {'imu': 5, 'encoders': 5}
    """

    imu: IMU = field(default_factory=IMU)
    encoders: Encoders = field(default_factory=Encoders)

    def __post_init__(self) -> None:
        if not isinstance(self.imu, IMU):
            raise SensorError(f"imu = {self.imu!r}: must be an IMU")
        if not isinstance(self.encoders, Encoders):
            raise SensorError(f"encoders = {self.encoders!r}: must be Encoders")

    def replace(self, **changes) -> "Sensors":
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return {"imu": asdict(self.imu), "encoders": asdict(self.encoders)}

    def check_periods(self, dt: float) -> dict[str, int]:
        """Steps of ``dt`` per sample of each sensor (each period a whole multiple of ``dt``)."""
        return {"imu": check_period("imu.period", self.imu.period, dt),
                "encoders": check_period("encoders.period", self.encoders.period, dt)}

    def as_array(self) -> np.ndarray:
        """The sensor vector ``S`` read by :mod:`mipctl._kernels.sensors` (layout there)."""
        i, e = self.imu, self.encoders
        S = np.zeros(KS.NS)
        S[KS.S_RX:KS.S_RZ + 1] = i.position
        S[KS.S_G_ND], S[KS.S_G_RW], S[KS.S_G_LSB] = i.gyro_noise_density, i.gyro_bias_walk, i.gyro_lsb
        S[KS.S_A_ND], S[KS.S_A_RW], S[KS.S_A_LSB] = i.accel_noise_density, i.accel_bias_walk, i.accel_lsb
        S[KS.S_CMAX] = 2.0 ** (i.adc_bits - 1)
        S[KS.S_T_IMU] = i.period
        S[KS.S_CPR] = e.cpr
        S[KS.S_POL_R], S[KS.S_POL_L] = e.polarity
        S[KS.S_BG:KS.S_BG + 3] = i.gyro_bias
        S[KS.S_BG_STD] = i.gyro_bias_std
        S[KS.S_BA:KS.S_BA + 3] = i.accel_bias
        S[KS.S_BA_STD] = i.accel_bias_std
        return S

    # ------------------------------------------------------------------ NumPy wrappers
    def imu_true(self, state, acc, g: float = 9.8) -> np.ndarray:
        """Error-free (ωx, ωy, ωz, fx, fy, fz) at the IMU for states (..., 7) and the plant's
        accelerations ``acc`` (..., 3) as (θ̈, v̇, α̈) (the order of the kernel
        :func:`~mipctl._kernels.accelerations`)."""
        s = np.asarray(state, dtype=float)
        a = np.asarray(acc, dtype=float)
        out = KS.imu_true(s[..., 3], s[..., 4], s[..., 5], s[..., 6], a[..., 2], a[..., 1], a[..., 0],
                          self.as_array(), g)
        return np.stack(np.broadcast_arrays(*out), axis=-1)

    def initial_bias(self, draws) -> np.ndarray:
        """Constant biases of a run (6,) (gyro then accelerometer) from 6 standard normals."""
        n = np.asarray(draws, dtype=float)
        return np.stack(np.broadcast_arrays(*KS.imu_bias_init(*(n[..., k] for k in range(6)), self.as_array())),
                        axis=-1)

    def bias_step(self, bias, draws) -> np.ndarray:
        """Biases one IMU sample later (random walk) from 6 standard normals."""
        b = np.asarray(bias, dtype=float)
        n = np.asarray(draws, dtype=float)
        out = KS.imu_bias_step(*(b[..., k] for k in range(6)), *(n[..., k] for k in range(6)), self.as_array())
        return np.stack(np.broadcast_arrays(*out), axis=-1)

    def read(self, state, acc, wheel_angles, bias, draws, g: float = 9.8) -> np.ndarray:
        """One sample of readings (..., 8): gyro (3), accelerometer (3), encoder counts (2).

        ``acc`` (..., 3) = (θ̈, v̇, α̈) of the plant at the sampling instant, ``wheel_angles``
        (..., 2) = (φ_r, φ_l), ``bias`` (..., 6) the current biases, ``draws`` (..., 6)
        standard normals for the white noise."""
        s = np.asarray(state, dtype=float)
        a = np.asarray(acc, dtype=float)
        w = np.asarray(wheel_angles, dtype=float)
        b = np.asarray(bias, dtype=float)
        n = np.asarray(draws, dtype=float)
        out = KS.sensor_readings(s[..., 3], s[..., 4], s[..., 5], s[..., 6], a[..., 2], a[..., 1], a[..., 0],
                                 w[..., 0], w[..., 1], *(b[..., k] for k in range(6)),
                                 *(n[..., k] for k in range(6)), self.as_array(), g)
        return np.stack(np.broadcast_arrays(*out), axis=-1)


    def along(self, states, torques, dt: float, params, seed=None, noise: bool = True, extra: float = 1.0):
        """Readings sampled along a recorded run (open loop: nothing reads them back).

        ``states`` (N, 7) recorded every ``dt`` and ``torques`` (N, 2) applied over each step
        (e.g. a :class:`mipctl.Result` recorded at every step).  The wheel angles are
        integrated along the run (trapezoid, from φ = α(0)); at every IMU sample the plant's
        accelerations are those of the model (``extra``: 1 complete, 0 paper) under the torque
        held *into* the sample (zero before the first); the encoders are read at their own
        period and held in between.  ``seed``: the generator of the biases and the noise.

        Returns ``(index, readings (n, 8), wheel_angles (n, 2), bias (n, 6))``, ``index``
        the row of ``states`` of each sample.
        """
        from ._kernels.dynamics import accelerations

        S = np.asarray(states, dtype=float)
        U = np.asarray(torques, dtype=float)
        m_imu = check_period("imu.period", self.imu.period, dt)
        m_enc = check_period("encoders.period", self.encoders.period, dt)
        rates = wheel_angle_rates(S, params)
        phi = S[0, 3] + np.vstack([[0.0, 0.0], np.cumsum(0.5 * (rates[1:] + rates[:-1]) * dt, axis=0)])
        idx = np.arange(0, len(S), m_imu)
        rng = np.random.default_rng(seed)
        bias = self.initial_bias(rng.standard_normal(6) if noise else np.zeros(6))
        held = np.vstack([[0.0, 0.0], U[:-1]])
        acc = np.stack(accelerations(S[idx, 3], S[idx, 4], S[idx, 5], S[idx, 6], held[idx, 0], held[idx, 1],
                                     params.as_array(), extra), axis=-1)
        out = np.empty((len(idx), 8))
        biases = np.empty((len(idx), 6))
        enc_row = 0
        for j, k in enumerate(idx):
            draws = rng.standard_normal(6) if noise else np.zeros(6)
            if k % m_enc == 0:
                enc_row = k
            out[j] = self.read(S[k], acc[j], phi[k], bias, draws, g=params.g)
            out[j, 6:] = KS.encoder_counts(phi[enc_row, 0], phi[enc_row, 1], S[enc_row, 3], self.as_array())
            biases[j] = bias
            if noise:
                bias = self.bias_step(bias, rng.standard_normal(6))
        return idx, out, phi[idx], biases


def wheel_angle_rates(state, params) -> np.ndarray:
    """(φ̇_r, φ̇_l) of states (..., 7): the derivative of the auxiliary wheel-angle states.

    >>> from mipctl import Params
    >>> wheel_angle_rates([0, 0, 0, 0, 0, 1.025, 0], Params.paper()).round(6).tolist()
    [10.0, 10.0]
    """
    s = np.asarray(state, dtype=float)
    out = KS.wheel_angle_rates(s[..., 5], s[..., 6], params.as_array(wheels=True))
    return np.stack(np.broadcast_arrays(*out), axis=-1)


def startup_calibration(gyro, period: float = 0.005, window: float = 0.4, max_std: float = 0.4 * DEG):
    """The firmware's start-up gyro calibration (librobotcontrol's): the gyro readings of a robot
    held still, taken in windows of ``window`` seconds; the first window whose readings' standard
    deviation is below ``max_std`` on every axis is accepted (a window with motion is rejected)
    and its mean is the gyro offset the firmware subtracts.

    Parameters
    ----------
    gyro : (N, 3) gyro readings [rad/s] at ``period`` [s]
    window : the window's length [s] (0.4 s: 80 samples at 200 Hz)
    max_std : the spread below which a window counts as still [rad/s] (0.4 °/s)

    Returns
    -------
    (offsets (3,) [rad/s], the accepted window's first sample)

    Raises
    ------
    SensorError
        when no whole window is still.

    >>> g = np.zeros((160, 3)); g[:80, 1] = np.tile([0.1, -0.1], 40); g[80:] += 0.02
    >>> off, start = startup_calibration(g)
    >>> off.round(3).tolist(), start
    ([0.02, 0.02, 0.02], 80)
    """
    g = np.asarray(gyro, dtype=float)
    if g.ndim != 2 or g.shape[1] != 3:
        raise SensorError(f"gyro: must be (N, 3) readings, got shape {g.shape}")
    k = whole_steps("window", window, period, 2, SensorError, of=f"the gyro's period {period!r}")
    for start in range(0, g.shape[0] - k + 1, k):
        w = g[start:start + k]
        mean, std = KI.window_stats(w.sum(axis=0), (w * w).sum(axis=0), float(k))
        if np.all(std < max_std):
            return mean, start
    raise SensorError(f"gyro: no window of {window!r} s held still (spread below {max_std!r} rad/s on every axis) "
                      f"in {g.shape[0]} samples")


#: the presets of :meth:`PositionFix.preset` (sources: ``docs/robot.md``, "An absolute position fix")
FIX_PRESETS = {
    "mocap": {"rate": 200.0, "noise": 0.0005, "latency": 0.004, "heading_noise": 0.1 * DEG},
    "uwb": {"rate": 10.0, "noise": 0.15, "latency": 0.05, "dropout": 0.05, "outliers": 0.02, "outlier_size": 1.0},
    "camera": {"rate": 20.0, "noise": 0.01, "latency": 0.04, "heading_noise": 1.0 * DEG, "dropout": 0.5,
               "burst": 20},
}
#: the pose filter's chi-square gates (99.9 %: 2 degrees of freedom for the position, 1 for the heading)
FIX_GATES = (13.8155, 10.8276)


@dataclass(frozen=True)
class PositionFix:
    """An absolute position fix of the robot's pose: motion capture, UWB beacons, a camera.

    Attributes
    ----------
    rate : samples per second [Hz] (> 0; its period a whole number of simulation steps)
    noise : white noise std of x and y each [m]
    latency : delay from capture to delivery [s] (>= 0, shorter than the period 1/rate; each
        sample is stamped with its capture time)
    dropout : probability that a sample (a burst of ``burst`` samples) is not delivered, in [0, 1)
    outliers : fraction of delivered samples whose position is off by ``outlier_size`` [m]
        in a random direction, in [0, 1)
    heading_noise : the heading's noise std [rad]; None: the fix does not measure the heading
    burst : samples per dropout decision (1: independent; more: the fix lost for whole bursts,
        as a camera that sees its tags intermittently)

    Examples
    --------
    >>> PositionFix.preset("uwb").rate, PositionFix.preset("mocap").heading_noise is None
    (10.0, False)
    >>> PositionFix(rate=10.0, noise=0.1, latency=0.2)
    Traceback (most recent call last):
    ...
    mipctl.errors.SensorError: fix.latency = 0.2: must be shorter than the period 1/rate = 0.1 s
    """

    rate: float
    noise: float
    latency: float = 0.0
    dropout: float = 0.0
    outliers: float = 0.0
    outlier_size: float = 1.0
    heading_noise: float | None = None
    burst: int = 1

    def __post_init__(self) -> None:
        check_fields(self, "fix", SensorError, zero_ok=("noise", "latency", "dropout", "outliers", "outlier_size",
                                                        "heading_noise"), integers=("burst",))
        for name in ("dropout", "outliers"):
            if getattr(self, name) >= 1.0:
                raise SensorError(f"fix.{name} = {getattr(self, name)!r}: must be within [0, 1)")
        if self.latency >= 1.0 / self.rate:
            raise SensorError(f"fix.latency = {self.latency!r}: must be shorter than the period 1/rate = "
                              f"{1.0 / self.rate:g} s")

    @classmethod
    def preset(cls, name: str) -> "PositionFix":
        """``"mocap"`` (motion capture), ``"uwb"`` (UWB beacons) or ``"camera"`` (AprilTags)."""
        if name not in FIX_PRESETS:
            raise SensorError(f"fix = {name!r}: must be one of {', '.join(map(repr, FIX_PRESETS))} or a PositionFix")
        return cls(**FIX_PRESETS[name])

    def replace(self, **changes) -> "PositionFix":
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def check_steps(self, dt: float, period: float) -> tuple[int, int]:
        """(steps per sample, latency in steps) at the simulation step ``dt``; the pipeline
        (period ``period`` [s]) must still hold the pose of a sample's capture time when it arrives."""
        hold = check_period("fix.period", 1.0 / self.rate, dt)
        lat = whole_steps("fix.latency", self.latency, dt, 0, SensorError, of=f"the simulation step dt = {dt!r}")
        if self.history(period) > KF.NR:
            raise SensorError(f"fix.latency = {self.latency!r}: must be at most {(KF.NR - 3) * period:g} s (the "
                              f"pose history of {KF.NR} pipeline samples)")
        return hold, lat

    def history(self, period: float) -> int:
        """Samples of the pose history (the pose filter's ring, :data:`mipctl._kernels.fix.NR`)
        that a fix of this latency needs on board at the pipeline's ``period`` [s]: the samples
        from its capture to the one that reads it, and one to interpolate in."""
        n = 3
        while self.latency + period > (n - 2) * period:
            n += 1
        return n

    def vector(self, period: float, track: float) -> np.ndarray:
        """The fix's vector ``FV`` (:mod:`mipctl._kernels.fix`): its model, and the pose filter's
        tuning at the pipeline's ``period`` [s] for the believed half-track ``track`` [m]."""
        head = self.heading_noise is not None
        hn = self.heading_noise if head else 0.0
        V = np.zeros(KF.NFV)
        V[[KF.FV_LAT, KF.FV_NOISE, KF.FV_HNOISE, KF.FV_HEAD, KF.FV_DROP, KF.FV_OUT, KF.FV_OUTMAG, KF.FV_T]] = (
            self.latency, self.noise, hn, 1.0 if head else 0.0, self.dropout, self.outliers, self.outlier_size, period)
        # the filter assumes the fix's noise (at least 1 mm, 0.1°), the odometry's random error per
        # metre and radian, a slow walk, and the uncalibrated robot's ±1 % geometry as the scales' prior
        V[KF.FV_RP] = max(self.noise, 1e-3) ** 2
        V[KF.FV_RH] = max(hn, 0.1 * DEG) ** 2
        V[KF.FV_GATE2], V[KF.FV_GATE1] = FIX_GATES
        V[[KF.FV_QP, KF.FV_QH, KF.FV_QT, KF.FV_QTH, KF.FV_QS]] = (1e-6, 1e-5, 1e-8, 1e-9, 1e-10)
        V[[KF.FV_S0P, KF.FV_S0H, KF.FV_S0D, KF.FV_S0T, KF.FV_S0K]] = (0.005, 0.01, 0.01, 0.015, 0.01 / (2.0 * track))
        return V
