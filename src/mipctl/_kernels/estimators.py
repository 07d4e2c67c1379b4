"""State estimators of the robot as built: complementary filter and extended Kalman filter.

Both turn one sample of readings — gyro (gx, gy, gz) [rad/s], accelerometer (ax, ay, az)
[m/s²], encoder counts (cnt_r, cnt_l), battery voltage — into the controller's estimate
(x, y, θ, α, α̇, v, θ̇), with their filter state ``Z`` (a fixed-size vector, layout below)
passed in and the next one returned (``init`` + ``step`` functions).

Odometry, common to both: the encoders give the wheel angles relative to the chassis,
φ − α; hence the heading θ = θ_0 + (R_r φ_r − R_l φ_l)/(2b) (with equal wheels the pitch
cancels: R (e_r − e_l)/(2b)) and the path s = (R_r φ_r + R_l φ_l)/2, integrated along the
mean heading of the step into (x, y).  R_r, R_l, b are what the robot believes: ``P`` is the
robot chain's parameter vector (:meth:`mipctl.Params.as_array` with ``wheels=True``: the
wheel-diameter ratio E_d at P[10], :func:`~mipctl._kernels.sensors.wheel_factors`), which a
calibration (:func:`mipctl.calibrate.umbmark`) corrects.

Complementary filter (the hobbyist standard)
    α_k = k (α_{k−1} + T ω_y) + (1 − k) atan2(−a_x, a_z),  k = τ/(τ + T): the gyro's
    integral high-passed, the accelerometer's tilt low-passed (time constant τ); α̇ = ω_y;
    θ̇ = cos α ω_z − sin α ω_x (the yaw rate from the body rates); v = the path increment per
    sample, low-passed (time constant τ_v).  Gyro offsets: constants calibrated at rest.

Extended Kalman filter on the complete model
    State ξ = (α, α̇, v, θ̇, φ_r, φ_l, b_x, b_y, b_z): pitch and rates, absolute wheel angles,
    gyro biases.  Prediction over one period T (explicit Euler) with the complete model
    (:func:`~mipctl._kernels.dynamics.accelerations`, ``extra = 1``) driven by the motor
    torques of the duty cycles applied over the period
    (:func:`~mipctl._kernels.motors.motor_torques`), φ̇ from
    :func:`~mipctl._kernels.sensors.wheel_angle_rates`, biases as random walks.
    Measurements: gyro = body rates + b; accelerometer = specific force at the IMU
    (:func:`~mipctl._kernels.sensors.specific_force` with the model's accelerations);
    encoders = φ − α.  The Jacobians of the model and of the measurements with respect to
    (α, α̇, v, θ̇) are central differences of those same kernels (:func:`model_jacobian`,
    step :data:`FD_H`), so no formula is typed twice; the remaining entries are the
    constant coefficients of the linear parts (φ̇, bias, encoder rows).  Covariance
    P ← F P Fᵀ + Q, F = I + T J; the eight measurements are processed one at a time (exact
    for a diagonal measurement covariance; the innovation of each is linearised at the
    prediction).

Heading: from the encoders (above), or — gyro-aided, ``E[E_HEAD]`` = 1 — the filter's yaw
rate θ̇ integrated (trapezoid): θ̇ is estimated from the gyro and the encoders together, and
over more than a few samples the gyro dominates it, so that an error of the believed track
width b (which scales the encoders' heading) no longer scales θ.

EKF filter state ``Z`` (:data:`NZ_EKF` entries): ξ at 0..8, P (row-major 9×9) at 9..89,
x, y at 90, 91, θ_0 at 92, the duty cycles applied since this sample at 93, 94 (set by the
pipeline after the controller ran), the integrated heading at 95.  Tuning vector ``E``:
indices ``E_*`` below.
"""

import numpy as np

from .dynamics import accelerations
from .motors import motor_torques
from .realism import friction_of_speeds
from .sensors import (S_RX, S_RY, S_RZ, body_rates, encoder_angles, ground_torques, specific_force,
                      wheel_angle_rates, wheel_factors, wheel_rates)

