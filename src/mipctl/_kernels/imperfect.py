"""The imperfections builders fight, and what the firmware does about them (issue 22, items 3–5).

Plant side (what really happens; vector ``IP``, :meth:`mipctl.realism.Imperfections.plant_vector`):

* gyro: a power-up zero-rate bias per run (the IMU's ``gyro_bias_std``, :mod:`.sensors`) and a
  temperature-like drift, a rate per run (``IP_DRIFT`` × a standard normal, the same on the
  three axes) added to the gyro biases at every IMU sample (:func:`drift_step`);
* the start-up calibration window: before the run the robot is held still for ``IP_CAL_N``
  IMU samples and the firmware averages the gyro: its mean is the power-up bias plus the mean
  of that many white-noise samples (:func:`still_mean`; the readings' quantisation is
  neglected — the MPU-6050's 1/131 °/s is below the noise); the accelerometer's means over the
  same window are gravity at the IMU's pitch plus its biases and the mean of its noise;
* the IMU's pitch on the chassis is off by ``IP_MOUNT`` [rad], and the centre of mass lies
  ``IP_COM`` [rad] ahead of the body axis: the plant's pitch α is that of the centre of mass
  (the model's), the chassis is at α − com (the encoders count against it) and the IMU at
  α − com + mount (:func:`imu_pitch`, :func:`chassis_pitch`); upright balance is then a
  chassis tilt of −com, which the firmware does not know;
* motors: a duty deadband ``IP_DB`` and a gain per side ``IP_GR``, ``IP_GL`` (bridges and
  motors differ): the bridge applies g · sign(d) · max(|d| − d_b, 0) (:func:`effective_duty`);
* battery: internal resistance ``IP_RINT`` [Ω]: the bus voltage sags with the battery current,
  V = V_oc − R_int (d_r i_r + d_l i_l) (:func:`bus_voltage`), read by an ADC every
  ``IP_ADC_N`` IMU samples to a resolution ``IP_ADC_LSB`` [V] (:func:`adc_read`);
* gearbox backlash at the wheel: a play of full width ``IP_BL`` [rad] between the gearbox's output
  (the motor side) and the wheel; its position δ ∈ [−IP_BL/2, IP_BL/2] (the motor side's angle
  less the wheel's, at the wheel) is an auxiliary plant state (the slot of the motor current,
  which a motor without inductance does not use).  The motor side is taken as massless (its rotor
  inertia stays in the wheel's, as without backlash): in contact — δ at the stop the motor pushes
  towards — the wheel gets the motor torque and δ stays; otherwise the wheel gets none and the
  motor side turns at its no-load speed d V / (k_e N) relative to the chassis, so that δ̇ is that
  speed less the wheel's (:func:`play_open`, :func:`motor_side_speed`, :func:`play_rate`): after a
  reversal of the torque the wheel is driven again once the play is crossed.

Firmware side (vector ``W``, :meth:`mipctl.realism.Imperfections.firmware_vector`; the
on-board pipeline of :mod:`.onboard`):

* the gyro offsets of the start-up calibration are subtracted from every reading (the EKF's
  bias states track what is left);
* a balance-point trim ε̂ (an integral term): the IMU readings are turned back by ε̂ about the
  pitch axis before the estimator; ε̂ starts from the start-up window's accelerometer tilt less
  the pitch the robot was held at (``W_TRIM0`` = 1, :func:`startup_trim`: the mount and
  balance-point offset, up to the accelerometer's bias and noise) and integrates the accelerometer's tilt
  atan2(−a_x, a_z) of those readings at rate ``W_TRIM`` [1/s] while the body is quasi-static
  for ``W_TRIM_T`` seconds in a row (|v̂| < ``W_TRIM_V``, |α̇̂| and |θ̇̂| < ``W_TRIM_W``):
  balanced and not pitching, the specific force at the IMU lies along the centre of mass'
  axis (gravity at rest; gravity and the acceleration it balances when driving), so a tilt
  the accelerometer still shows is the mount and balance-point error, and on average over the
  pitching that remains it is (:func:`trim_step`).  (Not the estimated tilt: the EKF's model,
  driven by the duty that holds the robot, pulls its α̂ away from the accelerometer's when the
  two disagree — to the other side of zero in a run held at its goal — so that an integral
  of α̂ runs away.);
* the duty compensation: d / ĝ + d̂_b sign(d) (:func:`compensated_duty`, the inverse of
  :func:`effective_duty` with the gains and deadband the builder measured), and the duty
  computed with the measured battery voltage (``W_VBAT`` = 1: rc_balance's V_nominal / V_battery
  scaling) or with the nominal ``W_VNOM`` (0).

With every entry at its "off" value (zeros; gains 1; the battery read exactly) every function
here is the identity, by selects on configuration values, so that a chain without
imperfections computes exactly what it computed before them.
"""

