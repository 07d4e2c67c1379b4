"""The robot on the bench: the experiments of system identification (:mod:`mipctl.identify`).

``pendulum``: the axle held fixed (v = 0, θ̇ = 0) and the body swinging freely about it.  The
model's pitch row (:func:`mipctl._kernels.dynamics.accelerations`),
``b5 cos α v̇ + b2 α̈ = b1 sin α cos α θ̇² + b5 g sin α − τ``, becomes with v̇ = θ̇ = 0::

    (b2 + J_rot + m h²) α̈ = (b5 + m h) g sin α − (τ_fr + τ_fl)

with b2 = I_y + M_b c_z², b5 = M_b c_z; α near π (hanging; α = π + φ gives the pendulum
``J φ̈ = −M_b g c_z sin φ − ...``); ``J_rot`` = 2 (N − 1)² J the rotors (they turn at
−(N − 1) α̇ when the wheels are held); ``m`` a known mass added at height ``h`` on the body's
axis; τ_f the wheel friction (:func:`mipctl._kernels.realism.friction_torques`) at the wheel's
speed relative to the chassis, −α̇, whose reaction damps the body.  The motor driver is off.

``wheels-free``: the body held (α̇ = 0) and the wheels in the air; each wheel turns at ω
relative to the chassis under its motor (:func:`mipctl._kernels.motors.motor_torques`, driver
``armed`` 1, or coasting, 0) at the duty its bridge applies (:func:`mipctl._kernels.imperfect.effective_duty`:
gain g, deadband d_b) and its friction::

    I_w ω̇ = armed · τ_m(g sign(d) max(|d| − d_b, 0), ω, V_bat) + τ_f(ω),      I_w = I_wa + N² J + added inertia

``spin``: the robot balancing in place and turning; the model's yaw row
(:func:`mipctl._kernels.dynamics.accelerations`) at α = α̇ = v = 0 (balancing in place: the
terms in sin α are below 1e-3 of the others)::

    b4 θ̈ = b (τ_r − τ_l) / R,      τ_i = τ_m,i(d_i, ω_i, V_bat) + τ_f,i(ω_i),   ω_r,l = u ± b θ̇ / R

with ``u`` the wheels' common speed relative to the chassis (v/R − α̇; the fit takes it as 0).
"""

import numpy as np

from .dynamics import accelerations
from .imperfect import effective_duty
from .motors import motor_torques, wheel_speeds
from .realism import friction_of_speeds, friction_torques


def pendulum_accel(al, ald, P, j_extra, m_add, h_add, cv_r, tc_r, cv_l, tc_l, eps):
    """α̈ [rad/s²] of the body swinging about the held axle (module docstring): ``P`` the
    parameter vector (:meth:`mipctl.Params.as_array`), ``j_extra`` the rotors' 2 (N − 1)² J
    [kg m²], ``m_add`` [kg] at ``h_add`` [m], the friction of each wheel (viscous [N m s/rad],
    Coulomb [N m]) and its smoothing ``eps`` [rad/s]."""
    fr, fr2 = friction_torques(ald, 0.0, 0.0, P, cv_r, tc_r, eps)
    fl2, fl = friction_torques(ald, 0.0, 0.0, P, cv_l, tc_l, eps)
    inertia = P[1] + j_extra + m_add * h_add * h_add
    moment = P[4] + m_add * h_add
    return (moment * P[7] * np.sin(al) - fr - fl) / inertia


def free_wheel_accel(w, duty, vbat, armed, M, P, inertia, cv, tc, eps, gain, db):
    """ω̇ [rad/s²] of a wheel in the air (module docstring) at ω = ``w`` [rad/s] relative to the
    chassis: motor ``M`` (:meth:`mipctl.DCMotor.as_array`) at duty ``duty`` through a bridge of
    gain ``gain`` and duty deadband ``db`` and battery ``vbat`` [V] when ``armed`` is 1, friction
    (viscous ``cv``, Coulomb ``tc``, smoothing ``eps``); ``inertia`` [kg m²] the wheel's about its
    axle with the rotor's N² J; ``P`` for R."""
    d = effective_duty(duty, gain, db)
    tm, tm2 = motor_torques(d, d, w, w, vbat, M)
    tf, tf2 = friction_torques(0.0, P[5] * w, 0.0, P, cv, tc, eps)
    return (armed * tm + tf) / inertia


def spin_accel(thd, u, duty_r, duty_l, vbat, Mr, Ml, P, cv_r, tc_r, cv_l, tc_l, eps):
    """θ̈ [rad/s²] of the robot turning in place (module docstring) at yaw rate ``thd`` [rad/s],
    the wheels' common speed ``u`` [rad/s] relative to the chassis, under the duty cycles at
    battery ``vbat`` [V] of the motors ``Mr``, ``Ml`` (:meth:`mipctl.DCMotor.as_array`), with
    each wheel's friction; ``P`` the parameter vector (b4 from the yaw inertia)."""
    w_r, w_l = wheel_speeds(0.0 - u, 0.0, thd, P)
    tr, tr2 = motor_torques(duty_r, duty_r, w_r, w_r, vbat, Mr)
    tl2, tl = motor_torques(duty_l, duty_l, w_l, w_l, vbat, Ml)
    fr, fr2 = friction_of_speeds(w_r, w_r, cv_r, tc_r, eps)
    fl2, fl = friction_of_speeds(w_l, w_l, cv_l, tc_l, eps)
    thdd, vd, aldd = accelerations(0.0, 0.0, 0.0, thd, tr + fr, tl + fl, P, 1.0)
    return thdd
