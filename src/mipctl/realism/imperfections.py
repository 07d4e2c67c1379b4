"""The imperfections builders fight, as one part of a robot :class:`~mipctl.Realism`:
:class:`Imperfections` (each effect and its on-board compensation a field; the kernels are
:mod:`mipctl._kernels.imperfect`), and :data:`BUILDER`, every effect on as ``docs/robot.md``
sources them."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from .._kernels import imperfect as KI
from ..errors import RealismError
from ..fields import check_fields

__all__ = ["Imperfections", "BUILDER", "NONE", "EFFECTS", "COMPENSATIONS", "POWER_UP_GYRO_BIAS_STD",
           "IMPERFECT_Q_BIAS"]

DEG = np.pi / 180.0
#: std of an MPU-6050's power-up zero-rate bias per axis drawn per run [rad/s]: 2 °/s (the
#: datasheet bounds the initial zero-rate output at ±20 °/s; ten of these σ; docs/robot.md)
POWER_UP_GYRO_BIAS_STD = 2.0 * DEG
#: the EKF's process noise on the gyro biases with the imperfections on [(rad/s)²/s]: the bias
#: left after the start-up calibration drifts, and the filter must follow it and unlearn what
#: it took for bias before the balance-point trim settled (tuned on 16 runs of the random set:
#: 1e-6 against the IMU's walk², 4.4e-12, and 1e-7; docs/robot.md)
IMPERFECT_Q_BIAS = 1e-6


@dataclass(frozen=True)
class Imperfections:
    """Imperfections of the robot as built (plant) and the firmware's answers (compensations).

    Parameters
    ----------
    gyro_drift : std of the run's gyro drift rate (temperature-like, the same on the three axes)
        [rad/s per s]
    startup_calibration : the firmware's start-up gyro calibration window [s] (the robot held
        still before the run; its mean is subtracted from every reading); 0: none
    mount : IMU mount-angle error about the pitch axis [rad]
    com : the centre of mass ahead of the body axis, as an angle [rad] (the chassis balances at −com)
    startup_trim : the firmware starts the balance-point trim from the start-up window (the
        accelerometer's mean tilt while the robot is held still, less the pitch it is held at:
        the mount and balance-point offset); needs ``startup_calibration``
    trim : the firmware's balance-point trim rate [1/s] (0: none); it integrates while the body
        is quasi-static: speed below ``trim_speed`` [m/s] (default 2: any the posture law
        drives), pitch and yaw rates below ``trim_rate`` [rad/s], for ``trim_time`` [s] in a
        row; ``trim_max`` [rad]: the trim's limit
    deadband : the bridges' duty deadband; ``gains`` (right, left): their gains
    deadband_comp, motor_gains : the deadband and the gains the firmware compensates (what the
        builder measured: :func:`mipctl.actuators.motor_calibration`)
    battery : the pack's open-circuit voltage [V] (None: the motor's ``battery_voltage``);
        ``resistance`` its internal resistance [Ω]
    adc_rate : the battery ADC's rate [Hz] (None: read at every IMU sample); ``adc_lsb`` its
        resolution [V] (0: exact)
    battery_comp : the duty computed with the measured battery voltage (rc_balance's
        V_nominal / V_battery); False: with the nominal voltage
    backlash : the gearbox's play at the wheel, its full width [rad] (0: none; a motor model without
        inductance: :mod:`mipctl._kernels.imperfect`); the firmware has no compensation of it

    Every default is "none"; :data:`BUILDER` has every effect and compensation on.
    """

    gyro_drift: float = 0.0
    startup_calibration: float = 0.0
    mount: float = 0.0
    com: float = 0.0
    startup_trim: bool = False
    trim: float = 0.0
    trim_speed: float = 2.0
    trim_rate: float = 0.3
    trim_max: float = 0.1
    trim_time: float = 0.1
    deadband: float = 0.0
    gains: tuple[float, float] = (1.0, 1.0)
    deadband_comp: float = 0.0
    motor_gains: tuple[float, float] = (1.0, 1.0)
    battery: float | None = None
    resistance: float = 0.0
    adc_rate: float | None = None
    adc_lsb: float = 0.0
    battery_comp: bool = True
    backlash: float = 0.0

    def __post_init__(self) -> None:
        for name in ("battery_comp", "startup_trim"):
            if not isinstance(getattr(self, name), bool):
                raise RealismError(f"imperfections.{name} = {getattr(self, name)!r}: must be True or False")
        if self.startup_trim and self.startup_calibration == 0.0:
            raise RealismError("imperfections.startup_trim = True: needs the start-up window (startup_calibration > 0)")
        check_fields(self, "imperfections", RealismError, skip=("battery_comp", "startup_trim"),
                     zero_ok=("gyro_drift", "startup_calibration", "trim", "deadband", "deadband_comp", "resistance",
                              "adc_lsb", "backlash"),
                     free=("mount", "com"), vectors={"gains": 2, "motor_gains": 2},
                     ranges={"deadband": (0.0, 0.5), "deadband_comp": (0.0, 0.5), "mount": (-0.2, 0.2),
                             "com": (-0.2, 0.2), "trim_max": (0.0, 0.5), "backlash": (0.0, 0.2)})
        for name in ("gains", "motor_gains"):
            if not all(0.5 <= g <= 1.5 for g in getattr(self, name)):
                raise RealismError(f"imperfections.{name} = {getattr(self, name)!r}: each must be within [0.5, 1.5]")

    def replace(self, **changes: Any) -> "Imperfections":
        try:
            return replace(self, **changes)
        except TypeError as exc:
            raise RealismError(f"imperfections: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def check_periods(self, imu_period: float) -> tuple[int, int]:
        """(start-up window, ADC period) in IMU samples; a window or ADC period that is not a whole
        number of IMU samples is an error naming the field."""
        out = []
        for name, seconds in (("startup_calibration", self.startup_calibration),
                              ("adc_rate", None if self.adc_rate is None else 1.0 / self.adc_rate)):
            if seconds is None or seconds == 0.0:
                out.append(0 if name == "startup_calibration" else 1)
                continue
            k = seconds / imu_period
            if abs(k - round(k)) > 1e-9 * max(k, 1.0) or round(k) < 1:
                raise RealismError(f"imperfections.{name} = {getattr(self, name)!r}: its period must be a whole "
                                   f"number (>= 1) of IMU samples of {imu_period!r} s")
            out.append(int(round(k)))
        return out[0], out[1]

    def plant_vector(self, imu_period: float) -> np.ndarray:
        """The plant's vector ``IP`` (:mod:`mipctl._kernels.imperfect`)."""
        n_cal, n_adc = self.check_periods(imu_period)
        IP = np.zeros(KI.NIP)
        IP[KI.IP_DRIFT], IP[KI.IP_CAL_N], IP[KI.IP_MOUNT], IP[KI.IP_COM] = self.gyro_drift, n_cal, self.mount, self.com
        IP[KI.IP_DB], IP[KI.IP_GR], IP[KI.IP_GL] = self.deadband, self.gains[0], self.gains[1]
        IP[KI.IP_RINT], IP[KI.IP_ADC_N], IP[KI.IP_ADC_LSB] = self.resistance, n_adc, self.adc_lsb
        IP[KI.IP_BL] = self.backlash
        return IP

    def firmware_vector(self, nominal_voltage: float) -> np.ndarray:
        """The firmware's vector ``W`` (:mod:`mipctl._kernels.imperfect`); ``nominal_voltage`` [V]
        the battery voltage it assumes without the battery compensation."""
        W = np.zeros(KI.NW)
        W[KI.W_DB], W[KI.W_GR], W[KI.W_GL] = self.deadband_comp, self.motor_gains[0], self.motor_gains[1]
        W[KI.W_VBAT], W[KI.W_VNOM] = 1.0 if self.battery_comp else 0.0, nominal_voltage
        W[KI.W_TRIM], W[KI.W_TRIM_V], W[KI.W_TRIM_W], W[KI.W_TRIM_MAX] = (self.trim, self.trim_speed, self.trim_rate,
                                                                          self.trim_max)
        W[KI.W_TRIM_T], W[KI.W_TRIM0] = self.trim_time, 1.0 if self.startup_trim else 0.0
        return W

    def open_circuit(self, motor_voltage: float) -> float:
        """The battery's open-circuit voltage [V]."""
        return float(motor_voltage if self.battery is None else self.battery)


