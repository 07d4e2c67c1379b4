"""The on-board pipeline, one sample: readings → estimator → controller law → duty cycles.

One step kernel per estimator, generic in the control law (``law``, a configuration scalar,
selects one of the kernels of :mod:`.laws` in :func:`law_step`)::

    step_<est>(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, ovr, P, M, S, E, SF, C, law)
        -> (Z_new, duty_r, duty_l, tau_r, tau_l, x, y, th, al, ald, v, thd, state, reason)
    init_<est>(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E, SF, C, law) -> Z

``Z``: the pipeline state — the filter state (:data:`~.estimators.NZ_EKF` or ``NZ_CF``
entries), then the law's internal state (:data:`~.laws.NZ` entries, from :data:`L_EKF` /
:data:`L_CF`), then the number of samples taken (:data:`K_EKF` / :data:`K_CF`): the law runs
at t = k T (T the period, ``E[0]``), then the safety state (:data:`~.safety.NQ` entries, from
:data:`Q_EKF` / :data:`Q_CF`).  Readings: gyro [rad/s], accelerometer [m/s²],
encoder counts (as floats), battery voltage [V], ``ovr`` the loop-overrun flag (non-zero: the
firmware missed this period); ``P``: the parameters the robot believes
(:meth:`mipctl.Params.as_array`), ``M`` the motor vector, ``S`` the sensor vector, ``E`` the
estimator's tuning, ``SF`` the safety thresholds (:mod:`.safety`), ``C`` the law's parameter
vector (that of the simulator: :meth:`mipctl.controllers.Controller.law_params`, goal
included).  Out: the next state, the duty cycles to apply until the next sample (those of the
safety machine, :func:`~.safety.safety_step`: 0 unless ARMED and finite), the torques the law
asked for, the estimate it saw, the machine's state (0 DISARMED, 1 ARMING, 2 ARMED) and the
reason of its last disarm (:data:`~.safety.WHY_NONE` ...).  A sample with anything non-finite
(a reading, the estimate, the law's duty) leaves the filter's and the law's state as they
were.  ``init`` is called once, one period before the first step, with a guess of the state
and the encoder counts then.

Torque to duty (:func:`torque_command`): the inverse of the motor model with back-EMF
compensation from the estimated relative wheel speeds and the measured battery voltage.
"""

import numpy as np

from .estimators import E_T, F_T, NZ_CF, NZ_EKF, Z_DL, Z_DR, cf_init, cf_step, ekf_init, ekf_step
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
Q_EKF = NZ_EKF + NZ + 1
NP_EKF = NZ_EKF + NZ + 1 + NQ
L_CF = NZ_CF
K_CF = NZ_CF + NZ
Q_CF = NZ_CF + NZ + 1
NP_CF = NZ_CF + NZ + 1 + NQ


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


def readings_finite(gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat):
    """1 where every reading of the sample is finite, else 0."""
    return np.where(np.isfinite(gx) & np.isfinite(gy) & np.isfinite(gz) & np.isfinite(ax) & np.isfinite(ay)
                    & np.isfinite(az) & np.isfinite(cnt_r) & np.isfinite(cnt_l) & np.isfinite(vbat), 1.0, 0.0)


def guarded(rok, k, per, x, y, th, al, ald, v, thd, tau_r, tau_l, vbat, cnt_r, cnt_l, ovr, Q, P, M, S, SF, C, law):
    """The law's torques to duty cycles through the safety machine (:func:`~.safety.safety_step`):
    (next safety state, duty_r, duty_l, the law's state afresh where the machine armed (NZ),
    1 where it armed, 1 where everything was finite)."""
    raw_r, raw_l = torque_command(tau_r, tau_l, ald, v, thd, vbat, P, M)
    ok = np.where((rok > 0.5) & np.isfinite(x) & np.isfinite(y) & np.isfinite(th) & np.isfinite(al)
                  & np.isfinite(ald) & np.isfinite(v) & np.isfinite(thd) & np.isfinite(raw_r) & np.isfinite(raw_l),
                  1.0, 0.0)
    e_r, e_l = encoder_angles(cnt_r, cnt_l, S)
    Qn, duty_r, duty_l, began = safety_step(Q, k, al, ald, ok, raw_r, raw_l, e_r, e_l, ovr, per, SF)
    LI = law_init(law, k * per, x, y, th, al, ald, v, thd, C)
    return Qn, duty_r, duty_l, LI, began, ok


