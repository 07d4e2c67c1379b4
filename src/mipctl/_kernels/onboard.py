"""The on-board pipeline, one sample: readings → estimator → controller law → duty cycles.

One step kernel per estimator, generic in the control law (``law``, a configuration scalar,
selects one of the kernels of :mod:`.laws` in :func:`law_step`)::

    step_<est>(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, ovr, P, M, S, E, SF, C, W, law)
        -> (Z_new, duty_r, duty_l, tau_r, tau_l, x, y, th, al, ald, v, thd, state, reason)
    init_<est>(x, y, th, al, ald, v, thd, cnt_r, cnt_l, g0x, g0y, g0z, a0x, a0z, P, S, E, SF, C, W, law) -> Z

``Z``: the pipeline state — the filter state (:data:`~.estimators.NZ_EKF` or ``NZ_CF``
entries), then the law's internal state (:data:`~.laws.NZ` entries, from :data:`L_EKF` /
:data:`L_CF`), then the number of samples taken (:data:`K_EKF` / :data:`K_CF`): the law runs
at t = k T (T the period, ``E[0]``), then the compensations' state (:data:`X_EKF` / :data:`X_CF`,
:data:`~.imperfect.NXP` entries: the gyro offsets of the start-up calibration, the balance-point
trim), then the safety state (:data:`~.safety.NQ` entries, from
:data:`Q_EKF` / :data:`Q_CF`).  Readings: gyro [rad/s], accelerometer [m/s²],
encoder counts (as floats), battery voltage [V], ``ovr`` the loop-overrun flag (non-zero: the
firmware missed this period); ``P``: the parameters the robot believes
(:meth:`mipctl.Params.as_array`), ``M`` the motor vector, ``S`` the sensor vector, ``E`` the
estimator's tuning, ``SF`` the safety thresholds (:mod:`.safety`), ``C`` the law's parameter
vector (that of the simulator: :meth:`mipctl.controllers.Controller.law_params`, goal
included), ``W`` the firmware's compensations (:mod:`.imperfect`); (``g0x``, ``g0y``, ``g0z``)
the gyro offsets the start-up calibration measured [rad/s] (0: none), subtracted from every
gyro reading, and (``a0x``, ``a0z``) the accelerometer's means over the same window [m/s²] (0:
none), whose tilt less the initial pitch starts the balance-point trim
(:func:`~.imperfect.startup_trim`); the IMU's readings are then turned back by the trim.
Out: the next state, the duty cycles to apply until the next sample (those of the
safety machine, :func:`~.safety.safety_step`: 0 unless ARMED and finite), the torques the law
asked for, the estimate it saw, the machine's state (0 DISARMED, 1 ARMING, 2 ARMED) and the
reason of its last disarm (:data:`~.safety.WHY_NONE` ...).  A sample with anything non-finite
(a reading, the estimate, the law's duty) leaves the filter's and the law's state as they
were.  ``init`` is called once, one period before the first step, with a guess of the state
and the encoder counts then.

Torque to duty (:func:`torque_command`): the inverse of the motor model with back-EMF
compensation from the estimated relative wheel speeds and the battery voltage
(:func:`~.imperfect.supply_voltage`), then the deadband and motor-scaler compensation
(:func:`~.imperfect.compensated_duty`); the EKF's model is driven by what the bridges apply as
the firmware believes it (:func:`~.imperfect.effective_duty` of the duty).
"""

import numpy as np

from .estimators import E_T, F_T, NZ_CF, NZ_EKF, Z_DL, Z_DR, cf_init, cf_step, ekf_init, ekf_step
from .imperfect import (NXP, W_DB, W_GL, W_GR, X_GX, X_STILL, X_TRIM, compensated_duty, effective_duty,
                        startup_trim, supply_voltage, trim_step, turn_pitch)
from .laws import (NZ, lqr_basic_controller, lqr_basic_init, lqr_controller, lqr_init, paper_controller, paper_init,
                   pathak_basic_controller, pathak_basic_init, pathak_controller, pathak_init, posture_controller,
                   posture_init)
from .motors import duty_for_torques
from .safety import NQ, Q_ST, Q_WHY, safety_init, safety_step
from .sensors import encoder_angles, wheel_rates

