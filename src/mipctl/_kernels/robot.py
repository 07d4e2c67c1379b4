"""The robot as built, inside the closed loop: the plant driven by duty cycles through its DC
motors, and the samples of its sensors.

Plant (:func:`robot_derivative`): the complete or the paper's model (1)-(3) with the motor
torques of :mod:`.motors` at the true wheel speeds and battery voltage, wheel friction
(:func:`~.realism.friction_torques`; zero coefficients for none) and the auxiliary states the
sensors need — the absolute wheel angles (φ_r, φ_l) (:func:`~.sensors.wheel_angle_rates`) and,
with inductance (``inductive`` = 1, a configuration scalar), the armature currents (i_r, i_l).
The closed loop integrates all eleven with the same RK4 step.

Sensors (:func:`sensors_start`, :func:`imu_read`, :func:`encoders_read`): the sensor state
``SS`` of :data:`NSS` numbers — IMU biases (gyro x, y, z, accelerometer x, y, z), the latest
IMU readings, the latest encoder counts, the gyro means of the start-up calibration window,
the latest battery reading and the IMU samples to the next one, the run's gyro drift rate, the
accelerometer's means (x, z) of the start-up window —
advanced at each sensor's own sample.  The imperfections (``IP``, :mod:`.imperfect`): the
bridges' deadband and gains and the battery's sag in the plant, the mount and balance-point
angles in the IMU's pitch and the encoders', the gyro drift, the battery ADC.  The standard
normal draws come from the counter-based source (:func:`~.realism.state_noise`): draw number
0 of a run's sensor key gives the constant biases, IMU sample m draws its white noise from
number 2m + 1 and its bias walk from 2m + 2 (the loop passes those counters), so a run's
readings depend on its key and the sample index only; the drift rate is number 6 of draw 0,
the start-up window's noise means the pairs 8·0 + 4, 8·0 + 5 (gyro) and 8·0 + 6 (accelerometer x,
z) of the Box–Muller source (those ``state_noise`` leaves unused).
"""

import numpy as np

from .dynamics import accelerations
from .imperfect import (IP_ADC_LSB, IP_ADC_N, IP_DB, IP_DRIFT, IP_GL, IP_GR, IP_RINT, adc_read, adc_step,
                        bus_voltage, chassis_pitch, drift_step, effective_duty, imu_pitch, motor_side_speed, play_open,
                        play_rate, still_mean)
from .motors import motor_current_rates, motor_torques, torques_from_currents
from .realism import friction_of_speeds, normal_pair, state_noise
from .sensors import (S_T_IMU, encoder_counts, ground_torques, imu_bias_init, imu_bias_step, imu_noise_std,
                      imu_sample, imu_true, wheel_angle_rates, wheel_rates)

#: sensor state SS: biases 0..5, IMU readings 6..11 (gx, gy, gz, ax, ay, az), counts 12, 13, the gyro
#: means of the start-up window 14..16, the battery reading 17, IMU samples to the next 18, drift rate 19,
#: the accelerometer's means (x, z) of the start-up window 20, 21
SS_B, SS_IMU, SS_CNT, SS_CAL, SS_VB, SS_ADC, SS_DRIFT, SS_CAL_A, NSS = 0, 6, 12, 14, 17, 18, 19, 20, 22
#: Box–Muller pairs of draw 0 that ``state_noise`` leaves unused (its pairs are 8k .. 8k + 3)
PAIR_CAL_A = np.uint64(4)
PAIR_CAL_B = np.uint64(5)
PAIR_CAL_C = np.uint64(6)
PAIRS = np.uint64(8)
#: auxiliary plant states: φ_r, φ_l, i_r, i_l
NAUX = 4