def init_ekf(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E, SF, C, law):
    """First pipeline state of the EKF pipeline (see the module docstring)."""
    Zf = ekf_init(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E)
    LZ = law_init(law, 0.0 * x, x, y, th, al, ald, v, thd, C)
    Q = safety_init(al, cnt_r, cnt_l, E[E_T], S, SF)
    Z = [0.0] * NP_EKF
    for i in range(NZ_EKF):
        Z[i] = Zf[i]
    for i in range(NZ):
        Z[L_EKF + i] = LZ[i]
    for i in range(NQ):
        Z[Q_EKF + i] = Q[i]
    return Z


def step_ekf(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, ovr, P, M, S, E, SF, C, law):
    """EKF + the law ``law`` + torque to duty + the safety machine, one sample (see the module
    docstring)."""
    rok = readings_finite(gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat)
    Zf, x, y, th, al, ald, v, thd = ekf_step(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, P, M, S, E)
    k = Z[K_EKF] + 1.0
    LZ = [0.0] * NZ
    for i in range(NZ):
        LZ[i] = Z[L_EKF + i]
    Q = [0.0] * NQ
    for i in range(NQ):
        Q[i] = Z[Q_EKF + i]
    out = law_step(law, k * E[E_T], x, y, th, al, ald, v, thd, C, LZ)
    Qn, duty_r, duty_l, LI, began, ok = guarded(rok, k, E[E_T], x, y, th, al, ald, v, thd, out[0], out[1], vbat,
                                                cnt_r, cnt_l, ovr, Q, P, M, S, SF, C, law)
    Zn = [0.0] * NP_EKF
    for i in range(NZ_EKF):
        Zn[i] = np.where(ok > 0.5, Zf[i], Z[i])
    Zn[Z_DR] = duty_r    # the EKF's model is driven by the duty applied until its next sample
    Zn[Z_DL] = duty_l
    for i in range(NZ):
        Zn[L_EKF + i] = np.where(began > 0.5, LI[i], np.where(ok > 0.5, out[2 + i], LZ[i]))
    Zn[K_EKF] = k
    for i in range(NQ):
        Zn[Q_EKF + i] = Qn[i]
    return Zn, duty_r, duty_l, out[0], out[1], x, y, th, al, ald, v, thd, Qn[Q_ST], Qn[Q_WHY]


def init_cf(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E, SF, C, law):
    """First pipeline state of the complementary-filter pipeline (see the module docstring)."""
    Zf = cf_init(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E)
    LZ = law_init(law, 0.0 * x, x, y, th, al, ald, v, thd, C)
    Q = safety_init(al, cnt_r, cnt_l, E[F_T], S, SF)
    Z = [0.0] * NP_CF
    for i in range(NZ_CF):
        Z[i] = Zf[i]
    for i in range(NZ):
        Z[L_CF + i] = LZ[i]
    for i in range(NQ):
        Z[Q_CF + i] = Q[i]
    return Z


def step_cf(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, ovr, P, M, S, E, SF, C, law):
    """Complementary filter + the law ``law`` + torque to duty + the safety machine, one sample."""
    rok = readings_finite(gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat)
    Zf, x, y, th, al, ald, v, thd = cf_step(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, P, M, S, E)
    k = Z[K_CF] + 1.0
    LZ = [0.0] * NZ
    for i in range(NZ):
        LZ[i] = Z[L_CF + i]
    Q = [0.0] * NQ
    for i in range(NQ):
        Q[i] = Z[Q_CF + i]
    out = law_step(law, k * E[F_T], x, y, th, al, ald, v, thd, C, LZ)
    Qn, duty_r, duty_l, LI, began, ok = guarded(rok, k, E[F_T], x, y, th, al, ald, v, thd, out[0], out[1], vbat,
                                                cnt_r, cnt_l, ovr, Q, P, M, S, SF, C, law)
    Zn = [0.0] * NP_CF
    for i in range(NZ_CF):
        Zn[i] = np.where(ok > 0.5, Zf[i], Z[i])
    for i in range(NZ):
        Zn[L_CF + i] = np.where(began > 0.5, LI[i], np.where(ok > 0.5, out[2 + i], LZ[i]))
    Zn[K_CF] = k
    for i in range(NQ):
        Zn[Q_CF + i] = Qn[i]
    return Zn, duty_r, duty_l, out[0], out[1], x, y, th, al, ald, v, thd, Qn[Q_ST], Qn[Q_WHY]