#: central-difference step of the Jacobians (rad, rad/s, m/s, rad/s)
FD_H = 1e-4
NX = 9              # EKF state size
NY = 8              # measurements per sample
# ---------------------------------------------------------------- EKF filter state Z
Z_P = 9             # covariance, 9..89
Z_PX = 90           # odometry x
Z_PY = 91           # odometry y
Z_TH0 = 92          # heading offset θ_0
Z_DR = 93           # duty applied over the coming period, right
Z_DL = 94           # ... left
Z_TH = 95           # heading integrated from the filtered yaw rate (gyro-aided heading)
NZ_EKF = 96
# ---------------------------------------------------------------- EKF tuning E
E_T = 0             # sample period T [s]
E_Q_AL = 1          # process noise density on α̈ [(rad/s²)²/Hz]
E_Q_V = 2           # ... on v̇ [(m/s²)²/Hz]
E_Q_TH = 3          # ... on θ̈ [(rad/s²)²/Hz]
E_Q_PHI = 4         # ... on φ̇ (slip) [(rad/s)²/Hz]
E_Q_B = 5           # ... on the gyro biases [(rad/s)²/s]
E_R_G = 6           # gyro variance per sample [(rad/s)²]
E_R_A = 7           # accelerometer variance per sample [(m/s²)²]
E_R_E = 8           # encoder variance [rad²]
E_S0_AL = 9         # initial std of α [rad]
E_S0_ALD = 10       # ... α̇ [rad/s]
E_S0_V = 11         # ... v [m/s]
E_S0_THD = 12       # ... θ̇ [rad/s]
E_S0_PHI = 13       # ... φ_r, φ_l [rad]
E_S0_B = 14         # ... each gyro bias [rad/s]
E_FV = 15           # wheel friction the model assumes: viscous [N m s/rad]
E_FC = 16           # ... Coulomb [N m]
E_FS = 17           # ... tanh smoothing speed [rad/s] (> 0)
E_HEAD = 18         # heading: 0 from the encoders, 1 the filtered yaw rate integrated (gyro-aided)
NE_EKF = 19
# ---------------------------------------------------------------- complementary filter
C_AL = 0            # filter state: α
C_V = 1             # v (low-passed)
C_S = 2             # path s
C_TH = 3            # heading θ
C_PX = 4            # x
C_PY = 5            # y
C_TH0 = 6           # heading offset θ_0
NZ_CF = 7
F_T = 0             # tuning: sample period T [s]
F_TAU = 1           # tilt time constant τ [s]
F_TAU_V = 2         # speed low-pass time constant τ_v [s]
F_BX = 3            # calibrated gyro offsets x, y, z [rad/s]
F_BY = 4
F_BZ = 5
NE_CF = 6


# ===================================================================== odometry
def heading(th0, e_r, e_l, al, P):
    """θ = θ_0 + (R_r φ_r − R_l φ_l)/(2b) from the wheel angles relative to the chassis
    ``e_*`` and the tilt ``al`` (φ = e + α; absolute angles with ``al`` = 0); the radii of
    :func:`~.sensors.wheel_factors` (with equal wheels the tilt cancels)."""
    kr, kl = wheel_factors(P)
    return th0 + P[5] * (kr * e_r - kl * e_l + (kr - kl) * al) / (2.0 * P[6])


def path_length(e_r, e_l, al, P):
    """s = (R_r φ_r + R_l φ_l)/2: the path of the axle midpoint from the wheel angles relative
    to the chassis ``e_*`` and the tilt (φ = e + α)."""
    kr, kl = wheel_factors(P)
    return P[5] * (0.5 * (kr * e_r + kl * e_l) + 0.5 * (kr + kl) * al)


def odometry(x, y, th_old, th_new, ds):
    """(x, y) advanced by the path increment ``ds`` along the mean heading of the step."""
    thm = 0.5 * (th_old + th_new)
    return x + ds * np.cos(thm), y + ds * np.sin(thm)


# ===================================================================== complementary filter
def cf_init(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E):
    """Filter state of the complementary filter from a guess of the state and the counts."""
    e_r, e_l = encoder_angles(cnt_r, cnt_l, S)
    s = path_length(e_r, e_l, al, P)
    th0 = th - heading(0.0, e_r, e_l, al, P)
    return [al, v, s, th, x, y, th0]


