"""The on-board pipeline, one sample: readings → estimator → controller law → duty cycles.

One step kernel per estimator, generic in the control law (``law``, a configuration scalar,
selects one of the kernels of :mod:`.laws` in :func:`law_step`)::

    step_<est>(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, P, M, S, E, C, law)
        -> (Z_new, duty_r, duty_l, tau_r, tau_l, x, y, th, al, ald, v, thd)
    init_<est>(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E, C, law) -> Z

``Z``: the pipeline state — the filter state (:data:`~.estimators.NZ_EKF` or ``NZ_CF``
entries), then the law's internal state (:data:`~.laws.NZ` entries, from :data:`L_EKF` /
:data:`L_CF`), then the number of samples taken (:data:`K_EKF` / :data:`K_CF`): the law runs
at t = k T (T the period, ``E[0]``).  Readings: gyro [rad/s], accelerometer [m/s²],
encoder counts (as floats), battery voltage [V]; ``P``: the parameters the robot believes
(:meth:`mipctl.Params.as_array`), ``M`` the motor vector, ``S`` the sensor vector, ``E`` the
estimator's tuning, ``C`` the law's parameter vector (that of the simulator:
:meth:`mipctl.controllers.Controller.law_params`, goal included).  Out: the next state, the
duty cycles to apply until the next sample, the torques the law asked for and the estimate
it saw.  ``init`` is called once, one period before the first step, with a guess of the
state and the encoder counts then.

Torque to duty (:func:`torque_command`): the inverse of the motor model with back-EMF
compensation from the estimated relative wheel speeds and the measured battery voltage.
"""

from .estimators import E_T, F_T, NZ_CF, NZ_EKF, Z_DL, Z_DR, cf_init, cf_step, ekf_init, ekf_step
from .laws import (NZ, lqr_basic_controller, lqr_basic_init, lqr_controller, lqr_init, paper_controller, paper_init,
                   pathak_basic_controller, pathak_basic_init, pathak_controller, pathak_init, posture_controller,
                   posture_init)
from .motors import duty_for_torques, wheel_speeds

#: values of the ``law`` selector (the basic baselines keep the numbers the first lqr and pathak had)
LAW_PAPER, LAW_POSTURE, LAW_LQR_BASIC, LAW_PATHAK_BASIC, LAW_LQR, LAW_PATHAK = 0, 1, 2, 3, 4, 5
#: pipeline state layout: law state from L_*, sample count at K_*, size NP_*
L_EKF = NZ_EKF
K_EKF = NZ_EKF + NZ
NP_EKF = NZ_EKF + NZ + 1
L_CF = NZ_CF
K_CF = NZ_CF + NZ
NP_CF = NZ_CF + NZ + 1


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
    w_r, w_l = wheel_speeds(ald, v, thd, P)
    return duty_for_torques(tau_r, tau_l, w_r, w_l, vbat, M)


def init_ekf(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E, C, law):
    """First pipeline state of the EKF pipeline (see the module docstring)."""
    Zf = ekf_init(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E)
    LZ = law_init(law, 0.0 * x, x, y, th, al, ald, v, thd, C)
    Z = [0.0] * NP_EKF
    for i in range(NZ_EKF):
        Z[i] = Zf[i]
    for i in range(NZ):
        Z[L_EKF + i] = LZ[i]
    return Z


def step_ekf(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, P, M, S, E, C, law):
    """EKF + the law ``law`` + torque to duty, one sample (see the module docstring)."""
    Zf, x, y, th, al, ald, v, thd = ekf_step(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, P, M, S, E)
    k = Z[K_EKF] + 1.0
    LZ = [0.0] * NZ
    for i in range(NZ):
        LZ[i] = Z[L_EKF + i]
    out = law_step(law, k * E[E_T], x, y, th, al, ald, v, thd, C, LZ)
    duty_r, duty_l = torque_command(out[0], out[1], ald, v, thd, vbat, P, M)
    Zn = [0.0] * NP_EKF
    for i in range(NZ_EKF):
        Zn[i] = Zf[i]
    Zn[Z_DR] = duty_r    # the EKF's model is driven by the duty applied until its next sample
    Zn[Z_DL] = duty_l
    for i in range(NZ):
        Zn[L_EKF + i] = out[2 + i]
    Zn[K_EKF] = k
    return Zn, duty_r, duty_l, out[0], out[1], x, y, th, al, ald, v, thd


def init_cf(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E, C, law):
    """First pipeline state of the complementary-filter pipeline (see the module docstring)."""
    Zf = cf_init(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E)
    LZ = law_init(law, 0.0 * x, x, y, th, al, ald, v, thd, C)
    Z = [0.0] * NP_CF
    for i in range(NZ_CF):
        Z[i] = Zf[i]
    for i in range(NZ):
        Z[L_CF + i] = LZ[i]
    return Z


def step_cf(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, P, M, S, E, C, law):
    """Complementary filter + the law ``law`` + torque to duty, one sample."""
    Zf, x, y, th, al, ald, v, thd = cf_step(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, P, M, S, E)
    k = Z[K_CF] + 1.0
    LZ = [0.0] * NZ
    for i in range(NZ):
        LZ[i] = Z[L_CF + i]
    out = law_step(law, k * E[F_T], x, y, th, al, ald, v, thd, C, LZ)
    duty_r, duty_l = torque_command(out[0], out[1], ald, v, thd, vbat, P, M)
    Zn = [0.0] * NP_CF
    for i in range(NZ_CF):
        Zn[i] = Zf[i]
    for i in range(NZ):
        Zn[L_CF + i] = out[2 + i]
    Zn[K_CF] = k
    return Zn, duty_r, duty_l, out[0], out[1], x, y, th, al, ald, v, thd