def robot_derivative(x, y, th, al, ald, v, thd, phi_r, phi_l, i_r, i_l, duty_r, duty_l, vbat, P, M, IP, extra,
                     fv, fc, fs, inductive):
    """Derivative of the plant driven by the duty cycles: (ẋ, ẏ, θ̇, α̇, α̈, v̇, θ̈, φ̇_r, φ̇_l,
    di_r/dt, di_l/dt), the motor torques (τ_r, τ_l) on the wheels (friction not included) and the
    battery's terminal voltage [V].

    ``P`` the true parameters (the robot chain's 11: :meth:`mipctl.Params.as_array` with
    ``wheels=True``; the wheel radii R_r, R_l of :func:`~.sensors.wheel_factors` in the wheel
    speeds, the wheel angles and the ground forces τ_i/R_i, the mean radius in the model's
    inertia), ``M`` the motor vector, ``vbat`` the battery's open-circuit voltage, ``IP`` the
    imperfections (:mod:`.imperfect`: the bridges apply :func:`~.imperfect.effective_duty`, the
    motors see :func:`~.imperfect.bus_voltage`; with backlash :func:`geared_derivative` instead), ``extra``
    1 for the complete model, (``fv``, ``fc``, ``fs``) the wheel friction; ``inductive`` = 1:
    the torques come from the currents (i_r, i_l), which integrate
    :func:`~.motors.motor_current_rates`; 0: the current settles within a step
    (:func:`~.motors.motor_torques`) and (i_r, i_l) stay 0."""
    w_r, w_l = wheel_rates(ald, v, thd, P)
    dr = effective_duty(duty_r, IP[IP_GR], IP[IP_DB])
    dl = effective_duty(duty_l, IP[IP_GL], IP[IP_DB])
    vb = bus_voltage(vbat, dr, dl, w_r, w_l, i_r, i_l, inductive, IP[IP_RINT], M)
    if inductive > 0.5:
        tr, tl = torques_from_currents(i_r, i_l, M)
        di_r, di_l = motor_current_rates(dr, dl, w_r, w_l, i_r, i_l, vb, M)
    else:
        tr, tl = motor_torques(dr, dl, w_r, w_l, vb, M)
        di_r = 0.0 * i_r
        di_l = 0.0 * i_l
    fr, fl = friction_of_speeds(w_r, w_l, fv, fc, fs)
    gr, gl = ground_torques(tr + fr, tl + fl, P)
    thdd, vd, aldd = accelerations(al, ald, v, thd, gr, gl, P, extra)
    pr, pl = wheel_angle_rates(v, thd, P)
    return v * np.cos(th), v * np.sin(th), thd, ald, aldd, vd, thdd, pr, pl, di_r, di_l, tr, tl, vb


def geared_derivative(x, y, th, al, ald, v, thd, phi_r, phi_l, gap_r, gap_l, duty_r, duty_l, vbat, P, M, IP, extra,
                      fv, fc, fs, inductive):
    """:func:`robot_derivative` through the gearbox's play (backlash ``IP[IP_BL]`` > 0; motors
    without inductance, ``inductive`` = 0): the auxiliary states 2, 3 are the plays' positions
    (δ_r, δ_l) [rad] and the last two of the eleven rates theirs.  Where a play is open the motor
    turns at its no-load speed and gives no torque (:func:`~.imperfect.play_open`,
    :func:`~.imperfect.motor_side_speed`, :func:`~.imperfect.play_rate`); the battery then gives
    that motor no current.  The robot builds with backlash call it in place of
    :func:`robot_derivative` (``"robot-ekf+backlash"``: a robot without backlash runs the machine
    code of before)."""
    w_r, w_l = wheel_rates(ald, v, thd, P)
    dr = effective_duty(duty_r, IP[IP_GR], IP[IP_DB])
    dl = effective_duty(duty_l, IP[IP_GL], IP[IP_DB])
    o_r = play_open(gap_r, dr, w_r, vbat, M, IP)
    o_l = play_open(gap_l, dl, w_l, vbat, M, IP)
    vb = bus_voltage(vbat, dr, dl, motor_side_speed(o_r, dr, w_r, vbat, M), motor_side_speed(o_l, dl, w_l, vbat, M),
                     gap_r, gap_l, 0.0 * inductive, IP[IP_RINT], M)
    tr, tl = motor_torques(dr, dl, motor_side_speed(o_r, dr, w_r, vb, M), motor_side_speed(o_l, dl, w_l, vb, M), vb,
                           M)
    fr, fl = friction_of_speeds(w_r, w_l, fv, fc, fs)
    gr, gl = ground_torques(tr + fr, tl + fl, P)
    thdd, vd, aldd = accelerations(al, ald, v, thd, gr, gl, P, extra)
    pr, pl = wheel_angle_rates(v, thd, P)
    return (v * np.cos(th), v * np.sin(th), thd, ald, aldd, vd, thdd, pr, pl, play_rate(o_r, dr, w_r, vbat, M),
            play_rate(o_l, dl, w_l, vbat, M), tr, tl, vb)


