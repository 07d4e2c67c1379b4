"""State estimators of the robot as built: complementary filter and extended Kalman filter.

Both turn IMU and encoder readings into the controller's estimate (x, y, θ, α, α̇, v, θ̇);
the filters are the kernels of :mod:`mipctl._kernels.estimators` (equations there and in
``docs/robot.md``), these classes hold their tuning and their state.

Readings, one sample: ``(gx, gy, gz, ax, ay, az, cnt_r, cnt_l)`` — gyro [rad/s],
accelerometer [m/s²] in the chassis axes, encoder counts — and the battery voltage [V].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._kernels import estimators as KE
from .actuators import DCMotor
from .params import Params
from .sensors import IMU, Sensors
from .errors import EstimatorError
from .fields import check_fields

__all__ = ["Estimator", "EKFTuning", "CFTuning", "ExtendedKalmanFilter", "ComplementaryFilter", "EstimatorError",
           "get_estimator", "ESTIMATORS", "READING_NAMES", "ESTIMATE_NAMES", "EKFConsistency", "ekf_consistency"]

READING_NAMES = ("gx", "gy", "gz", "ax", "ay", "az", "cnt_r", "cnt_l")
ESTIMATE_NAMES = ("x", "y", "theta", "alpha", "alpha_dot", "v", "theta_dot")


@dataclass(frozen=True)
class EKFTuning:
    """Tuning of :class:`ExtendedKalmanFilter` (defaults and their reasons: ``docs/robot.md``).

    period : sample period T [s]
    q_alpha, q_v, q_theta : process noise densities on α̈ [(rad/s²)²/Hz], v̇ [(m/s²)²/Hz],
        θ̈ [(rad/s²)²/Hz] (unmodelled torque: friction, parameter error)
    q_phi : on the wheel angles [(rad/s)²/Hz] (slip)
    q_bias : on the gyro biases [(rad/s)²/s]; ``None``: the IMU's bias walk squared
    r_gyro, r_accel, r_enc : measurement variances per sample; ``None``: from the sensor
        models (white noise + quantisation; encoder: resolution²/12)
    accel_model_std : std added to the accelerometer's (model error: the specific force
        depends on the torque the model assumes) [m/s²]
    s0_alpha, s0_alpha_dot, s0_v, s0_theta_dot, s0_phi, s0_bias : initial stds
    friction_viscous [N m s/rad], friction_coulomb [N m], friction_smoothing [rad/s] : the
        wheel friction the model assumes (identified by the builder; default that of
        :class:`mipctl.WheelFriction`, the simulator's default; zeros for none)
    heading : "encoders" (θ from the wheel angles, scaled by the believed R/b) or "gyro"
        (gyro-aided: the filtered yaw rate integrated)
    """

    period: float = 0.005
    q_alpha: float = 4.0
    q_v: float = 0.1
    q_theta: float = 1.0
    q_phi: float = 1e-6
    q_bias: float | None = None
    r_gyro: float | None = None
    r_accel: float | None = None
    r_enc: float | None = None
    accel_model_std: float = 0.3
    s0_alpha: float = 0.02
    s0_alpha_dot: float = 0.1
    s0_v: float = 0.1
    s0_theta_dot: float = 0.1
    s0_phi: float = 1e-3
    s0_bias: float = 2e-3
    friction_viscous: float = 0.01
    friction_coulomb: float = 0.03
    friction_smoothing: float = 0.02
    heading: str = "encoders"

    def __post_init__(self) -> None:
        if self.heading not in ("encoders", "gyro"):
            raise EstimatorError(f"ekf.heading = {self.heading!r}: must be 'encoders' or 'gyro'")
        check_fields(self, "ekf", EstimatorError, zero_ok=("q_phi", "q_bias", "accel_model_std", "friction_viscous",
                                                           "friction_coulomb"), skip=("heading",))

    def as_array(self, sensors: Sensors) -> np.ndarray:
        """The tuning vector ``E`` of :func:`mipctl._kernels.estimators.ekf_step`."""
        imu, enc = sensors.imu, sensors.encoders
        sg, sa = imu.noise_std()
        E = np.zeros(KE.NE_EKF)
        E[KE.E_T] = self.period
        E[KE.E_Q_AL], E[KE.E_Q_V], E[KE.E_Q_TH], E[KE.E_Q_PHI] = self.q_alpha, self.q_v, self.q_theta, self.q_phi
        E[KE.E_Q_B] = imu.gyro_bias_walk ** 2 if self.q_bias is None else self.q_bias
        E[KE.E_R_G] = sg * sg + imu.gyro_lsb ** 2 / 12.0 if self.r_gyro is None else self.r_gyro
        E[KE.E_R_A] = (sa * sa + imu.accel_lsb ** 2 / 12.0 + self.accel_model_std ** 2 if self.r_accel is None
                       else self.r_accel)
        E[KE.E_R_E] = enc.resolution ** 2 / 12.0 if self.r_enc is None else self.r_enc
        E[KE.E_S0_AL:KE.E_S0_B + 1] = (self.s0_alpha, self.s0_alpha_dot, self.s0_v, self.s0_theta_dot,
                                       self.s0_phi, self.s0_bias)
        E[KE.E_FV], E[KE.E_FC], E[KE.E_FS] = self.friction_viscous, self.friction_coulomb, self.friction_smoothing
        E[KE.E_HEAD] = 1.0 if self.heading == "gyro" else 0.0
        return E


@dataclass(frozen=True)
class CFTuning:
    """Tuning of :class:`ComplementaryFilter`.

    period : sample period T [s]
    tau : crossover time constant of the tilt filter [s] (gyro above 1/(2πτ), accelerometer
        below)
    tau_v : time constant of the low-pass on the encoder speed [s]
    gyro_offset : (x, y, z) offsets subtracted from the gyro (calibrated at rest) [rad/s]
    """

    period: float = 0.005
    tau: float = 0.5
    tau_v: float = 0.02
    gyro_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        check_fields(self, "cf", EstimatorError, vectors={"gyro_offset": 3})

    def as_array(self, sensors: Sensors) -> np.ndarray:
        """The tuning vector ``E`` of :func:`mipctl._kernels.estimators.cf_step`."""
        E = np.zeros(KE.NE_CF)
        E[KE.F_T], E[KE.F_TAU], E[KE.F_TAU_V] = self.period, self.tau, self.tau_v
        E[KE.F_BX:KE.F_BZ + 1] = self.gyro_offset
        return E


def _split(a, n: int, name: str) -> list[np.ndarray]:
    a = np.asarray(a, dtype=float)
    if a.shape[-1:] != (n,):
        raise EstimatorError(f"{name}: last dimension must be {n}, got shape {a.shape}")
    return [a[..., i] for i in range(n)]


def _stack(values) -> np.ndarray:
    return np.stack(np.broadcast_arrays(*values), axis=0)


class _Estimator:
    """Common part: parameters, state vector ``Z`` (nz, ...) and the kernel calls."""

    name = "estimator"
    init_kernel = step_kernel = None  # names in mipctl._kernels.onboard / estimators
    nz = 0

    def __init__(self, params: Params | None, sensors: Sensors | None, motor: DCMotor | None, tuning) -> None:
        self.params = params if params is not None else Params.paper()
        self.sensors = sensors if sensors is not None else Sensors()
        self.motor = motor if motor is not None else DCMotor()
        self.tuning = tuning
        self.vectors = {"P": self.params.as_array(wheels=True), "M": self.motor.as_array(),
                        "S": self.sensors.as_array(), "E": tuning.as_array(self.sensors)}
        self.Z: np.ndarray | None = None
        self.estimate: np.ndarray | None = None

    def check_period(self, dt: float) -> int:
        """Steps of ``dt`` per sample; the estimator's period must be a whole multiple of ``dt``."""
        from .sensors import check_period

        return check_period(f"{self.name}.period", self.tuning.period, dt)

    def reset(self, x0=(0.0,) * 7, counts=(0.0, 0.0)) -> None:
        """Start from the state guess ``x0`` (..., 7) and the encoder counts at the start."""
        V = self.vectors
        init = getattr(KE, self.init_kernel)
        Z = init(*_split(x0, 7, "x0"), *_split(counts, 2, "counts"), V["P"], V["S"], V["E"])
        self.Z = _stack(Z)
        self.estimate = np.stack(np.broadcast_arrays(*_split(x0, 7, "x0")), axis=-1)

    def _step(self, readings, vbat) -> np.ndarray:
        if self.Z is None:
            self.reset()
        V = self.vectors
        vb = self.motor.battery_voltage if vbat is None else vbat
        out = getattr(KE, self.step_kernel)(self.Z, *_split(readings, 8, "readings"), vb, V["P"], V["M"], V["S"],
                                            V["E"])
        self.Z = _stack(out[0])
        self.estimate = np.stack(np.broadcast_arrays(*out[1:]), axis=-1)
        return self.estimate


class ExtendedKalmanFilter(_Estimator):
    """EKF on the complete model with odometry (state ξ = (α, α̇, v, θ̇, φ_r, φ_l, b_x, b_y,
    b_z), see :mod:`mipctl._kernels.estimators`).

    Parameters
    ----------
    params : the parameters the robot believes (Table 2 by default)
    sensors, motor : the robot's sensors and motors (defaults of :mod:`mipctl.sensors`,
        :mod:`mipctl.actuators`)
    tuning : :class:`EKFTuning` or a dict of overrides

    Examples
    --------
    >>> ekf = ExtendedKalmanFilter()
    >>> ekf.reset([0, 0, 0, 0.0, 0, 0, 0])
    >>> est = ekf.step([0, 0, 0, 0, 0, 9.8, 0, 0], duty=(0.0, 0.0))
    >>> est.shape, bool(abs(est[3]) < 1e-3)
    ((7,), True)
    """

    name = "ekf"
    init_kernel, step_kernel = "ekf_init", "ekf_step"
    nz = KE.NZ_EKF

    def __init__(self, params: Params | None = None, sensors: Sensors | None = None, motor: DCMotor | None = None,
                 tuning: "EKFTuning | dict | None" = None) -> None:
        if isinstance(tuning, dict):
            tuning = EKFTuning(**tuning)
        super().__init__(params, sensors, motor, tuning or EKFTuning())

    def step(self, readings, vbat: float | None = None, duty=(0.0, 0.0)) -> np.ndarray:
        """Advance to the next sample: ``duty`` = the duty cycles applied since the previous
        one (they drive the model), ``readings`` (..., 8) those of this sample; returns the
        estimate (..., 7)."""
        if self.Z is None:
            self.reset()
        d = _split(duty, 2, "duty")
        Z = np.array(self.Z, copy=True)
        Z[KE.Z_DR], Z[KE.Z_DL] = d[0], d[1]
        self.Z = Z
        return self._step(readings, vbat)

    @property
    def covariance(self) -> np.ndarray:
        """Covariance of ξ (9, 9, ...)."""
        return self.Z[KE.Z_P:KE.Z_P + 81].reshape((9, 9) + self.Z.shape[1:])

    @property
    def xi(self) -> np.ndarray:
        """The filter's state ξ = (α, α̇, v, θ̇, φ_r, φ_l, b_x, b_y, b_z) (9, ...)."""
        return self.Z[:KE.NX]


class ComplementaryFilter(_Estimator):
    """The hobbyist's complementary filter for the tilt, gyro rates, filtered encoder speed
    and odometry (see :mod:`mipctl._kernels.estimators`).

    Examples
    --------
    >>> cf = ComplementaryFilter()
    >>> cf.reset([0, 0, 0, 0.1, 0, 0, 0])
    >>> round(float(cf.step([0, 0, 0, 0, 0, 9.8, 0, 0])[3]), 4)  # level accelerometer: decays
    0.099
    """

    name = "cf"
    init_kernel, step_kernel = "cf_init", "cf_step"
    nz = KE.NZ_CF

    def __init__(self, params: Params | None = None, sensors: Sensors | None = None, motor: DCMotor | None = None,
                 tuning: "CFTuning | dict | None" = None) -> None:
        if isinstance(tuning, dict):
            tuning = CFTuning(**tuning)
        super().__init__(params, sensors, motor, tuning or CFTuning())

    def step(self, readings, vbat: float | None = None, duty=None) -> np.ndarray:
        """Advance to the next sample with ``readings`` (..., 8); returns the estimate (..., 7)."""
        return self._step(readings, vbat)


ESTIMATORS = {"ekf": ExtendedKalmanFilter, "cf": ComplementaryFilter}


def get_estimator(name: str, **options) -> _Estimator:
    """An estimator by name ("ekf" or "cf")."""
    if name not in ESTIMATORS:
        raise EstimatorError(f"estimator {name!r}: must be one of {sorted(ESTIMATORS)}")
    return ESTIMATORS[name](**options)


@dataclass(frozen=True)
class Estimator:
    """The realism part of the robot's state estimation (:class:`mipctl.Realism`,
    ``estimator=``): which filter the on-board pipeline runs ("ekf" or "cf") and its tuning
    (None: the defaults of :class:`EKFTuning` / :class:`CFTuning`; a dict: overrides).

    Parameters
    ----------
    kind : {"ekf", "cf"}
        The extended Kalman filter or the complementary filter.
    tuning : EKFTuning, CFTuning, dict or None
        The filter's tuning (None: its defaults; a dict: overrides of them).

    Examples
    --------
    >>> Estimator("cf").period
    0.005
    >>> Estimator("kalman")
    Traceback (most recent call last):
    ...
    mipctl.errors.EstimatorError: estimator.kind = 'kalman': must be one of 'cf', 'ekf'
    """

    kind: str = "ekf"
    tuning: "EKFTuning | CFTuning | dict | None" = None

    def __post_init__(self) -> None:
        if self.kind not in ESTIMATORS:
            raise EstimatorError(f"estimator.kind = {self.kind!r}: must be one of "
                                 f"{', '.join(repr(k) for k in sorted(ESTIMATORS))}")
        cls = EKFTuning if self.kind == "ekf" else CFTuning
        t = self.tuning
        if t is None:
            t = cls()
        elif isinstance(t, dict):
            try:
                t = cls(**t)
            except TypeError as exc:
                raise EstimatorError(f"estimator.tuning: {exc}") from None
        if not isinstance(t, cls):
            raise EstimatorError(f"estimator.tuning = {self.tuning!r}: must be a {cls.__name__} for kind "
                                 f"{self.kind!r}")
        object.__setattr__(self, "tuning", t)

    @property
    def period(self) -> float:
        return self.tuning.period

    def vector(self, sensors: Sensors) -> np.ndarray:
        """The tuning vector ``E`` of the filter's kernels."""
        return self.tuning.as_array(sensors)

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import asdict

        return {"kind": self.kind, "tuning": asdict(self.tuning)}


# ------------------------------------------------------------------ consistency on its own model
@dataclass(frozen=True)
class EKFConsistency:
    """What :func:`ekf_consistency` saw, at every step of every run.

    nees : (steps, runs) normalised estimation error squared of ξ (9 degrees of freedom)
    ratios : (steps, 9, runs) each component's squared error over its variance
    truth : (steps, 9, runs) the true ξ = (α, α̇, v, θ̇, φ_r, φ_l, b_x, b_y, b_z)
    """

    nees: np.ndarray
    ratios: np.ndarray
    truth: np.ndarray


def ekf_consistency(q_theta: float = 1e-4, s0_theta_dot: float = 1e-3, steps: int = 300, runs: int = 200,
                    seed: int = 2) -> EKFConsistency:
    """Monte-Carlo runs of the EKF on its own model (``docs/robot.md``): the truth is the
    filter's discrete model with the noise it assumes (no quantisation), driven by a stabilising
    LQR on the true state (α, α̇, v; both wheels the same torque); the filter starts at 0 and the
    truth at a draw from its initial covariance.

    Table 2 parameters, the default motor, the IMU at (0.02, 0, 0.15) m; the tuning r_accel = 1e-3,
    q_bias = 1e-8, q_alpha = 0.5, q_v = 0.02 and no friction in the model (its tanh at rest is no
    near-linear case), with ``q_theta`` (the yaw rate's random walk) and ``s0_theta_dot`` (its
    initial error) as given: the defaults are the near-linear case of the tests.

    >>> r = ekf_consistency(steps=3, runs=4)
    >>> r.nees.shape, r.ratios.shape, r.truth.shape
    ((3, 4), (3, 9, 4), (3, 9, 4))
    """
    from scipy.linalg import solve_continuous_are

    from .models import FullModel

    rng = np.random.default_rng(seed)
    p = Params.paper()
    P, motor = p.as_array(wheels=True), DCMotor()
    M = motor.as_array()
    sens = Sensors(imu=IMU(position=(0.02, 0.0, 0.15)))
    S = sens.as_array()
    ekf = ExtendedKalmanFilter(p, sens, motor, EKFTuning(r_accel=1e-3, q_bias=1e-8, q_alpha=0.5, q_v=0.02,
                                                          q_theta=q_theta, s0_theta_dot=s0_theta_dot,
                                                          friction_viscous=0.0, friction_coulomb=0.0))
    E = ekf.vectors["E"]
    T = E[KE.E_T]
    A, B = FullModel(p).linearize()
    idx = [3, 4, 5]                                  # (α, α̇, v)
    Al, Bl = A[np.ix_(idx, idx)], B[idx][:, :1] * 2  # both wheels the same torque
    Kl = (Bl.T @ solve_continuous_are(Al, Bl, np.diag([10.0, 1.0, 1.0]), np.array([[10.0]])) / 10.0)[0]
    q = np.array([0.0, E[KE.E_Q_AL], E[KE.E_Q_V], E[KE.E_Q_TH], E[KE.E_Q_PHI], E[KE.E_Q_PHI],
                  E[KE.E_Q_B], E[KE.E_Q_B], E[KE.E_Q_B]]) * T
    r = np.array([E[KE.E_R_G]] * 3 + [E[KE.E_R_A]] * 3 + [E[KE.E_R_E]] * 2)
    s0 = E[KE.E_S0_AL:KE.E_S0_B + 1][[0, 1, 2, 3, 4, 4, 5, 5, 5]]
    xi = s0[:, None] * rng.normal(size=(9, runs))    # truth; the filter starts at 0
    ekf.reset(np.zeros((runs, 7)), np.zeros((runs, 2)))
    Z = ekf.Z
    nees, ratios, truth = [], [], []
    for _ in range(steps):
        tau = -(Kl @ xi[[0, 1, 2]])
        w = np.stack(KE.wheel_rates(xi[1], xi[2], xi[3], P), -1)
        duty = motor.duty_for(np.stack([tau, tau], -1), w).T    # (2, runs)
        f = np.array(KE.model_outputs(xi[0], xi[1], xi[2], xi[3], duty[0], duty[1], 14.8, P, M, S, E))
        xi = xi + T * np.array([xi[1], *f[:5], 0 * xi[6], 0 * xi[7], 0 * xi[8]]) + np.sqrt(q)[:, None] * rng.normal(
            size=(9, runs))
        h = np.array(KE.model_outputs(xi[0], xi[1], xi[2], xi[3], duty[0], duty[1], 14.8, P, M, S, E))
        y = np.concatenate([h[5:8] + xi[6:9], h[8:11], [xi[4] - xi[0], xi[5] - xi[0]]])
        y = y + np.sqrt(r)[:, None] * rng.normal(size=(8, runs))
        e_r, e_l = y[6] / (2 * math.pi / 360.0), y[7] / (2 * math.pi / 360.0)   # as "counts"
        Z = Z.copy()
        Z[KE.Z_DR], Z[KE.Z_DL] = duty[0], duty[1]
        res = KE.ekf_step(Z, *y[:6], e_r, e_l, 14.8, P, M, S, E)
        Z = np.stack(np.broadcast_arrays(*res[0]))
        e = xi - Z[:9]
        Pm = Z[KE.Z_P:KE.Z_P + 81].reshape(9, 9, runs).transpose(2, 0, 1)
        nees.append(np.einsum("mi,mij,mj->m", e.T, np.linalg.inv(Pm), e.T))
        ratios.append(e**2 / np.array([Pm[:, k, k] for k in range(9)]))
        truth.append(xi)
    return EKFConsistency(np.array(nees), np.array(ratios), np.array(truth))