#: no imperfection
NONE = Imperfections()
#: every effect on, with its compensation (docs/robot.md, "Imperfections"): a drifting gyro
#: calibrated at start-up over rc_balance's 0.4 s, an IMU 1.5° off on a chassis whose centre of
#: mass is 1° behind its axis with a balance-point trim learned over the same window and then
#: followed slowly (0.02 /s: a time constant of 50 s), 5 % deadband, motors 5 % stronger and
#: weaker than nominal (compensated as measured to within 0.5 %), a 4S pack at 16.0 V with 0.15 Ω
#: read at 5 Hz to 5 mV, a gearbox with 2° of play at the wheel
BUILDER = Imperfections(gyro_drift=0.005 * DEG, startup_calibration=0.4, mount=1.5 * DEG, com=-1.0 * DEG,
                        startup_trim=True, trim=0.02,
                        deadband=0.05, gains=(1.05, 0.95), deadband_comp=0.05, motor_gains=(1.045, 0.955),
                        battery=16.0, resistance=0.15, adc_rate=5.0, adc_lsb=0.005, battery_comp=True,
                        backlash=2.0 * DEG)
#: the effects (plant fields at their none value turn each off) and the compensations
#: (an effect off takes its compensation with it: a compensation of what is not there is another error)
EFFECTS = {"gyro drift": {"gyro_drift": 0.0},
           "mount and balance point": {"mount": 0.0, "com": 0.0, "trim": 0.0, "startup_trim": False},
           "deadband": {"deadband": 0.0, "deadband_comp": 0.0},
           "gain mismatch": {"gains": (1.0, 1.0), "motor_gains": (1.0, 1.0)},
           "battery sag": {"resistance": 0.0, "battery": None}, "backlash": {"backlash": 0.0}}
COMPENSATIONS = {"start-up calibration": {"startup_calibration": 0.0, "startup_trim": False},
                 "start-up trim": {"startup_trim": False}, "balance-point trim": {"trim": 0.0},
                 "deadband compensation": {"deadband_comp": 0.0}, "motor scalers": {"motor_gains": (1.0, 1.0)},
                 "battery compensation": {"battery_comp": False}}
