"""The closed loop, compiled: source of the numba build (:mod:`mipctl.engine.compiled`).

These are plain Python functions that only *call* kernels; :mod:`mipctl.engine.compiled`
compiles copies of them with their globals bound to one build: ``np`` (NumPy with scalar
selects, or the polynomial functions of :mod:`mipctl.engine.fastmath`), the compiled
kernels, and for each control law ``LAW``/``LAW_INIT``.  The step is that of :func:`mipctl.engine.numpy_loop.run_rows` (the
reference), operation for operation.

Layout: trajectories are processed in blocks of :data:`BLOCK`.  Inside a block every
quantity is a row of :data:`BLOCK` numbers (structure of arrays), and every pass below is a
loop over all the block's lanes (a short block is padded with copies of its last
trajectory) without calls or branches, which LLVM turns into SIMD code; since every lane
takes the same vector path, a trajectory's numbers do not depend on the block it shares
(chunked sweeps are bitwise reproducible).  Blocks run in parallel in :func:`run_parallel`.
A single run takes :func:`run_row` instead: the same step, fused, in registers.

Configuration vectors (built by :mod:`mipctl.engine.spec`): ``CFG`` floats and ``ICFG``
integers, indices below; ``RV`` the robot chain's (:mod:`mipctl.engine.robot`).

The robot as built (sensors, on-board pipeline, motors; the step of
:func:`mipctl.engine.numpy_loop.run_rows`) is compiled in builds of its own, with ``ROBOT``
true and the pipeline kernels of one estimator bound (``PIPE_INIT``, ``PIPE_STEP``, its state
size ``NPZ``); in every other build ``ROBOT`` is false and numba prunes those branches before
typing them, so the nominal loops are unchanged.  Per row the chain adds the auxiliary plant
states (φ_r, φ_l, i_r, i_l), the sensor state ``SS`` (14 numbers), the pipeline state (``NPZ``
numbers: a row of a (64, NPZ) array in a block, contiguous, so that both loops hand the
pipeline the same array type) and the latest estimate.
"""

from __future__ import annotations

import numpy as np  # rebound per build
from numba import prange

from .._kernels.robot import NSS

BLOCK = 64
NZ = 12
#: length of every law's parameter vector in the compiled loop (shorter ones are zero-padded)
NC = 32
#: below this many rows a Stepper (an environment) runs them fused, one after the other
ROWS_MAX = 8
#: a batch goes to the threads only from this much work (rows × steps): waking the threads costs
#: more than it saves on short calls, and much more when the machine is busy
PARALLEL_MIN_WORK = 1_000_000

# CFG (float) layout
F_DT, F_LIMIT, F_EXTRA, F_FV, F_FC, F_FS, F_CONV_POS, F_CONV_TOL, F_POSE_POS, F_POSE_ANG, F_STD = range(11)
NCFG = F_STD + 7
# ICFG (int) layout
I_NSTEPS, I_HOLD, I_NDELAY, I_CAP, I_REC_EVERY, I_RECORD, I_CONV, I_NOISE, I_FRICTION, I_IMU_HOLD, I_ENC_HOLD = range(11)
NICFG = 11
# OUT rows (per trajectory)
O_STATUS, O_TE, O_CONV, O_PEAK_A, O_PEAK_T, O_INT_T2, O_TV_R, O_TV_L, O_REACH_POSE, O_LAST_POSE = range(10)
NOUT = 10
# M rows of the block's running bookkeeping
_A, _A0, _GO, _PR, _PL, _D2 = range(6)
_NM = 6

# RV layout (filled by :func:`mipctl.engine.robot.robot_vector`): what the pipeline believes
# (parameters P 10, motor 7, sensors 22, estimator tuning 20, zero-padded), the true motor (7)
# and sensors (22), battery voltage, law selector, inductance switch
RV_PB, RV_MB, RV_SB, RV_EB, RV_MT, RV_ST, RV_VBAT, RV_LAW, RV_IND = 0, 10, 17, 39, 59, 66, 88, 89, 90
NRV = 91
NE = RV_MT - RV_EB

# bound per build (placeholders so that the plain module imports)
LAW = LAW_INIT = None
derivative = derivative_friction = saturate = state_noise = status_step = tolerance_step = None
ROBOT = False
NPZ = 1
PIPE_INIT = PIPE_STEP = robot_derivative = sensors_start = imu_read = encoders_read = None


def _ld7(A, j):
    B = BLOCK
    return (A[j], A[B + j], A[2 * B + j], A[3 * B + j], A[4 * B + j], A[5 * B + j], A[6 * B + j])


def _st7(A, j, v):
    B = BLOCK
    A[j] = v[0]
    A[B + j] = v[1]
    A[2 * B + j] = v[2]
    A[3 * B + j] = v[3]
    A[4 * B + j] = v[4]
    A[5 * B + j] = v[5]
    A[6 * B + j] = v[6]


def _ldZ(A, j):
    B = BLOCK
    return (A[j], A[B + j], A[2 * B + j], A[3 * B + j], A[4 * B + j], A[5 * B + j], A[6 * B + j],
            A[7 * B + j], A[8 * B + j], A[9 * B + j], A[10 * B + j], A[11 * B + j])