def cf_step(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, P, M, S, E):
    """One sample of the complementary filter: (Z_new, x, y, θ, α, α̇, v, θ̇).

    ``vbat`` and ``M`` are not used (same signature as :func:`ekf_step`)."""
    T = E[F_T]
    k = E[F_TAU] / (E[F_TAU] + T)
    wx = gx - E[F_BX]
    wy = gy - E[F_BY]
    wz = gz - E[F_BZ]
    al = k * (Z[C_AL] + T * wy) + (1.0 - k) * np.arctan2(-ax, az)
    e_r, e_l = encoder_angles(cnt_r, cnt_l, S)
    s = path_length(e_r, e_l, al, P)
    th = heading(Z[C_TH0], e_r, e_l, al, P)
    ds = s - Z[C_S]
    x, y = odometry(Z[C_PX], Z[C_PY], Z[C_TH], th, ds)
    v = Z[C_V] + T / (E[F_TAU_V] + T) * (ds / T - Z[C_V])
    thd = np.cos(al) * wz - np.sin(al) * wx
    return [al, v, s, th, x, y, Z[C_TH0]], x, y, th, al, wy, v, thd


# ===================================================================== EKF: model
def model_outputs(al, ald, v, thd, duty_r, duty_l, vbat, P, M, S, E):
    """What the EKF's model says at (α, α̇, v, θ̇) with the duty cycles applied:
    (α̈, v̇, θ̈, φ̇_r, φ̇_l, ω_x, ω_y, ω_z, f_x, f_y, f_z) — accelerations, wheel-angle rates,
    unbiased body rates and the specific force at the IMU.  The wheels' torque is the motors'
    plus the friction the model assumes (``E[E_FV]``, ``E[E_FC]``, ``E[E_FS]``: zero for none)."""
    w_r, w_l = wheel_rates(ald, v, thd, P)
    tau_r, tau_l = motor_torques(duty_r, duty_l, w_r, w_l, vbat, M)
    fr, fl = friction_of_speeds(w_r, w_l, E[E_FV], E[E_FC], E[E_FS])
    gr, gl = ground_torques(tau_r + fr, tau_l + fl, P)
    thdd, vd, aldd = accelerations(al, ald, v, thd, gr, gl, P, 1.0)
    pr, pl = wheel_angle_rates(v, thd, P)
    wx, wy, wz = body_rates(al, ald, thd)
    fx, fy, fz = specific_force(al, ald, v, thd, aldd, vd, thdd, S[S_RX], S[S_RY], S[S_RZ], P[7])
    return aldd, vd, thdd, pr, pl, wx, wy, wz, fx, fy, fz


def model_jacobian(al, ald, v, thd, duty_r, duty_l, vbat, P, M, S, E):
    """:func:`model_outputs` at the point (11 values) and its derivatives with respect to
    (α, α̇, v, θ̇) by central differences (11×4, row-major)."""
    f0 = model_outputs(al, ald, v, thd, duty_r, duty_l, vbat, P, M, S, E)
    pa = model_outputs(al + FD_H, ald, v, thd, duty_r, duty_l, vbat, P, M, S, E)
    ma = model_outputs(al - FD_H, ald, v, thd, duty_r, duty_l, vbat, P, M, S, E)
    pb = model_outputs(al, ald + FD_H, v, thd, duty_r, duty_l, vbat, P, M, S, E)
    mb = model_outputs(al, ald - FD_H, v, thd, duty_r, duty_l, vbat, P, M, S, E)
    pc = model_outputs(al, ald, v + FD_H, thd, duty_r, duty_l, vbat, P, M, S, E)
    mc = model_outputs(al, ald, v - FD_H, thd, duty_r, duty_l, vbat, P, M, S, E)
    pd = model_outputs(al, ald, v, thd + FD_H, duty_r, duty_l, vbat, P, M, S, E)
    md = model_outputs(al, ald, v, thd - FD_H, duty_r, duty_l, vbat, P, M, S, E)
    J = [0.0] * 44
    k = 0.5 / FD_H
    for i in range(11):
        J[4 * i] = (pa[i] - ma[i]) * k
        J[4 * i + 1] = (pb[i] - mb[i]) * k
        J[4 * i + 2] = (pc[i] - mc[i]) * k
        J[4 * i + 3] = (pd[i] - md[i]) * k
    return f0, J