#: values of the ``law`` selector (the basic baselines keep the numbers the first lqr and pathak had)
LAW_PAPER, LAW_POSTURE, LAW_LQR_BASIC, LAW_PATHAK_BASIC, LAW_LQR, LAW_PATHAK = 0, 1, 2, 3, 4, 5
#: pipeline state layout: law state from L_*, sample count at K_*, size NP_*
L_EKF = NZ_EKF
K_EKF = NZ_EKF + NZ
X_EKF = NZ_EKF + NZ + 1
Q_EKF = NZ_EKF + NZ + 1 + NXP
NP_EKF = NZ_EKF + NZ + 1 + NXP + NQ
L_CF = NZ_CF
K_CF = NZ_CF + NZ
X_CF = NZ_CF + NZ + 1
Q_CF = NZ_CF + NZ + 1 + NXP
NP_CF = NZ_CF + NZ + 1 + NXP + NQ


def law_init(law, t, x, y, th, al, ald, v, thd, C):
    """The internal state of the law ``law`` before its first call (:mod:`.laws`)."""
    if law == LAW_PAPER:
        Z = paper_init(t, x, y, th, al, ald, v, thd, C)
    else:
        if law == LAW_POSTURE:
            Z = posture_init(t, x, y, th, al, ald, v, thd, C)
        else:
            if law == LAW_LQR_BASIC:
                Z = lqr_basic_init(t, x, y, th, al, ald, v, thd, C)
            else:
                if law == LAW_PATHAK_BASIC:
                    Z = pathak_basic_init(t, x, y, th, al, ald, v, thd, C)
                else:
                    if law == LAW_LQR:
                        Z = lqr_init(t, x, y, th, al, ald, v, thd, C)
                    else:
                        Z = pathak_init(t, x, y, th, al, ald, v, thd, C)
    return Z


def law_step(law, t, x, y, th, al, ald, v, thd, C, Z):
    """The law ``law`` on the estimate: (τ_r, τ_l, z0..z11) (:mod:`.laws`)."""
    if law == LAW_PAPER:
        out = paper_controller(t, x, y, th, al, ald, v, thd, C, Z)
    else:
        if law == LAW_POSTURE:
            out = posture_controller(t, x, y, th, al, ald, v, thd, C, Z)
        else:
            if law == LAW_LQR_BASIC:
                out = lqr_basic_controller(t, x, y, th, al, ald, v, thd, C, Z)
            else:
                if law == LAW_PATHAK_BASIC:
                    out = pathak_basic_controller(t, x, y, th, al, ald, v, thd, C, Z)
                else:
                    if law == LAW_LQR:
                        out = lqr_controller(t, x, y, th, al, ald, v, thd, C, Z)
                    else:
                        out = pathak_controller(t, x, y, th, al, ald, v, thd, C, Z)
    return out


def torque_command(tau_r, tau_l, ald, v, thd, vbat, P, M):
    """Duty cycles for the torques (τ_r, τ_l) at the estimated state (back-EMF compensation)."""
    w_r, w_l = wheel_rates(ald, v, thd, P)
    return duty_for_torques(tau_r, tau_l, w_r, w_l, vbat, M)


def corrected_readings(gx, gy, gz, ax, az, X):
    """The IMU readings less the start-up gyro offsets, turned back by the balance-point trim
    (``X`` the compensations' block): (gx, gy, gz, ax, az)."""
    cx, cz = turn_pitch(gx - X[X_GX], gz - X[X_GX + 2], X[X_TRIM])
    fx, fz = turn_pitch(ax, az, X[X_TRIM])
    return cx, gy - X[X_GX + 1], cz, fx, fz


def readings_finite(gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat):
    """1 where every reading of the sample is finite, else 0."""
    return np.where(np.isfinite(gx) & np.isfinite(gy) & np.isfinite(gz) & np.isfinite(ax) & np.isfinite(ay)
                    & np.isfinite(az) & np.isfinite(cnt_r) & np.isfinite(cnt_l) & np.isfinite(vbat), 1.0, 0.0)