import numpy as np

from .motors import clip_duty, motor_current, no_load_speed

# ---------------------------------------------------------------- plant vector IP
IP_DRIFT = 0        # std of the per-run gyro drift rate [rad/s per s]
IP_CAL_N = 1        # IMU samples of the start-up calibration window (0: no start-up calibration)
IP_MOUNT = 2        # IMU mount-angle error about the pitch axis [rad]
IP_COM = 3          # centre of mass ahead of the body axis, as an angle [rad]
IP_DB = 4           # duty deadband
IP_GR = 5           # motor gain, right
IP_GL = 6           # ... left
IP_RINT = 7         # battery internal resistance [Ω]
IP_ADC_N = 8        # IMU samples between two battery ADC readings (>= 1)
IP_ADC_LSB = 9      # battery ADC resolution [V] (0: exact)
IP_BL = 10          # gearbox backlash at the wheel: the play's full width [rad] (0: none)
NIP = 11
# ---------------------------------------------------------------- firmware vector W
W_DB = 0            # deadband compensation (duty added in the duty's direction)
W_GR = 1            # the motor gain the firmware believes, right (the motor scaler is 1 / W_GR)
W_GL = 2            # ... left
W_VBAT = 3          # 1: the duty uses the measured battery voltage; 0: the nominal W_VNOM
W_VNOM = 4          # nominal battery voltage [V]
W_TRIM = 5          # balance-point trim rate [1/s] (0: no trim)
W_TRIM_V = 6        # standing still: |v̂| below this [m/s]
W_TRIM_W = 7        # ... and |α̇̂| below this [rad/s]
W_TRIM_MAX = 8      # |ε̂| at most this [rad]
W_TRIM_T = 9        # ... for this long in a row [s]
W_TRIM0 = 10        # 1: the trim starts from the start-up window's accelerometer tilt (0: from zero)
NW = 11
# ---------------------------------------------------------------- pipeline block X (gyro offsets, trim)
X_GX = 0
X_TRIM = 3
X_STILL = 4         # samples in a row standing still
NXP = 5


def effective_duty(d, gain, db):
    """What the bridge applies for the duty ``d``: gain · sign(d) · max(|d| − db, 0) (d itself for
    gain 1 and no deadband)."""
    dz = np.sign(d) * np.maximum(np.abs(d) - db, 0.0)
    return np.where((db == 0.0) & (gain == 1.0), d, gain * dz)


def compensated_duty(d, gain, db):
    """The duty that makes the bridge of :func:`effective_duty` (with ``gain``, ``db``) apply
    ``d``: d / gain + db sign(d), within [−1, 1] (``d`` itself for gain 1 and db 0)."""
    return np.where((db == 0.0) & (gain == 1.0), d, clip_duty(d / gain + db * np.sign(d)))


def bus_voltage(voc, duty_r, duty_l, w_r, w_l, i_r, i_l, inductive, rint, M):
    """The battery's terminal voltage under load [V]: V_oc − R_int (d_r i_r + d_l i_l), the
    battery current of two averaged bridges, with the currents (i_r, i_l) the states
    (``inductive`` = 1) or those the motors draw at V_oc (:func:`~.motors.motor_current`;
    neglecting the sag's own effect on them, of order R_int/R_a); ``voc`` for R_int = 0."""
    if inductive > 0.5:
        ir = i_r
        il = i_l
    else:
        ir = motor_current(duty_r, w_r, voc, M)
        il = motor_current(duty_l, w_l, voc, M)
    v = voc - rint * (clip_duty(duty_r) * ir + clip_duty(duty_l) * il)
    return np.where(rint == 0.0, voc, v)


def adc_read(v, lsb):
    """A battery ADC reading of the voltage ``v``: rounded to ``lsb`` (``v`` for lsb 0)."""
    q = np.floor(v / np.where(lsb > 0.0, lsb, 1.0) + 0.5) * lsb
    return np.where(lsb > 0.0, q, v)


def adc_step(vread, left, v, IP):
    """The battery reading and the IMU samples left to its next one, one IMU sample later."""
    now = left <= 0.5
    return np.where(now, adc_read(v, IP[IP_ADC_LSB]), vread), np.where(now, IP[IP_ADC_N] - 1.0, left - 1.0)


def drift_step(b, rate, per):
    """A gyro bias one IMU sample (period ``per`` [s]) later under a drift of ``rate`` [rad/s²]."""
    return b + rate * per


