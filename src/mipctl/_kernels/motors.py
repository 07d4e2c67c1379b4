"""DC gear motors driven by an H-bridge from a battery: duty cycle in, wheel torque out.

Per wheel (averaged PWM: the bridge applies ``d · V_bat`` on average, d ∈ [−1, 1])::

    ω   = (v ± bθ̇)/R − α̇                 wheel speed relative to the chassis (+ right, − left)
    e   = k_e N ω                          back-EMF of the motor, which turns N times faster
    i   = sat_imax((d V_bat − e) / R_a)    no inductance: the current settles within a step
    L di/dt = d V_bat − e − R_a i          with inductance (i is then a plant state)
    τ   = η N k_t sat_imax(i)              torque on the wheel (reaction on the chassis)

``sat_imax`` is the driver's current limit (a chopper holds |i| ≤ i_max).  The gearbox
efficiency η is a constant factor on the output torque in both directions of power flow (a
simplification: a real gearbox loses more when back-driven).  The rotor inertia does not
appear here: reflected to the wheel it adds N² J_rotor to the wheel's axle inertia
(:meth:`mipctl.actuators.DCMotor.reflected_params`, ``docs/robot.md``).

Motor vector ``M`` (built by :meth:`mipctl.actuators.DCMotor.as_array`); indices below.
"""

import numpy as np

M_RA = 0        # armature resistance R_a [Ω]
M_KT = 1        # torque constant k_t [N m/A] (motor side)
M_KE = 2        # back-EMF constant k_e [V s/rad] (motor side)
M_N = 3         # gear ratio N (motor turns per wheel turn)
M_ETA = 4       # gearbox efficiency η
M_IMAX = 5      # current limit i_max [A]
M_L = 6         # armature inductance L [H] (0: none)
NM = 7
#: battery voltages below this are treated as this (the duty would be unbounded)
VBAT_MIN = 0.1


def wheel_speeds(ald, v, thd, P):
    """Speeds of the right and left wheel relative to the chassis, (v ± bθ̇)/R − α̇ [rad/s]
    (R = P[5], b = P[6])."""
    return (v + P[6] * thd) / P[5] - ald, (v - P[6] * thd) / P[5] - ald


def clip_duty(d):
    """The duty cycle limited to [−1, 1]."""
    return np.minimum(np.maximum(d, -1.0), 1.0)


def motor_current(duty, w, vbat, M):
    """Steady armature current (no inductance), within the current limit [A]."""
    i = (clip_duty(duty) * vbat - M[M_KE] * M[M_N] * w) / M[M_RA]
    return np.minimum(np.maximum(i, -M[M_IMAX]), M[M_IMAX])


def no_load_speed(duty, vbat, M):
    """The speed [rad/s] at the wheel, relative to the chassis, at which a motor under the duty
    ``duty`` and the voltage ``vbat`` gives no torque: d V / (k_e N)."""
    return clip_duty(duty) * vbat / (M[M_KE] * M[M_N])


def motor_torques(duty_r, duty_l, w_r, w_l, vbat, M):
    """Wheel torques (τ_r, τ_l) [N m] of the two motors for duty cycles ``duty_*`` at the
    relative wheel speeds ``w_*`` [rad/s] (:func:`wheel_speeds`), no inductance."""
    k = M[M_ETA] * M[M_N] * M[M_KT]
    return k * motor_current(duty_r, w_r, vbat, M), k * motor_current(duty_l, w_l, vbat, M)


def _current_rate(duty, w, i, vbat, M):
    di = (clip_duty(duty) * vbat - M[M_KE] * M[M_N] * w - M[M_RA] * i) / M[M_L]
    # the driver's chopper holds the current at its limit
    out = ((i >= M[M_IMAX]) & (di > 0.0)) | ((i <= -M[M_IMAX]) & (di < 0.0))
    return np.where(out, 0.0, di)


def motor_current_rates(duty_r, duty_l, w_r, w_l, i_r, i_l, vbat, M):
    """(di_r/dt, di_l/dt) [A/s] with inductance (M[M_L] > 0): the derivative of the auxiliary
    plant states (i_r, i_l)."""
    return _current_rate(duty_r, w_r, i_r, vbat, M), _current_rate(duty_l, w_l, i_l, vbat, M)


def torques_from_currents(i_r, i_l, M):
    """Wheel torques (τ_r, τ_l) [N m] from the armature currents (inductance model)."""
    k = M[M_ETA] * M[M_N] * M[M_KT]
    return (k * np.minimum(np.maximum(i_r, -M[M_IMAX]), M[M_IMAX]),
            k * np.minimum(np.maximum(i_l, -M[M_IMAX]), M[M_IMAX]))


def _duty_for(tau, w, vbat, M):
    k = M[M_ETA] * M[M_N] * M[M_KT]
    i = np.minimum(np.maximum(tau / k, -M[M_IMAX]), M[M_IMAX])
    return clip_duty((M[M_RA] * i + M[M_KE] * M[M_N] * w) / np.maximum(vbat, VBAT_MIN))


def duty_for_torques(tau_r, tau_l, w_r, w_l, vbat, M):
    """Duty cycles that make the torques (τ_r, τ_l) at relative wheel speeds ``w_*`` (the
    inverse of :func:`motor_torques` with back-EMF compensation), limited to the current limit
    and to [−1, 1]: where the torque is feasible, ``motor_torques`` of the result gives it back."""
    return _duty_for(tau_r, w_r, vbat, M), _duty_for(tau_l, w_l, vbat, M)
