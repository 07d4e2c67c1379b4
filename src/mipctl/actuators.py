"""Actuators of the robot as built: a DC gear motor per wheel, driven by an H-bridge.

The plant input becomes the duty cycle d ∈ [−1, 1] of each bridge instead of the wheel
torque; the formulas are the kernels of :mod:`mipctl._kernels.motors`.

Defaults (sources in ``docs/robot.md``): a Pololu 37D-class 30:1 metal gearmotor (12 V
rating: 330 rpm and 0.2 A free-running, 1.37 N m and 5.5 A at stall), the constants derived
from those four numbers, run from a 4S lithium-polymer battery (14.8 V nominal) through a
bridge limited to 6.01 A: 1.5 N m at the wheel at stall, the paper's torque limit.

Rotor inertia: the rotor turns N times faster than the wheel relative to the chassis; its
kinetic energy ½ J (N φ̇ − (N − 1) α̇)² is, to leading order in N, that of an extra N² J
about the wheel axle.  :meth:`DCMotor.reflected_params` returns the :class:`~mipctl.Params`
with ``I_wa + N² J`` — the plant the motors drive, and what a builder identifies as the
wheel's inertia (``docs/robot.md`` quantifies the neglected pitch coupling).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ._kernels import motors as KM
from .params import Params
from .errors import ActuatorError
from .fields import check_fields

__all__ = ["DCMotor", "Motors", "ActuatorError", "RPM", "TAU_MAX", "motor_calibration"]

RPM = 2.0 * math.pi / 60.0

# Pololu 37D 30:1 12 V (items 4742/4752), datasheet performance summary: speed and current
# free-running, torque and current at stall, at the rated voltage
_V_RATED, _W_FREE, _I_FREE, _TAU_STALL, _I_STALL = 12.0, 330.0 * RPM, 0.2, 14.0 * 0.0980665, 5.5
_N = 30.0
_R_A = _V_RATED / _I_STALL                              # 2.18 Ω
_KE = (_V_RATED - _I_FREE * _R_A) / (_N * _W_FREE)      # back-EMF constant, motor side
_ETA = _TAU_STALL / (_N * _KE * _I_STALL)               # k_t = k_e in SI units
#: the paper's torque limit [N m]: the bridge's current limit is set to give it at stall
TAU_MAX = 1.5
_I_MAX = TAU_MAX / (_ETA * _N * _KE)                    # 6.01 A


@dataclass(frozen=True)
class DCMotor:
    """One DC gear motor and its H-bridge (both wheels use the same).

    Attributes
    ----------
    resistance : armature resistance R_a [Ω]
    torque_constant : k_t [N m/A], motor side
    emf_constant : k_e [V s/rad], motor side
    gear_ratio : N, motor turns per wheel turn
    efficiency : gearbox efficiency η in (0, 1]
    current_limit : the bridge's current limit i_max [A]
    inductance : armature inductance L [H]; 0 = the current settles within a step
    rotor_inertia : J of the rotor [kg m²] (enters as N² J on the wheel axle)
    battery_voltage : V_bat [V]

    Examples
    --------
    >>> m = DCMotor()
    >>> round(m.stall_torque(), 3), round(m.free_speed(), 2)
    (1.5, 44.23)
    >>> DCMotor(resistance=-1.0)
    Traceback (most recent call last):
    ...
    mipctl.errors.ActuatorError: motor.resistance = -1.0: must be finite and > 0
    """

    resistance: float = _R_A
    torque_constant: float = _KE
    emf_constant: float = _KE
    gear_ratio: float = _N
    efficiency: float = _ETA
    current_limit: float = _I_MAX
    inductance: float = 0.0
    rotor_inertia: float = 1.5e-6
    battery_voltage: float = 14.8

    def __post_init__(self) -> None:
        check_fields(self, "motor", ActuatorError, zero_ok=("inductance", "rotor_inertia"))
        if self.efficiency > 1.0:
            raise ActuatorError(f"motor.efficiency = {self.efficiency!r}: must be at most 1")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def as_array(self) -> np.ndarray:
        """The motor vector ``M`` read by :mod:`mipctl._kernels.motors` (layout there)."""
        M = np.zeros(KM.NM)
        M[KM.M_RA], M[KM.M_KT], M[KM.M_KE] = self.resistance, self.torque_constant, self.emf_constant
        M[KM.M_N], M[KM.M_ETA], M[KM.M_IMAX] = self.gear_ratio, self.efficiency, self.current_limit
        M[KM.M_L] = self.inductance
        return M

    @property
    def torque_per_amp(self) -> float:
        """η N k_t: wheel torque per ampere [N m/A]."""
        return self.efficiency * self.gear_ratio * self.torque_constant

    def stall_torque(self, voltage: float | None = None) -> float:
        """Wheel torque at standstill with full duty [N m]: min(V/R_a, i_max) · η N k_t."""
        v = self.battery_voltage if voltage is None else float(voltage)
        return self.torque_per_amp * min(v / self.resistance, self.current_limit)

    def free_speed(self, voltage: float | None = None) -> float:
        """Wheel speed relative to the chassis at zero torque and full duty [rad/s]."""
        v = self.battery_voltage if voltage is None else float(voltage)
        return float(KM.no_load_speed(1.0, v, self.as_array()))

    def torques(self, duty, wheel_speeds, voltage: float | None = None) -> np.ndarray:
        """Wheel torques (..., 2) for duty cycles (..., 2) at relative wheel speeds (..., 2)
        [rad/s] (no inductance).

        >>> m = DCMotor()
        >>> m.torques([1.0, -1.0], [0.0, 0.0]).round(3).tolist()
        [1.5, -1.5]
        """
        d = np.asarray(duty, dtype=float)
        w = np.asarray(wheel_speeds, dtype=float)
        v = self.battery_voltage if voltage is None else voltage
        out = KM.motor_torques(d[..., 0], d[..., 1], w[..., 0], w[..., 1], v, self.as_array())
        return np.stack(np.broadcast_arrays(*out), axis=-1)

    def duty_for(self, torque, wheel_speeds, voltage: float | None = None) -> np.ndarray:
        """Duty cycles (..., 2) that make the torques (..., 2) at the relative wheel speeds
        (..., 2), within the current limit and [−1, 1] (back-EMF compensation)."""
        t = np.asarray(torque, dtype=float)
        w = np.asarray(wheel_speeds, dtype=float)
        v = self.battery_voltage if voltage is None else voltage
        out = KM.duty_for_torques(t[..., 0], t[..., 1], w[..., 0], w[..., 1], v, self.as_array())
        return np.stack(np.broadcast_arrays(*out), axis=-1)

    def reflected_params(self, params: Params) -> Params:
        """``params`` with the rotor inertia reflected to the wheel axle: I_wa + N² J."""
        return params.replace(I_wa=params.I_wa + self.gear_ratio ** 2 * self.rotor_inertia)

    def check_step(self, dt: float) -> None:
        """With inductance, the electrical time constant L/R_a must not be shorter than the
        RK4 step (the current states would make the loop stiff)."""
        if self.inductance > 0.0 and self.inductance / self.resistance < dt:
            raise ActuatorError(f"motor.inductance = {self.inductance!r}: L/R_a = "
                                f"{self.inductance / self.resistance:.3g} s is shorter than the step dt = {dt!r} "
                                "(use a smaller dt or inductance = 0)")


@dataclass(frozen=True)
class Motors:
    """The realism part of the robot's drive (:class:`mipctl.Realism`, ``motors=``): both wheels
    driven by ``motor`` through H-bridges, so that the plant input is the duty cycle and the
    torque comes from the motor model at the true wheel speeds and battery voltage.  The
    plant's wheel axle inertia includes the reflected rotor inertia
    (:meth:`DCMotor.reflected_params`), as the inertia a builder identifies does.

    Parameters
    ----------
    motor : DCMotor
        The motor of each wheel (default :class:`DCMotor`).

    Examples
    --------
    >>> Motors().motor.battery_voltage
    14.8
    >>> Motors(motor=3)
    Traceback (most recent call last):
    ...
    mipctl.errors.ActuatorError: motors.motor = 3: must be a mipctl.actuators.DCMotor
    """

    motor: DCMotor = field(default_factory=DCMotor)

    def __post_init__(self) -> None:
        if isinstance(self.motor, dict):
            object.__setattr__(self, "motor", DCMotor(**self.motor))
        if not isinstance(self.motor, DCMotor):
            raise ActuatorError(f"motors.motor = {self.motor!r}: must be a mipctl.actuators.DCMotor")

    def to_dict(self) -> dict[str, Any]:
        return self.motor.to_dict()


def motor_calibration(duty, speeds, motor: "DCMotor | None" = None, voltage: float | None = None):
    """A builder's calibration of the bridges' gains and deadband: the robot on a stand, its
    wheels free, driven at two duty cycles ``duty`` = (d1, d2) on both sides; ``speeds`` (2, 2)
    the steady wheel speeds the encoders measured [rad/s] (rows: the duties; columns: right,
    left).  Free-running the current is (nearly) zero, so k_e N ω = g (d − d_b) V: the slope of
    ω(d) gives each side's gain g and its intercept the deadband d_b (friction at the wheel is
    included in it, as a deadband compensation wants).

    Returns
    -------
    (gains (2,), deadbands (2,)): right, left — :class:`~mipctl.realism.Imperfections`'
    ``motor_gains`` and (their mean) ``deadband_comp``.

    >>> m = DCMotor(); k = m.emf_constant * m.gear_ratio / m.battery_voltage
    >>> g, db = motor_calibration((0.3, 0.6), [[1.1 * 0.25 / k, 0.9 * 0.25 / k], [1.1 * 0.55 / k, 0.9 * 0.55 / k]])
    >>> g.round(6).tolist(), db.round(6).tolist()
    ([1.1, 0.9], [0.05, 0.05])
    """
    m = motor or DCMotor()
    v = m.battery_voltage if voltage is None else float(voltage)
    d = np.asarray(duty, dtype=float)
    w = np.asarray(speeds, dtype=float)
    if d.shape != (2,) or not np.all(np.isfinite(d)) or d[0] == d[1]:
        raise ActuatorError(f"duty = {duty!r}: must be two different finite duty cycles")
    if w.shape != (2, 2) or not np.all(np.isfinite(w)):
        raise ActuatorError(f"speeds: must be (2, 2) finite wheel speeds (duties x right, left), got {w.shape}")
    k = m.emf_constant * m.gear_ratio / v
    gains = (w[1] - w[0]) * k / (d[1] - d[0])
    if not np.all(gains > 0.0):
        raise ActuatorError(f"speeds = {w.tolist()!r}: must grow with the duty on both sides")
    return gains, d[0] - w[0] * k / gains