def guarded(rok, k, per, x, y, th, al, ald, v, thd, tau_r, tau_l, vbat, cnt_r, cnt_l, ovr, Q, P, M, S, SF, C, W,
            law):
    """The law's torques to duty cycles (compensated: :func:`~.imperfect.compensated_duty`)
    through the safety machine (:func:`~.safety.safety_step`): (next safety state, duty_r,
    duty_l, the law's state afresh where the machine armed (NZ), 1 where it armed, 1 where
    everything was finite)."""
    ur, ul = torque_command(tau_r, tau_l, ald, v, thd, vbat, P, M)
    raw_r = compensated_duty(ur, W[W_GR], W[W_DB])
    raw_l = compensated_duty(ul, W[W_GL], W[W_DB])
    ok = np.where((rok > 0.5) & np.isfinite(x) & np.isfinite(y) & np.isfinite(th) & np.isfinite(al)
                  & np.isfinite(ald) & np.isfinite(v) & np.isfinite(thd) & np.isfinite(raw_r) & np.isfinite(raw_l),
                  1.0, 0.0)
    e_r, e_l = encoder_angles(cnt_r, cnt_l, S)
    Qn, duty_r, duty_l, began = safety_step(Q, k, al, ald, ok, raw_r, raw_l, e_r, e_l, ovr, per, SF)
    LI = law_init(law, k * per, x, y, th, al, ald, v, thd, C)
    return Qn, duty_r, duty_l, LI, began, ok


def compensations_init(g0x, g0y, g0z, a0x, a0z, al, W):
    """The compensations' block at the start: the start-up gyro offsets, the trim the start-up
    window gives (:func:`~.imperfect.startup_trim`; 0 without), no sample standing still yet."""
    return [g0x, g0y, g0z, startup_trim(a0x, a0z, al, W) + 0.0 * g0x, 0.0 * g0x]


def compensations_step(X, ok, ax, az, ald, v, thd, per, W):
    """The compensations' block one sample later (the trim from the corrected accelerometer
    readings ``ax``, ``az`` and the estimate, where everything is finite)."""
    tr, n = trim_step(X[X_TRIM], X[X_STILL], ax, az, ald, v, thd, per, W)
    return [X[X_GX], X[X_GX + 1], X[X_GX + 2], np.where(ok > 0.5, tr, X[X_TRIM]), np.where(ok > 0.5, n, X[X_STILL])]


def init_ekf(x, y, th, al, ald, v, thd, cnt_r, cnt_l, g0x, g0y, g0z, a0x, a0z, P, S, E, SF, C, W, law):
    """First pipeline state of the EKF pipeline (see the module docstring)."""
    Zf = ekf_init(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E)
    LZ = law_init(law, 0.0 * x, x, y, th, al, ald, v, thd, C)
    Q = safety_init(al, cnt_r, cnt_l, E[E_T], S, SF)
    X = compensations_init(g0x, g0y, g0z, a0x, a0z, al, W)
    Z = [0.0] * NP_EKF
    for i in range(NZ_EKF):
        Z[i] = Zf[i]
    for i in range(NZ):
        Z[L_EKF + i] = LZ[i]
    for i in range(NXP):
        Z[X_EKF + i] = X[i]
    for i in range(NQ):
        Z[Q_EKF + i] = Q[i]
    return Z