def sensors_start(phi_r, phi_l, al, key, c0, S, IP, vbat, g):
    """The sensor state at the start of a run: constant biases from draw ``c0`` (0), no IMU
    reading yet, the encoder counts of the initial wheel angles, the gyro and accelerometer
    means of the start-up window (the robot held still at its initial pitch before the run,
    under gravity ``g`` [m/s²]), the battery read at rest (open-circuit ``vbat``), the run's
    gyro drift rate."""
    n = state_noise(key, c0)
    b0, b1, b2, b3, b4, b5 = imu_bias_init(n[0], n[1], n[2], n[3], n[4], n[5], S)
    cr, cl = encoder_counts(phi_r, phi_l, chassis_pitch(al, IP), S)
    m0, m1 = normal_pair(key, c0 * PAIRS + PAIR_CAL_A)
    m2, m3 = normal_pair(key, c0 * PAIRS + PAIR_CAL_B)
    m4, m5 = normal_pair(key, c0 * PAIRS + PAIR_CAL_C)
    sg, sa = imu_noise_std(S)
    z = 0.0 * b0
    wx, wy, wz, fx, fy, fz = imu_true(imu_pitch(al, IP), z, z, z, z, z, z, S, g)
    return (b0, b1, b2, b3, b4, b5, z, z, z, z, z, z, cr, cl, still_mean(b0, m0, sg, IP), still_mean(b1, m1, sg, IP),
            still_mean(b2, m2, sg, IP), adc_read(vbat + z, IP[IP_ADC_LSB]), IP[IP_ADC_N] - 1.0 + z,
            IP[IP_DRIFT] * n[6], still_mean(fx + b3, m4, sa, IP), still_mean(fz + b5, m5, sa, IP))


def imu_read(SS, al, ald, v, thd, aldd, vd, thdd, vb, key, cw, cb, S, IP, g):
    """One IMU sample: the readings of the true body rates and specific force (the plant's
    accelerations (α̈, v̇, θ̈) at this instant) at the IMU's pitch (:func:`~.imperfect.imu_pitch`)
    with the current biases and the white noise of draw ``cw``; then the biases walk (draw ``cb``)
    and the gyro's drift; the battery ADC reads the terminal voltage ``vb`` when due.  Returns the
    new sensor state."""
    nw = state_noise(key, cw)
    nb = state_noise(key, cb)
    wx, wy, wz, fx, fy, fz = imu_true(imu_pitch(al, IP), ald, v, thd, aldd, vd, thdd, S, g)
    gx, gy, gz, ax, ay, az = imu_sample(wx, wy, wz, fx, fy, fz, SS[0], SS[1], SS[2], SS[3], SS[4], SS[5],
                                        nw[0], nw[1], nw[2], nw[3], nw[4], nw[5], S)
    b0, b1, b2, b3, b4, b5 = imu_bias_step(SS[0], SS[1], SS[2], SS[3], SS[4], SS[5],
                                           nb[0], nb[1], nb[2], nb[3], nb[4], nb[5], S)
    T = S[S_T_IMU]
    vr, left = adc_step(SS[SS_VB], SS[SS_ADC], vb, IP)
    return (drift_step(b0, SS[SS_DRIFT], T), drift_step(b1, SS[SS_DRIFT], T), drift_step(b2, SS[SS_DRIFT], T), b3, b4,
            b5, gx, gy, gz, ax, ay, az, SS[12], SS[13], SS[14], SS[15], SS[16], vr, left, SS[SS_DRIFT], SS[20],
            SS[21])


def encoders_read(SS, phi_r, phi_l, al, S, IP):
    """One encoder sample: the counts of the wheel angles relative to the chassis."""
    cr, cl = encoder_counts(phi_r, phi_l, chassis_pitch(al, IP), S)
    return (SS[0], SS[1], SS[2], SS[3], SS[4], SS[5], SS[6], SS[7], SS[8], SS[9], SS[10], SS[11], cr, cl, SS[14],
            SS[15], SS[16], SS[17], SS[18], SS[19], SS[20], SS[21])