# ===================================================================== EKF: linear algebra
def cov_predict(Z, F, Q):
    """F P Fᵀ + diag(Q) with P read from ``Z`` (at :data:`Z_P`); symmetric by construction."""
    FP = [0.0] * 81
    for i in range(9):
        for j in range(9):
            acc = 0.0
            for k in range(9):
                acc = acc + F[9 * i + k] * Z[Z_P + 9 * k + j]
            FP[9 * i + j] = acc
    Pn = [0.0] * 81
    for i in range(9):
        for j in range(i, 9):
            acc = 0.0
            for k in range(9):
                acc = acc + FP[9 * i + k] * F[9 * j + k]
            Pn[9 * i + j] = acc
            Pn[9 * j + i] = acc
    for i in range(9):
        Pn[10 * i] = Pn[10 * i] + Q[i]
    return Pn


def kalman_update(X, Pm, H, Y, Yh, Rv):
    """Measurement update of (X (9,), P (81,)) by the eight scalar measurements ``Y`` with
    predictions ``Yh``, rows ``H`` (8×9, row-major) and variances ``Rv``, one at a time;
    each innovation is linearised at the prediction X.  Returns (X_new, P_new)."""
    Xn = [0.0] * 9
    Pn = [0.0] * 81
    for i in range(9):
        Xn[i] = X[i]
    for i in range(81):
        Pn[i] = Pm[i]
    PH = [0.0] * 9
    for m in range(8):
        y = Y[m] - Yh[m]
        for j in range(9):
            y = y - H[9 * m + j] * (Xn[j] - X[j])
        s = Rv[m]
        for i in range(9):
            acc = 0.0
            for j in range(9):
                acc = acc + Pn[9 * i + j] * H[9 * m + j]
            PH[i] = acc
            s = s + H[9 * m + i] * acc
        for i in range(9):
            Xn[i] = Xn[i] + PH[i] * y / s
        for i in range(9):
            for j in range(9):
                Pn[9 * i + j] = Pn[9 * i + j] - PH[i] * PH[j] / s
    return Xn, Pn


# ===================================================================== EKF: init and step
def ekf_init(x, y, th, al, ald, v, thd, cnt_r, cnt_l, P, S, E):
    """EKF filter state from a guess of the state and the encoder counts at the start;
    covariance diag of the initial stds ``E[E_S0_*]``², biases 0, duty 0."""
    e_r, e_l = encoder_angles(cnt_r, cnt_l, S)
    Z = [0.0] * NZ_EKF
    Z[0] = al
    Z[1] = ald
    Z[2] = v
    Z[3] = thd
    Z[4] = e_r + al
    Z[5] = e_l + al
    s0 = [E[E_S0_AL], E[E_S0_ALD], E[E_S0_V], E[E_S0_THD], E[E_S0_PHI], E[E_S0_PHI], E[E_S0_B], E[E_S0_B],
          E[E_S0_B]]
    for i in range(9):
        Z[Z_P + 10 * i] = s0[i] * s0[i]
    Z[Z_PX] = x
    Z[Z_PY] = y
    Z[Z_TH0] = th - heading(0.0, e_r, e_l, al, P)
    Z[Z_TH] = th
    return Z