def _stZ(A, j, z):
    B = BLOCK
    A[j] = z[2]
    A[B + j] = z[3]
    A[2 * B + j] = z[4]
    A[3 * B + j] = z[5]
    A[4 * B + j] = z[6]
    A[5 * B + j] = z[7]
    A[6 * B + j] = z[8]
    A[7 * B + j] = z[9]
    A[8 * B + j] = z[10]
    A[9 * B + j] = z[11]
    A[10 * B + j] = z[12]
    A[11 * B + j] = z[13]


def _ld4(A, j):
    B = BLOCK
    return (A[j], A[B + j], A[2 * B + j], A[3 * B + j])


def _st4(A, j, v):
    B = BLOCK
    A[j] = v[0]
    A[B + j] = v[1]
    A[2 * B + j] = v[2]
    A[3 * B + j] = v[3]


def _ldSS(A, j):
    B = BLOCK
    return (A[j], A[B + j], A[2 * B + j], A[3 * B + j], A[4 * B + j], A[5 * B + j], A[6 * B + j],
            A[7 * B + j], A[8 * B + j], A[9 * B + j], A[10 * B + j], A[11 * B + j], A[12 * B + j],
            A[13 * B + j])


def _stSS(A, j, v):
    B = BLOCK
    for i in range(NSS):
        A[i * B + j] = v[i]


def _ax4(a, c, k):
    return (a[0] + c * k[0], a[1] + c * k[1], a[2] + c * k[2], a[3] + c * k[3])


def _kx7(k):
    """The plant part (7) of a robot derivative (13)."""
    return (k[0], k[1], k[2], k[3], k[4], k[5], k[6])


def _kx4(k):
    """The auxiliary part (φ_r, φ_l, i_r, i_l) of a robot derivative (13)."""
    return (k[7], k[8], k[9], k[10])


def ldC(Q, j):
    B = BLOCK
    return (Q[j], Q[B + j], Q[2 * B + j], Q[3 * B + j], Q[4 * B + j], Q[5 * B + j], Q[6 * B + j],
            Q[7 * B + j], Q[8 * B + j], Q[9 * B + j], Q[10 * B + j], Q[11 * B + j], Q[12 * B + j],
            Q[13 * B + j], Q[14 * B + j], Q[15 * B + j], Q[16 * B + j], Q[17 * B + j], Q[18 * B + j],
            Q[19 * B + j], Q[20 * B + j], Q[21 * B + j], Q[22 * B + j], Q[23 * B + j], Q[24 * B + j],
            Q[25 * B + j], Q[26 * B + j], Q[27 * B + j], Q[28 * B + j], Q[29 * B + j], Q[30 * B + j],
            Q[31 * B + j])


def _ldP(Q, j):
    B = BLOCK
    return (Q[j], Q[B + j], Q[2 * B + j], Q[3 * B + j], Q[4 * B + j], Q[5 * B + j], Q[6 * B + j],
            Q[7 * B + j], Q[8 * B + j], Q[9 * B + j])


# ------------------------------------------------------------------------------ passes
def init_pass(t, IN, QC, ZZ, nb):
    """Z of each trajectory before its first control sample."""
    for j in range(nb):
        s = _ld7(IN, j)
        z = LAW_INIT(t, s[0], s[1], s[2], s[3], s[4], s[5], s[6], ldC(QC, j))
        _stZ(ZZ, j, (0.0, 0.0) + z)


def law_pass(t, IN, QC, ZZ, CMD, limit, nb):
    """The control law on the states IN; saturated torques to CMD, Z updated."""
    B = BLOCK
    for j in range(nb):
        s = _ld7(IN, j)
        out = LAW(t, s[0], s[1], s[2], s[3], s[4], s[5], s[6], ldC(QC, j), _ldZ(ZZ, j))
        CMD[j] = saturate(out[0], limit)
        CMD[B + j] = saturate(out[1], limit)
        _stZ(ZZ, j, out)


def noise_pass(IN, S, KEYS, sample, std, nb):
    """IN = S + std · (seven standard normal draws of sample number ``sample``)."""
    m = np.uint64(sample)
    for j in range(nb):
        s = _ld7(S, j)
        n = state_noise(KEYS[j], m)
        _st7(IN, j, (s[0] + std[0] * n[0], s[1] + std[1] * n[1], s[2] + std[2] * n[2], s[3] + std[3] * n[3],
                     s[4] + std[4] * n[4], s[5] + std[5] * n[5], s[6] + std[6] * n[6]))


def deriv_pass(Y, TAU, QP, extra, KK, AC, wk, first, nb):
    """KK = f(Y, TAU); AC = KK (first stage) or AC + wk · KK."""
    B = BLOCK
    for j in range(nb):
        y = _ld7(Y, j)
        k = derivative(y[0], y[1], y[2], y[3], y[4], y[5], y[6], TAU[j], TAU[B + j], _ldP(QP, j), extra)
        _st7(KK, j, k)
        a = _ld7(AC, j)
        _st7(AC, j, k if first else (a[0] + wk * k[0], a[1] + wk * k[1], a[2] + wk * k[2], a[3] + wk * k[3],
                                     a[4] + wk * k[4], a[5] + wk * k[5], a[6] + wk * k[6]))