def step_ekf(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, ovr, P, M, S, E, SF, C, W, law):
    """EKF + the law ``law`` + torque to duty + the safety machine, one sample (see the module
    docstring)."""
    rok = readings_finite(gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat)
    X = [0.0] * NXP
    for i in range(NXP):
        X[i] = Z[X_EKF + i]
    cgx, cgy, cgz, cax, caz = corrected_readings(gx, gy, gz, ax, az, X)
    vb = supply_voltage(vbat, W)
    Zf, x, y, th, al, ald, v, thd = ekf_step(Z, cgx, cgy, cgz, cax, ay, caz, cnt_r, cnt_l, vb, P, M, S, E)
    k = Z[K_EKF] + 1.0
    LZ = [0.0] * NZ
    for i in range(NZ):
        LZ[i] = Z[L_EKF + i]
    Q = [0.0] * NQ
    for i in range(NQ):
        Q[i] = Z[Q_EKF + i]
    out = law_step(law, k * E[E_T], x, y, th, al, ald, v, thd, C, LZ)
    Qn, duty_r, duty_l, LI, began, ok = guarded(rok, k, E[E_T], x, y, th, al, ald, v, thd, out[0], out[1], vb,
                                                cnt_r, cnt_l, ovr, Q, P, M, S, SF, C, W, law)
    Xn = compensations_step(X, ok, cax, caz, ald, v, thd, E[E_T], W)
    Zn = [0.0] * NP_EKF
    for i in range(NZ_EKF):
        Zn[i] = np.where(ok > 0.5, Zf[i], Z[i])
    # the EKF's model is driven by what the bridges apply (as the firmware believes) until its next sample
    Zn[Z_DR] = effective_duty(duty_r, W[W_GR], W[W_DB])
    Zn[Z_DL] = effective_duty(duty_l, W[W_GL], W[W_DB])
    for i in range(NZ):
        Zn[L_EKF + i] = np.where(began > 0.5, LI[i], np.where(ok > 0.5, out[2 + i], LZ[i]))
    Zn[K_EKF] = k
    for i in range(NXP):
        Zn[X_EKF + i] = Xn[i]
    for i in range(NQ):
        Zn[Q_EKF + i] = Qn[i]
    return Zn, duty_r, duty_l, out[0], out[1], x, y, th, al, ald, v, thd, Qn[Q_ST], Qn[Q_WHY]


def init_cf(x, y, th, al, ald, v, thd, cnt_r, cnt_l, g0x, g0y, g0z, a0x, a0z, P, S, E, SF, C, W, law):
    """First pipeline state of the complementary-filter pipeline (see the module docstring)."""
    Zf = cf_init(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E)
    LZ = law_init(law, 0.0 * x, x, y, th, al, ald, v, thd, C)
    Q = safety_init(al, cnt_r, cnt_l, E[F_T], S, SF)
    X = compensations_init(g0x, g0y, g0z, a0x, a0z, al, W)
    Z = [0.0] * NP_CF
    for i in range(NZ_CF):
        Z[i] = Zf[i]
    for i in range(NZ):
        Z[L_CF + i] = LZ[i]
    for i in range(NXP):
        Z[X_CF + i] = X[i]
    for i in range(NQ):
        Z[Q_CF + i] = Q[i]
    return Z


def step_cf(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, ovr, P, M, S, E, SF, C, W, law):
    """Complementary filter + the law ``law`` + torque to duty + the safety machine, one sample."""
    rok = readings_finite(gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat)
    X = [0.0] * NXP
    for i in range(NXP):
        X[i] = Z[X_CF + i]
    cgx, cgy, cgz, cax, caz = corrected_readings(gx, gy, gz, ax, az, X)
    vb = supply_voltage(vbat, W)
    Zf, x, y, th, al, ald, v, thd = cf_step(Z, cgx, cgy, cgz, cax, ay, caz, cnt_r, cnt_l, vb, P, M, S, E)
    k = Z[K_CF] + 1.0
    LZ = [0.0] * NZ
    for i in range(NZ):
        LZ[i] = Z[L_CF + i]
    Q = [0.0] * NQ
    for i in range(NQ):
        Q[i] = Z[Q_CF + i]
    out = law_step(law, k * E[F_T], x, y, th, al, ald, v, thd, C, LZ)
    Qn, duty_r, duty_l, LI, began, ok = guarded(rok, k, E[F_T], x, y, th, al, ald, v, thd, out[0], out[1], vb,
                                                cnt_r, cnt_l, ovr, Q, P, M, S, SF, C, W, law)
    Xn = compensations_step(X, ok, cax, caz, ald, v, thd, E[F_T], W)
    Zn = [0.0] * NP_CF
    for i in range(NZ_CF):
        Zn[i] = np.where(ok > 0.5, Zf[i], Z[i])
    for i in range(NZ):
        Zn[L_CF + i] = np.where(began > 0.5, LI[i], np.where(ok > 0.5, out[2 + i], LZ[i]))
    Zn[K_CF] = k
    for i in range(NXP):
        Zn[X_CF + i] = Xn[i]
    for i in range(NQ):
        Zn[Q_CF + i] = Qn[i]
    return Zn, duty_r, duty_l, out[0], out[1], x, y, th, al, ald, v, thd, Qn[Q_ST], Qn[Q_WHY]