def still_mean(b, n, sigma, IP):
    """The mean gyro reading over the start-up window of ``IP[IP_CAL_N]`` samples of a robot held
    still: the bias ``b`` plus the mean of the white noise (std ``sigma`` per sample, the standard
    normal ``n``); 0 without the start-up calibration."""
    k = IP[IP_CAL_N]
    return np.where(k > 0.5, b + sigma * n / np.sqrt(np.maximum(k, 1.0)), 0.0 * b)


def chassis_pitch(al, IP):
    """The chassis' pitch [rad] of the plant's (the centre of mass') pitch α."""
    return al - IP[IP_COM]


def imu_pitch(al, IP):
    """The IMU's own pitch [rad]: the chassis' plus the mount error."""
    return chassis_pitch(al, IP) + IP[IP_MOUNT]


def turn_pitch(x, z, ang):
    """The x and z components of a vector in a frame pitched by ``ang`` more, expressed in the
    frame pitched ``ang`` less: (c x + s z, c z − s x) with c, s of ``ang`` (turns the IMU's
    readings of a pitch α + ang back to those of α)."""
    c = np.cos(ang)
    s = np.sin(ang)
    return c * x + s * z, c * z - s * x


def trim_step(trim, n, ax, az, ald, v, thd, per, W):
    """The balance-point trim ε̂ and the samples ``n`` standing still in a row, one sample
    (period ``per`` [s]) later, from the accelerometer's readings (``ax``, ``az``, turned by the trim)
    and the estimate (α̇̂, v̂, θ̇̂): ε̂ + T W_TRIM atan2(−a_x, a_z) once the robot has stood still
    for W_TRIM_T, within ±W_TRIM_MAX (``trim`` itself with the trim off)."""
    still = (np.abs(v) < W[W_TRIM_V]) & (np.abs(ald) < W[W_TRIM_W]) & (np.abs(thd) < W[W_TRIM_W])
    n1 = np.where(still, n + 1.0, 0.0)
    t = np.where(n1 * per >= W[W_TRIM_T], trim + per * W[W_TRIM] * np.arctan2(0.0 - ax, az), trim)
    t = np.minimum(np.maximum(t, -W[W_TRIM_MAX]), W[W_TRIM_MAX])
    return np.where(W[W_TRIM] > 0.0, t, trim), np.where(W[W_TRIM] > 0.0, n1, n)


def startup_trim(a0x, a0z, al, W):
    """The balance-point trim at the start [rad]: the tilt atan2(−ā_x, ā_z) of the accelerometer's
    means (``a0x``, ``a0z`` [m/s²]) over the start-up window, while the robot was held still at the
    pitch ``al`` the pipeline is started from, less that pitch, within ±W_TRIM_MAX; 0 without
    (W_TRIM0 = 0, or no window: ā_z = 0)."""
    e = np.minimum(np.maximum(np.arctan2(0.0 - a0x, a0z) - al, -W[W_TRIM_MAX]), W[W_TRIM_MAX])
    return np.where((W[W_TRIM0] > 0.5) & (a0z > 0.0), e, 0.0 * al)


def window_stats(s1, s2, n):
    """Mean and standard deviation of ``n`` samples from their sum ``s1`` and sum of squares ``s2``."""
    m = s1 / n
    return m, np.sqrt(np.maximum(s2 / n - m * m, 0.0))


def play_open(gap, duty, w, voc, M, IP):
    """1 where the gearbox's play (position ``gap`` [rad], full width ``IP[IP_BL]``) is open: not at
    the stop the motor pushes towards — the upper one when its no-load speed (under the applied
    ``duty`` at the open-circuit ``voc``) is above the wheel's relative speed ``w``, the lower one when
    below; 0 in contact."""
    h = 0.5 * IP[IP_BL]
    f = no_load_speed(duty, voc, M)
    return np.where(((gap >= h) & (f > w)) | ((gap <= 0.0 - h) & (f < w)), 0.0, 1.0)


def motor_side_speed(opened, duty, w, vbat, M):
    """The speed the motor turns at [rad/s, at the wheel, relative to the chassis]: the wheel's ``w``
    in contact, its no-load speed at ``vbat`` where the play is open (then it gives no torque)."""
    return np.where(opened > 0.5, no_load_speed(duty, vbat, M), w)


def play_rate(opened, duty, w, voc, M):
    """The play's rate dδ/dt [rad/s]: the motor's no-load speed (at the open-circuit ``voc``) less the
    wheel's where it is open, 0 in contact."""
    return np.where(opened > 0.5, no_load_speed(duty, voc, M) - w, 0.0 * w)


def supply_voltage(vbat, W):
    """The battery voltage the duty is computed with: the measured ``vbat`` (W_VBAT = 1) or the
    nominal W_VNOM."""
    return np.where(W[W_VBAT] > 0.5, vbat, W[W_VNOM])