def deriv_friction_pass(Y, TAU, QP, extra, fv, fc, fs, KK, AC, wk, first, nb):
    """:func:`deriv_pass` with wheel friction."""
    B = BLOCK
    for j in range(nb):
        y = _ld7(Y, j)
        k = derivative_friction(y[0], y[1], y[2], y[3], y[4], y[5], y[6], TAU[j], TAU[B + j], _ldP(QP, j),
                                extra, fv, fc, fs)
        _st7(KK, j, k)
        a = _ld7(AC, j)
        _st7(AC, j, k if first else (a[0] + wk * k[0], a[1] + wk * k[1], a[2] + wk * k[2], a[3] + wk * k[3],
                                     a[4] + wk * k[4], a[5] + wk * k[5], a[6] + wk * k[6]))


def axpy_pass(Y, S, c, KK, nb):
    """Y = S + c · KK (an RK4 stage state)."""
    for j in range(nb):
        s = _ld7(S, j)
        k = _ld7(KK, j)
        _st7(Y, j, (s[0] + c * k[0], s[1] + c * k[1], s[2] + c * k[2], s[3] + c * k[3], s[4] + c * k[4],
                    s[5] + c * k[5], s[6] + c * k[6]))


def update_pass(S, AC, w, M, nb):
    """S = S + w · AC for the trajectories still running."""
    B = BLOCK
    for j in range(nb):
        s = _ld7(S, j)
        a = _ld7(AC, j)
        go = M[_GO * B + j] > 0.5
        _st7(S, j, (s[0] + w * a[0] if go else s[0], s[1] + w * a[1] if go else s[1],
                    s[2] + w * a[2] if go else s[2], s[3] + w * a[3] if go else s[3],
                    s[4] + w * a[4] if go else s[4], s[5] + w * a[5] if go else s[5],
                    s[6] + w * a[6] if go else s[6]))


def status_pass(S, TAU, G, CFG, do_conv, step, final, M, O, nb):
    """Status and metrics of the state at the step start (:func:`mipctl._kernels.metrics.status_step`)."""
    B = BLOCK
    fstep = float(step)
    first = step == 0
    cfg = (do_conv, CFG[F_CONV_POS], CFG[F_CONV_TOL], CFG[F_POSE_POS], CFG[F_POSE_ANG], CFG[F_DT])
    for j in range(nb):
        alive = M[_A * B + j] > 0.5
        m = (O[O_STATUS * B + j], O[O_TE * B + j], O[O_CONV * B + j], O[O_PEAK_A * B + j], O[O_PEAK_T * B + j],
             O[O_INT_T2 * B + j], O[O_TV_R * B + j], O[O_TV_L * B + j], M[_PR * B + j], M[_PL * B + j],
             O[O_REACH_POSE * B + j], O[O_LAST_POSE * B + j])
        r = status_step(_ld7(S, j), TAU[j], TAU[B + j], (G[j], G[B + j], G[2 * B + j]), alive, first, final, cfg,
                        fstep, m)
        go = r[0]
        M[_D2 * B + j] = r[1]
        m = r[2]
        O[O_STATUS * B + j] = m[0]
        O[O_TE * B + j] = m[1]
        O[O_CONV * B + j] = m[2]
        O[O_PEAK_A * B + j] = m[3]
        O[O_PEAK_T * B + j] = m[4]
        O[O_INT_T2 * B + j] = m[5]
        O[O_TV_R * B + j] = m[6]
        O[O_TV_L * B + j] = m[7]
        M[_PR * B + j] = m[8]
        M[_PL * B + j] = m[9]
        O[O_REACH_POSE * B + j] = m[10]
        O[O_LAST_POSE * B + j] = m[11]
        M[_A0 * B + j] = 1.0 if alive else 0.0
        M[_A * B + j] = 1.0 if go else 0.0
        M[_GO * B + j] = 1.0 if go else 0.0


def tolerance_pass(TOL2, step, M, REACH, LAST, nb):
    """First step inside / last step outside each position tolerance."""
    B = BLOCK
    fstep = float(step)
    for k in range(TOL2.shape[0]):
        tk = TOL2[k]
        for j in range(nb):
            r = tolerance_step(M[_D2 * B + j], tk, M[_A0 * B + j] > 0.5, fstep, REACH[k * B + j], LAST[k * B + j])
            REACH[k * B + j] = r[0]
            LAST[k * B + j] = r[1]


def _icfg(ICFG):
    """(n_steps, hold, n_delay, ring size, record_every, record, stop at convergence, noise, friction)."""
    return (ICFG[I_NSTEPS], ICFG[I_HOLD], ICFG[I_NDELAY], ICFG[I_CAP], ICFG[I_REC_EVERY], ICFG[I_RECORD] != 0,
            ICFG[I_CONV] != 0, ICFG[I_NOISE] != 0, ICFG[I_FRICTION] != 0)


