"""The bounds of a minimum-time plan, the goal state, and the planner's error type."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from ..models import STATE_NAMES
from ..errors import PlanError, PlanFailed

__all__ = ["PlanError", "PlanFailed", "Bounds", "check_x0", "goal_state"]


@dataclass(frozen=True)
class Bounds:
    """Bounds of the manoeuvre, imposed at every node of the plan.

    torque_limit : |τ_r|, |τ_l| ≤ torque_limit [N m] (each wheel)
    alpha_limit : |α| ≤ alpha_limit [rad], < π/2
    v_max : |v| ≤ v_max [m/s]
    omega_max : |θ̇| ≤ omega_max [rad/s]
    alpha_dot_max : |α̇| ≤ alpha_dot_max [rad/s] (default ∞: not a bound of the task; a
        tracker may ask for it to get a plan without fast tilt flips)
    motor_stall, motor_slope : the DC motors' voltage limit, per wheel
        ``|τ + motor_slope · ω| ≤ motor_stall`` with ω the wheel's speed relative to the chassis
        (:func:`mipctl._kernels.motors.wheel_speeds`): the torque a full duty cycle makes falls
        with speed by the back-EMF (default ∞ and 0: no motor).  :meth:`with_motor` sets them,
        and the current limit, from a :class:`mipctl.actuators.DCMotor`.

    Defaults: the comparison's success bounds (1.5 N m, 0.35 rad) and the posture
    controller's cruise limits (1.5 m/s, 3 rad/s).

    >>> Bounds(alpha_limit=2.0)
    Traceback (most recent call last):
    ...
    mipctl.errors.PlanError: alpha_limit = 2.0: must be in (0, pi/2)
    """

    torque_limit: float = 1.5
    alpha_limit: float = 0.35
    v_max: float = 1.5
    omega_max: float = 3.0
    alpha_dot_max: float = math.inf
    motor_stall: float = math.inf
    motor_slope: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            val = getattr(self, f.name)
            try:
                fval = float(val)
            except (TypeError, ValueError):
                raise PlanError(f"{f.name} = {val!r}: must be a number") from None
            if f.name in ("alpha_dot_max", "motor_stall") and fval == math.inf:
                pass
            elif f.name == "motor_slope":
                if not (math.isfinite(fval) and fval >= 0):
                    raise PlanError(f"{f.name} = {val!r}: must be a finite number >= 0")
            elif not (math.isfinite(fval) and fval > 0):
                raise PlanError(f"{f.name} = {val!r}: must be a finite number > 0")
            object.__setattr__(self, f.name, fval)
        if not self.alpha_limit < math.pi / 2:
            raise PlanError(f"alpha_limit = {self.alpha_limit!r}: must be in (0, pi/2)")

    def scaled(self, torque: float = 1.0, alpha: float = 1.0) -> "Bounds":
        """These bounds with the torque limits (and the motors' line) and the tilt limit
        multiplied by the given factors."""
        return Bounds(self.torque_limit * torque, self.alpha_limit * alpha, self.v_max, self.omega_max,
                      self.alpha_dot_max, self.motor_stall * torque, self.motor_slope)

    def with_motor(self, motor) -> "Bounds":
        """These bounds with the voltage and current limits of ``motor`` (a
        :class:`mipctl.actuators.DCMotor` at its battery voltage), read off the motor kernel
        :func:`mipctl._kernels.motors.motor_torques` at full duty: the torque line
        ``τ(ω) = stall − slope · ω`` and the current limit as a torque limit.

        >>> from mipctl.actuators import DCMotor
        >>> b = Bounds().with_motor(DCMotor())
        >>> b.motor_stall > b.torque_limit, b.motor_slope > 0
        (True, True)
        """
        from .._kernels.motors import M_IMAX, motor_torques, torques_from_currents

        M = np.array(motor.as_array(), dtype=float)
        V = float(motor.battery_voltage)
        at_limit = float(torques_from_currents(M[M_IMAX], M[M_IMAX], M)[0])   # the current limit as torque
        M[M_IMAX] = math.inf                         # the voltage line alone
        stall = float(motor_torques(1.0, 1.0, 0.0, 0.0, V, M)[0])
        slope = stall - float(motor_torques(1.0, 1.0, 1.0, 1.0, V, M)[0])
        return Bounds(min(self.torque_limit, at_limit), self.alpha_limit, self.v_max, self.omega_max,
                      self.alpha_dot_max, stall, slope)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    def state_box(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds on the 7 state components (±inf where unbounded)."""
        hi = np.full(7, np.inf)
        hi[3], hi[4], hi[5], hi[6] = self.alpha_limit, self.alpha_dot_max, self.v_max, self.omega_max
        return -hi, hi


def check_x0(x0, bounds: Bounds, name: str = "x0") -> np.ndarray:
    """7 finite numbers inside the bounds (a start outside them makes the plan infeasible)."""
    try:
        s = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise PlanError(f"{name}: must be 7 numbers (x, y, theta, alpha, alpha_dot, v, theta_dot)") from None
    if s.shape != (7,):
        raise PlanError(f"{name}: must have 7 entries (x, y, theta, alpha, alpha_dot, v, theta_dot), got {s.size}")
    if not np.all(np.isfinite(s)):
        raise PlanError(f"{name}: {STATE_NAMES[int(np.flatnonzero(~np.isfinite(s))[0])]} must be finite")
    lo, hi = bounds.state_box()
    for i in (3, 4, 5, 6):
        if abs(s[i]) > hi[i]:
            limit = {3: "alpha_limit", 4: "alpha_dot_max", 5: "v_max", 6: "omega_max"}[i]
            raise PlanError(f"{name}: |{STATE_NAMES[i]}| = {abs(s[i]):g} exceeds {limit} = {hi[i]:g} "
                            "(the plan would start infeasible)")
    return s


def goal_state(goal, theta0: float, wrap: bool = True) -> np.ndarray:
    """The final state of the plan: the goal pose at rest, upright.

    With ``wrap`` (default) the final heading is the representative of θ_d modulo 2π nearest
    to the start heading ``theta0`` (a tie, |Δθ| = π, turns the positive way, as the posture
    controller does); otherwise θ_d exactly as given (e.g. θ_d = θ0 + 2π for a full turn).

    >>> goal_state((1.0, 2.0, 3.0), theta0=-3.0)[:3].round(4).tolist()
    [1.0, 2.0, -3.2832]
    """
    try:
        g = np.asarray(goal, dtype=float)
    except (TypeError, ValueError):
        raise PlanError("goal: must be three numbers x_d, y_d, theta_d") from None
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise PlanError(f"goal {goal!r}: must be three finite numbers x_d, y_d, theta_d")
    th = float(g[2])
    if wrap:
        d = math.remainder(th - theta0, 2.0 * math.pi)   # in [−π, π]
        if d == -math.pi:
            d = math.pi
        th = theta0 + d
    return np.array([g[0], g[1], th, 0.0, 0.0, 0.0, 0.0])