def ekf_predict(Z, vbat, P, M, S, E):
    """Prediction over one period: (X⁻ (9,), P⁻ (81,))."""
    T = E[E_T]
    f, J = model_jacobian(Z[0], Z[1], Z[2], Z[3], Z[Z_DR], Z[Z_DL], vbat, P, M, S, E)
    Xp = [Z[0] + T * Z[1], Z[1] + T * f[0], Z[2] + T * f[1], Z[3] + T * f[2], Z[4] + T * f[3],
          Z[5] + T * f[4], Z[6], Z[7], Z[8]]
    F = [0.0] * 81
    for i in range(9):
        F[10 * i] = 1.0
    F[1] = T
    for i in range(5):  # rows α̇, v, θ̇, φ_r, φ_l: outputs 0..4 of the model
        for j in range(4):
            F[9 * (i + 1) + j] = F[9 * (i + 1) + j] + T * J[4 * i + j]
    qb = E[E_Q_B] * T
    qp = E[E_Q_PHI] * T
    q = [0.0, E[E_Q_AL] * T, E[E_Q_V] * T, E[E_Q_TH] * T, qp, qp, qb, qb, qb]
    Pp = cov_predict(Z, F, q)
    return Xp, Pp


def ekf_measure(Xp, duty_r, duty_l, vbat, P, M, S, E):
    """Predicted measurements (8,) at X⁻ and their rows H (8×9, row-major)."""
    h, J = model_jacobian(Xp[0], Xp[1], Xp[2], Xp[3], duty_r, duty_l, vbat, P, M, S, E)
    Yh = [h[5] + Xp[6], h[6] + Xp[7], h[7] + Xp[8], h[8], h[9], h[10], Xp[4] - Xp[0], Xp[5] - Xp[0]]
    H = [0.0] * 72
    for i in range(6):  # gyro and accelerometer rows: model outputs 5..10
        for j in range(4):
            H[9 * i + j] = J[4 * (i + 5) + j]
    H[6] = 1.0          # gyro x: + b_x
    H[16] = 1.0         # gyro y: + b_y
    H[26] = 1.0         # gyro z: + b_z
    H[54] = -1.0        # encoder r: φ_r − α
    H[58] = 1.0
    H[63] = -1.0        # encoder l: φ_l − α
    H[68] = 1.0
    return Yh, H


def ekf_step(Z, gx, gy, gz, ax, ay, az, cnt_r, cnt_l, vbat, P, M, S, E):
    """One sample of the EKF: (Z_new, x, y, θ, α, α̇, v, θ̇).

    The duty cycles of ``Z`` (those applied since the previous sample) drive the prediction
    and the accelerometer model; ``Z_new`` carries them on until the pipeline sets the new
    ones."""
    Xp, Pp = ekf_predict(Z, vbat, P, M, S, E)
    Yh, H = ekf_measure(Xp, Z[Z_DR], Z[Z_DL], vbat, P, M, S, E)
    e_r, e_l = encoder_angles(cnt_r, cnt_l, S)
    Y = [gx, gy, gz, ax, ay, az, e_r, e_l]
    rg = E[E_R_G]
    ra = E[E_R_A]
    re = E[E_R_E]
    Rv = [rg, rg, rg, ra, ra, ra, re, re]
    Xn, Pn = kalman_update(Xp, Pp, H, Y, Yh, Rv)
    gyro = E[E_HEAD] > 0.5
    th_g = Z[Z_TH] + 0.5 * E[E_T] * (Z[3] + Xn[3])
    th_old = np.where(gyro, Z[Z_TH], heading(Z[Z_TH0], Z[4], Z[5], 0.0, P))
    th = np.where(gyro, th_g, heading(Z[Z_TH0], Xn[4], Xn[5], 0.0, P))
    kr, kl = wheel_factors(P)
    ds = 0.5 * P[5] * (kr * (Xn[4] - Z[4]) + kl * (Xn[5] - Z[5]))
    x, y = odometry(Z[Z_PX], Z[Z_PY], th_old, th, ds)
    Zn = [0.0] * NZ_EKF
    for i in range(9):
        Zn[i] = Xn[i]
    for i in range(81):
        Zn[Z_P + i] = Pn[i]
    Zn[Z_PX] = x
    Zn[Z_PY] = y
    Zn[Z_TH0] = Z[Z_TH0]
    Zn[Z_DR] = Z[Z_DR]
    Zn[Z_DL] = Z[Z_DL]
    Zn[Z_TH] = th_g
    return Zn, x, y, th, Xn[0], Xn[1], Xn[2], Xn[3]