def _cfg(CFG):
    """(dt, torque limit, extra, friction viscous, coulomb, smoothing, noise std (7))."""
    std = (CFG[F_STD], CFG[F_STD + 1], CFG[F_STD + 2], CFG[F_STD + 3], CFG[F_STD + 4], CFG[F_STD + 5],
           CFG[F_STD + 6])
    return CFG[F_DT], CFG[F_LIMIT], CFG[F_EXTRA], CFG[F_FV], CFG[F_FC], CFG[F_FS], std


# ------------------------------------------------------------------------------ robot passes
def _rderiv(y, a, dr, dl, P, RV, extra, fv, fc, fs):
    """The robot's plant derivative (13 numbers: 7 + 4 auxiliary + motor torques)."""
    return robot_derivative(y[0], y[1], y[2], y[3], y[4], y[5], y[6], a[0], a[1], a[2], a[3], dr, dl, RV[RV_VBAT], P,
                            RV[RV_MT:RV_MT + 7], extra, fv, fc, fs, RV[RV_IND])


def _sense(s, a, ss, dr, dl, P, RV, extra, fv, fc, fs, key, imu, enc, m):
    """The sensor state after this step's sensor samples (IMU sample number ``m``)."""
    if imu:
        kd = _rderiv(s, a, dr, dl, P, RV, extra, fv, fc, fs)
        ss = imu_read(ss, s[3], s[4], s[5], s[6], kd[4], kd[5], kd[6], key, np.uint64(2 * m + 1),
                      np.uint64(2 * m + 2), RV[RV_ST:RV_ST + 22], P[7])
    if enc:
        ss = encoders_read(ss, a[0], a[1], s[3], RV[RV_ST:RV_ST + 22])
    return ss


def _pipe_start(s, ss, C, RV, ZP):
    """ZP = the pipeline state at the start (from the state and the counts)."""
    z = PIPE_INIT(s[0], s[1], s[2], s[3], s[4], s[5], s[6], ss[12], ss[13], RV[RV_PB:RV_PB + 10],
                  RV[RV_SB:RV_SB + 22], RV[RV_EB:RV_EB + NE], C, RV[RV_LAW])
    for i in range(NPZ):
        ZP[i] = z[i]


def _pipe(ss, C, RV, ZP):
    """One sample of the on-board pipeline (ZP updated): (duty_r, duty_l, estimate (7))."""
    out = PIPE_STEP(ZP, ss[6], ss[7], ss[8], ss[9], ss[10], ss[11], ss[12], ss[13], RV[RV_VBAT],
                    RV[RV_PB:RV_PB + 10], RV[RV_MB:RV_MB + 7], RV[RV_SB:RV_SB + 22], RV[RV_EB:RV_EB + NE], C,
                    RV[RV_LAW])
    zn = out[0]
    for i in range(NPZ):
        ZP[i] = zn[i]
    return out[1], out[2], (out[5], out[6], out[7], out[8], out[9], out[10], out[11])


def robot_start_pass(S, A, SSB, ZPB, ESTB, QC, KB, RV, nb):
    """Auxiliary states, sensor state, pipeline state and estimate of each trajectory at the start."""
    for j in range(nb):
        s = _ld7(S, j)
        a = (s[3], s[3], 0.0, 0.0)
        _st4(A, j, a)
        ss = sensors_start(a[0], a[1], s[3], KB[j], np.uint64(0), RV[RV_ST:RV_ST + 22])
        _stSS(SSB, j, ss)
        _pipe_start(s, ss, ldC(QC, j), RV, ZPB[j])
        _st7(ESTB, j, s)


def robot_sense_pass(S, A, DPR, SSB, QP, KB, RV, extra, fv, fc, fs, imu, enc, m, nb):
    """This step's sensor samples."""
    B = BLOCK
    for j in range(nb):
        ss = _sense(_ld7(S, j), _ld4(A, j), _ldSS(SSB, j), DPR[j], DPR[B + j], _ldP(QP, j), RV, extra, fv, fc, fs,
                    KB[j], imu, enc, m)
        _stSS(SSB, j, ss)


def robot_pipe_pass(SSB, QC, RV, ZPB, CMD, ESTB, nb):
    """The on-board pipeline of each trajectory: duty cycles to CMD, estimates to ESTB."""
    B = BLOCK
    for j in range(nb):
        dr, dl, est = _pipe(_ldSS(SSB, j), ldC(QC, j), RV, ZPB[j])
        CMD[j] = dr
        CMD[B + j] = dl
        _st7(ESTB, j, est)


def robot_deriv_pass(Y, YA, DUTY, QP, RV, extra, fv, fc, fs, KK, KA, AC, ACA, TQ, wk, first, nb):
    """The robot's RK4 stage: KK, KA = f(Y, YA, DUTY); AC, ACA accumulate; TQ = motor torques."""
    B = BLOCK
    for j in range(nb):
        k = _rderiv(_ld7(Y, j), _ld4(YA, j), DUTY[j], DUTY[B + j], _ldP(QP, j), RV, extra, fv, fc, fs)
        k7 = _kx7(k)
        k4 = _kx4(k)
        _st7(KK, j, k7)
        _st4(KA, j, k4)
        TQ[j] = k[11]
        TQ[B + j] = k[12]
        if first:
            _st7(AC, j, k7)
            _st4(ACA, j, k4)
        else:
            _st7(AC, j, _ax7(_ld7(AC, j), wk, k7))
            _st4(ACA, j, _ax4(_ld4(ACA, j), wk, k4))


def axpy_aux_pass(YA, A, c, KA, nb):
    """YA = A + c · KA."""
    for j in range(nb):
        _st4(YA, j, _ax4(_ld4(A, j), c, _ld4(KA, j)))


def update_aux_pass(A, ACA, w, M, nb):
    """A = A + w · ACA for the trajectories still running."""
    B = BLOCK
    for j in range(nb):
        if M[_GO * B + j] > 0.5:
            _st4(A, j, _ax4(_ld4(A, j), w, _ld4(ACA, j)))


# ------------------------------------------------------------------------------ one row, fused
def _col7(A, j):
    return (A[0, j], A[1, j], A[2, j], A[3, j], A[4, j], A[5, j], A[6, j])


def _col10(A, j):
    return (A[0, j], A[1, j], A[2, j], A[3, j], A[4, j], A[5, j], A[6, j], A[7, j], A[8, j], A[9, j])


def _col32(A, j):
    return (A[0, j], A[1, j], A[2, j], A[3, j], A[4, j], A[5, j], A[6, j], A[7, j], A[8, j], A[9, j],
            A[10, j], A[11, j], A[12, j], A[13, j], A[14, j], A[15, j], A[16, j], A[17, j], A[18, j],
            A[19, j], A[20, j], A[21, j], A[22, j], A[23, j], A[24, j], A[25, j], A[26, j], A[27, j],
            A[28, j], A[29, j], A[30, j], A[31, j])


def _ax7(s, c, k):
    return (s[0] + c * k[0], s[1] + c * k[1], s[2] + c * k[2], s[3] + c * k[3], s[4] + c * k[4], s[5] + c * k[5],
            s[6] + c * k[6])


def _deriv(y, tr, tl, P, extra, fric, fv, fc, fs):
    """The plant's derivative at ``y`` under (tr, tl), with or without wheel friction."""
    if fric:
        return derivative_friction(y[0], y[1], y[2], y[3], y[4], y[5], y[6], tr, tl, P, extra, fv, fc, fs)
    return derivative(y[0], y[1], y[2], y[3], y[4], y[5], y[6], tr, tl, P, extra)


def _stage(t, s, c, kk, a, ka, C, Z, cont, tr, tl, P, RV, extra, fric, fv, fc, fs, limit):
    """A later RK4 stage of one row: the stage state s + c·kk, the law evaluated there in the
    continuous-time loop (else the held torque), its derivative; returns (k, k of the robot's
    auxiliary states, Z)."""
    y = _ax7(s, c, kk)
    if ROBOT:
        kr = _rderiv(y, _ax4(a, c, ka), tr, tl, P, RV, extra, fv, fc, fs)
        return _kx7(kr), _kx4(kr), Z
    cr = tr
    cl = tl
    if cont:
        out = LAW(t, y[0], y[1], y[2], y[3], y[4], y[5], y[6], C, Z)
        Z = out[2:]
        cr = saturate(out[0], limit)
        cl = saturate(out[1], limit)
    return _deriv(y, cr, cl, P, extra, fric, fv, fc, fs), ka, Z


def run_row(jj, X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, F, O, REACH, LAST, TRAJ, TTRQ, TEST):
    """Trajectory ``jj`` alone, every quantity in registers: the latency-bound single run.
    The same operations as :func:`run_block` (and :func:`mipctl.engine.numpy_loop.run_rows`)."""
    ntol = TOL2.shape[0]
    n_steps, hold, nd, cap, rec_every, record, do_conv, noise, fric = _icfg(ICFG)
    dt, limit, extra, fv, fc, fs, std = _cfg(CFG)
    cfg = (do_conv, CFG[F_CONV_POS], CFG[F_CONV_TOL], CFG[F_POSE_POS], CFG[F_POSE_ANG], dt)
    cont = hold == 0
    s = _col7(X, jj)
    C = _col32(QCg, jj)
    P = _col10(QPg, jj)
    gx = Gg[0, jj]
    gy = Gg[1, jj]
    gth = Gg[2, jj]
    key = KEYS[jj]
    re = np.full(ntol, -1.0)
    la = np.full(ntol, -1.0)
    ring = np.zeros(max(cap, 1) * 2)
    z0 = 0.0
    Z = (z0, z0, z0, z0, z0, z0, z0, z0, z0, z0, z0, z0)
    m = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, -1.0)
    tr = tl = 0.0
    h = 0.5 * dt
    w = dt / 6.0
    to_hold = 0
    sample = 0
    to_rec = 0
    alive = True
    a = (0.0, 0.0, 0.0, 0.0)   # the robot's auxiliary states (unused in the other builds)
    ka = a
    if ROBOT:
        # the robot: auxiliary states (wheel angles from α(0): zero counts), sensor state,
        # pipeline state from the initial state and counts, duty of the previous step
        imu_hold = ICFG[I_IMU_HOLD]
        enc_hold = ICFG[I_ENC_HOLD]
        a = (s[3], s[3], 0.0, 0.0)
        ss = sensors_start(a[0], a[1], s[3], key, np.uint64(0), RV[RV_ST:RV_ST + 22])
        ZP = np.zeros(NPZ)
        _pipe_start(s, ss, C, RV, ZP)
        est = s
        dpr = 0.0
        dpl = 0.0
        m_imu = 0
        to_imu = 0
        to_enc = 0
        kr = _rderiv(s, a, 0.0, 0.0, P, RV, extra, fv, fc, fs)
    for step in range(n_steps + 1):
        t = step * dt
        due = cont or to_hold == 0
        if due:
            to_hold = hold
        to_hold -= 1
        if ROBOT:   # the sensors' samples of this step (before the control sample)
            ss = _sense(s, a, ss, dpr, dpl, P, RV, extra, fv, fc, fs, key, to_imu == 0, to_enc == 0, m_imu)
            if to_imu == 0:
                m_imu += 1
                to_imu = imu_hold
            if to_enc == 0:
                to_enc = enc_hold
            to_imu -= 1
            to_enc -= 1
        # ---- stage 0 of RK4 is the control sample (when due)
        cr = tr
        cl = tl
        if ROBOT:
            if due:   # the on-board pipeline (zero duty until its first step)
                cr = 0.0
                cl = 0.0
                if step > 0:
                    cr, cl, est = _pipe(ss, C, RV, ZP)
        elif due:
            seen = s
            if noise:
                n7 = state_noise(key, np.uint64(sample))
                seen = (s[0] + std[0] * n7[0], s[1] + std[1] * n7[1], s[2] + std[2] * n7[2],
                        s[3] + std[3] * n7[3], s[4] + std[4] * n7[4], s[5] + std[5] * n7[5],
                        s[6] + std[6] * n7[6])
            if step == 0:
                Z = LAW_INIT(t, seen[0], seen[1], seen[2], seen[3], seen[4], seen[5], seen[6], C)
            out = LAW(t, seen[0], seen[1], seen[2], seen[3], seen[4], seen[5], seen[6], C, Z)
            Z = out[2:]
            cr = saturate(out[0], limit)
            cl = saturate(out[1], limit)
        if due and nd > 0:
            slot = (sample % cap) * 2
            ring[slot] = cr
            ring[slot + 1] = cl
        elif due:
            tr = cr
            tl = cl
        if due:
            sample += 1
        if nd > 0:
            if step >= nd:
                slot = (((step - nd) // hold) % cap) * 2
                tr = ring[slot]
                tl = ring[slot + 1]
            else:
                tr = 0.0
                tl = 0.0
        qr = tr
        ql = tl
        if ROBOT:   # the motor torques at the step start (and the stage-0 derivative)
            kr = _rderiv(s, a, tr, tl, P, RV, extra, fv, fc, fs)
            qr = kr[11]
            ql = kr[12]
        # ---- record, status, metrics of the state at the step start
        if record and to_rec == 0:
            r = step // rec_every
            for i in range(7):
                TRAJ[jj, r, i] = s[i]
            TTRQ[jj, r, 0] = qr
            TTRQ[jj, r, 1] = ql
            if ROBOT:
                for i in range(7):
                    TEST[jj, r, i] = est[i]
            to_rec = rec_every
        to_rec -= 1
        fstep = float(step)
        res = status_step(s, qr, ql, (gx, gy, gth), alive, step == 0, step == n_steps, cfg, fstep, m)
        go = res[0]
        d2 = res[1]
        m = res[2]
        for k in range(ntol):
            rk = tolerance_step(d2, TOL2[k], alive, fstep, re[k], la[k])
            re[k] = rk[0]
            la[k] = rk[1]
        alive = go
        if not go:
            break
        # ---- RK4, its four stages written out (straight-line code LLVM schedules as one)
        if ROBOT:
            k1 = _kx7(kr)
            ka1 = _kx4(kr)
        else:
            k1 = _deriv(s, tr, tl, P, extra, fric, fv, fc, fs)
            ka1 = ka
        k2, ka2, Z = _stage(t + h, s, h, k1, a, ka1, C, Z, cont, tr, tl, P, RV, extra, fric, fv, fc, fs, limit)
        k3, ka3, Z = _stage(t + h, s, h, k2, a, ka2, C, Z, cont, tr, tl, P, RV, extra, fric, fv, fc, fs, limit)
        k4, ka4, Z = _stage(t + dt, s, dt, k3, a, ka3, C, Z, cont, tr, tl, P, RV, extra, fric, fv, fc, fs, limit)
        s = _ax7(s, w, _ax7(_ax7(_ax7(k1, 2.0, k2), 2.0, k3), 1.0, k4))
        if ROBOT:
            a = _ax4(a, w, _ax4(_ax4(_ax4(ka1, 2.0, ka2), 2.0, ka3), 1.0, ka4))
            dpr = tr
            dpl = tl
    for i in range(7):
        F[i, jj] = s[i]
    for i in range(8):
        O[i, jj] = m[i]
    O[O_REACH_POSE, jj] = m[10]
    O[O_LAST_POSE, jj] = m[11]
    for k in range(ntol):
        REACH[k, jj] = re[k]
        LAST[k, jj] = la[k]


# ------------------------------------------------------------------------------ one block
def run_block(g0, nb, X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, F, O, REACH, LAST, TRAJ, TTRQ, TEST):
    """Trajectories g0 .. g0+nb-1: the closed loop of :mod:`mipctl.engine.numpy_loop`."""
    B = BLOCK
    ntol = TOL2.shape[0]
    n_steps, hold, nd, cap, rec_every, record, do_conv, noise, fric = _icfg(ICFG)
    dt, limit, extra, fv, fc, fs, std = _cfg(CFG)
    cont = hold == 0
    S = np.zeros(7 * B)
    Y = np.zeros(7 * B)
    KK = np.zeros(7 * B)
    AC = np.zeros(7 * B)
    TAU = np.zeros(2 * B)
    CMD = np.zeros(2 * B)
    ZZ = np.zeros(NZ * B)
    QC = np.zeros(NC * B)
    QP = np.zeros(10 * B)
    G = np.zeros(3 * B)
    KB = np.zeros(B, dtype=np.uint64)
    M = np.zeros(_NM * B)
    OB = np.zeros(NOUT * B)
    RE = np.full(ntol * B, -1.0)
    LA = np.full(ntol * B, -1.0)
    RING = np.zeros(max(cap, 1) * 2 * B)
    for j in range(B):
        jj = g0 + min(j, nb - 1)   # a short block is padded with copies of its last trajectory
        for i in range(7):
            S[i * B + j] = X[i, jj]
        for i in range(NC):
            QC[i * B + j] = QCg[i, jj]
        for i in range(10):
            QP[i * B + j] = QPg[i, jj]
        for i in range(3):
            G[i * B + j] = Gg[i, jj]
        KB[j] = KEYS[jj]
        M[_A * B + j] = 1.0
        OB[O_REACH_POSE * B + j] = -1.0
        OB[O_LAST_POSE * B + j] = -1.0
    if ROBOT:
        imu_hold = ICFG[I_IMU_HOLD]
        enc_hold = ICFG[I_ENC_HOLD]
        A = np.zeros(4 * B)
        YA = np.zeros(4 * B)
        KA = np.zeros(4 * B)
        ACA = np.zeros(4 * B)
        SSB = np.zeros(NSS * B)
        ZPB = np.zeros((B, NPZ))
        ESTB = np.zeros(7 * B)
        DPR = np.zeros(2 * B)
        TQ = np.zeros(2 * B)
        robot_start_pass(S, A, SSB, ZPB, ESTB, QC, KB, RV, B)
        m_imu = 0
        to_imu = 0
        to_enc = 0
    h = 0.5 * dt
    w = dt / 6.0
    to_hold = 0
    sample = 0
    to_rec = 0
    for step in range(n_steps + 1):
        t = step * dt
        if ROBOT:   # ---- the sensors' samples of this step
            if to_imu == 0 or to_enc == 0:
                robot_sense_pass(S, A, DPR, SSB, QP, KB, RV, extra, fv, fc, fs, to_imu == 0, to_enc == 0, m_imu, B)
            if to_imu == 0:
                m_imu += 1
                to_imu = imu_hold
            if to_enc == 0:
                to_enc = enc_hold
            to_imu -= 1
            to_enc -= 1
        # ---- the control sample: the law on the state seen (with noise), saturated
        # (no array variable is reassigned in this loop: each reassignment costs atomic
        # reference-count updates)
        due = cont or to_hold == 0
        if due:
            if ROBOT:   # the on-board pipeline (zero duty until its first step)
                if step > 0:
                    robot_pipe_pass(SSB, QC, RV, ZPB, CMD, ESTB, B)
                else:
                    for j in range(2 * B):
                        CMD[j] = 0.0
            elif noise:
                noise_pass(Y, S, KB, sample, std, B)
                if step == 0:
                    init_pass(t, Y, QC, ZZ, B)
                law_pass(t, Y, QC, ZZ, CMD, limit, B)
            else:
                if step == 0:
                    init_pass(t, S, QC, ZZ, B)
                law_pass(t, S, QC, ZZ, CMD, limit, B)
            if nd > 0:
                slot = (sample % cap) * 2 * B
                for j in range(B):
                    RING[slot + j] = CMD[j]
                    RING[slot + B + j] = CMD[B + j]
            else:
                for j in range(B):
                    TAU[j] = CMD[j]
                    TAU[B + j] = CMD[B + j]
            sample += 1
            to_hold = hold
        to_hold -= 1
        if nd > 0:  # the command of the latest sample due by now (zero before the first)
            if step >= nd:
                slot = (((step - nd) // hold) % cap) * 2 * B
                for j in range(B):
                    TAU[j] = RING[slot + j]
                    TAU[B + j] = RING[slot + B + j]
            else:
                for j in range(B):
                    TAU[j] = 0.0
                    TAU[B + j] = 0.0
        if ROBOT:   # stage 0 of RK4 under the duty applied: the motor torques at the step start
            robot_deriv_pass(S, A, TAU, QP, RV, extra, fv, fc, fs, KK, KA, AC, ACA, TQ, 1.0, True, B)
        # ---- record, status, metrics of the state at the step start
        if record and to_rec == 0:
            r = step // rec_every
            for j in range(nb):
                if M[_A * B + j] > 0.5:
                    for i in range(7):
                        TRAJ[g0 + j, r, i] = S[i * B + j]
                    if ROBOT:
                        TTRQ[g0 + j, r, 0] = TQ[j]
                        TTRQ[g0 + j, r, 1] = TQ[B + j]
                        for i in range(7):
                            TEST[g0 + j, r, i] = ESTB[i * B + j]
                    else:
                        TTRQ[g0 + j, r, 0] = TAU[j]
                        TTRQ[g0 + j, r, 1] = TAU[B + j]
            to_rec = rec_every
        to_rec -= 1
        if ROBOT:
            status_pass(S, TQ, G, CFG, do_conv, step, step == n_steps, M, OB, B)
        else:
            status_pass(S, TAU, G, CFG, do_conv, step, step == n_steps, M, OB, B)
        tolerance_pass(TOL2, step, M, RE, LA, B)
        running = False
        for j in range(nb):
            running = running or M[_GO * B + j] > 0.5
        if not running:
            break
        if ROBOT:   # ---- RK4 of the plant and the auxiliary states under the held duty
            for stg in range(1, 4):
                c = dt if stg == 3 else h
                wk = 1.0 if stg == 3 else 2.0
                axpy_pass(Y, S, c, KK, B)
                axpy_aux_pass(YA, A, c, KA, B)
                robot_deriv_pass(Y, YA, TAU, QP, RV, extra, fv, fc, fs, KK, KA, AC, ACA, TQ, wk, False, B)
            update_pass(S, AC, w, M, B)
            update_aux_pass(A, ACA, w, M, B)
            for j in range(2 * B):
                DPR[j] = TAU[j]
            continue
        # ---- RK4; in the continuous-time loop the law is evaluated at every stage
        if fric:
            deriv_friction_pass(S, TAU, QP, extra, fv, fc, fs, KK, AC, 1.0, True, B)
        else:
            deriv_pass(S, TAU, QP, extra, KK, AC, 1.0, True, B)
        for stg in range(1, 4):
            c = dt if stg == 3 else h
            wk = 1.0 if stg == 3 else 2.0
            axpy_pass(Y, S, c, KK, B)
            if cont:
                law_pass(t + c, Y, QC, ZZ, CMD, limit, B)
                if fric:
                    deriv_friction_pass(Y, CMD, QP, extra, fv, fc, fs, KK, AC, wk, False, B)
                else:
                    deriv_pass(Y, CMD, QP, extra, KK, AC, wk, False, B)
            elif fric:
                deriv_friction_pass(Y, TAU, QP, extra, fv, fc, fs, KK, AC, wk, False, B)
            else:
                deriv_pass(Y, TAU, QP, extra, KK, AC, wk, False, B)
        update_pass(S, AC, w, M, B)
    for j in range(nb):
        gj = g0 + j
        for i in range(7):
            F[i, gj] = S[i * B + j]
        for i in range(NOUT):
            O[i, gj] = OB[i * B + j]
        for k in range(ntol):
            REACH[k, gj] = RE[k * B + j]
            LAST[k, gj] = LA[k * B + j]


def run_rows(X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, F, O, REACH, LAST, TRAJ, TTRQ, TEST):
    """All trajectories one by one, fused (single runs and very small batches)."""
    for jj in range(X.shape[1]):
        run_row(jj, X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, F, O, REACH, LAST, TRAJ, TTRQ, TEST)


def run_serial(X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, F, O, REACH, LAST, TRAJ, TTRQ, TEST):
    """All trajectories, block after block (SIMD within a block)."""
    N = X.shape[1]
    for b in range((N + BLOCK - 1) // BLOCK):
        g0 = b * BLOCK
        run_block(g0, min(BLOCK, N - g0), X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, F, O, REACH, LAST, TRAJ, TTRQ,
                  TEST)


def run_parallel(X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, F, O, REACH, LAST, TRAJ, TTRQ, TEST):
    """All trajectories, blocks in parallel (numba threads)."""
    N = X.shape[1]
    for b in prange((N + BLOCK - 1) // BLOCK):
        g0 = b * BLOCK
        run_block(g0, min(BLOCK, N - g0), X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, F, O, REACH, LAST, TRAJ, TTRQ,
                  TEST)
