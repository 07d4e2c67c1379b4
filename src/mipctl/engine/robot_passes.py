"""The robot chain's parts of the compiled loop (sensors, on-board pipeline, motors and the
auxiliary plant states φ_r, φ_l, i_r, i_l): per-row helpers and block passes, compiled in the
robot builds only (:mod:`mipctl.engine.compiled`)."""

from __future__ import annotations

import numpy as np  # BuildKernels.np of the build (mipctl.engine.bound)

from .._kernels.estimators import Z_PX, Z_PY, Z_TH, Z_TH0
from .._kernels.fix import FIX_BASE, FS_N, FS_TC, FS_TH, FS_X, FS_Y, NFS, NFZ
from .bound import (NPZ, PIPE_INIT, PIPE_STEP, encoders_read, fix_capture, fix_deliver, fix_init, fix_start,
                    fix_update, imu_read, pipeline_pose, robot_derivative, sensors_start)
from .layout import (
    BLOCK, M_GO, NE, NFV, NIP, NPR, NQ, NSF, NW, Q_ST, RV_EB, RV_FBURST, RV_FHOLD, RV_FV, RV_IND, RV_IP, RV_LAW, RV_MB,
    RV_MT, RV_PB, RV_SB, RV_SF, RV_ST, RV_VBAT, RV_W, ax4, ax7, kx4, kx7, ld4, ld7, ldC, ldPR, ldSS, st4, st7, stSS)


def rderiv(y, a, dr, dl, P, RV, extra, fv, fc, fs):
    """The robot's plant derivative (14 numbers: 7 + 4 auxiliary + motor torques + the battery's voltage)."""
    return robot_derivative(y[0], y[1], y[2], y[3], y[4], y[5], y[6], a[0], a[1], a[2], a[3], dr, dl, RV[RV_VBAT], P,
                            RV[RV_MT:RV_MT + 7], RV[RV_IP:RV_IP + NIP], extra, fv, fc, fs, RV[RV_IND])


def sense(s, a, ss, dr, dl, P, RV, extra, fv, fc, fs, key, imu, enc, m):
    """The sensor state after this step's sensor samples (IMU sample number ``m``)."""
    if imu:
        kd = rderiv(s, a, dr, dl, P, RV, extra, fv, fc, fs)
        ss = imu_read(ss, s[3], s[4], s[5], s[6], kd[4], kd[5], kd[6], kd[13], key, np.uint64(2 * m + 1),
                      np.uint64(2 * m + 2), RV[RV_ST:RV_ST + 22], RV[RV_IP:RV_IP + NIP], P[7])
    if enc:
        ss = encoders_read(ss, a[0], a[1], s[3], RV[RV_ST:RV_ST + 22], RV[RV_IP:RV_IP + NIP])
    return ss


def pipe_start(s, ss, C, RV, ZP):
    """ZP = the pipeline state at the start (from the state and the counts)."""
    z = PIPE_INIT(s[0], s[1], s[2], s[3], s[4], s[5], s[6], ss[12], ss[13], ss[14], ss[15], ss[16], ss[20], ss[21],
                  RV[RV_PB:RV_PB + NPR], RV[RV_SB:RV_SB + 22], RV[RV_EB:RV_EB + NE], RV[RV_SF:RV_SF + NSF], C,
                  RV[RV_W:RV_W + NW], RV[RV_LAW])
    for i in range(NPZ):
        ZP[i] = z[i]


def pipe(ss, C, RV, ZP):
    """One sample of the on-board pipeline (ZP updated; no overrun in simulation): (duty_r,
    duty_l, estimate (7), the safety machine's state)."""
    out = PIPE_STEP(ZP, ss[6], ss[7], ss[8], ss[9], ss[10], ss[11], ss[12], ss[13], ss[17], 0.0,
                    RV[RV_PB:RV_PB + NPR], RV[RV_MB:RV_MB + 7], RV[RV_SB:RV_SB + 22], RV[RV_EB:RV_EB + NE],
                    RV[RV_SF:RV_SF + NSF], C, RV[RV_W:RV_W + NW], RV[RV_LAW])
    zn = out[0]
    for i in range(NPZ):
        ZP[i] = zn[i]
    return out[1], out[2], (out[5], out[6], out[7], out[8], out[9], out[10], out[11]), out[12]


def sensor_clocks(to_imu, to_enc, m_imu, imu_hold, enc_hold):
    """The sensors' step counters after this step's samples: (steps to the next IMU sample,
    steps to the next encoder sample, number of IMU samples taken)."""
    if to_imu == 0:
        m_imu += 1
        to_imu = imu_hold
    if to_enc == 0:
        to_enc = enc_hold
    return to_imu - 1, to_enc - 1, m_imu


def robot_start_pass(S, A, SSB, ZPB, ESTB, SAFB, QC, KB, RV, nb):
    """Auxiliary states, sensor state, pipeline state, estimate and safety state of each
    trajectory at the start."""
    for j in range(nb):
        s = ld7(S, j)
        a = (s[3], s[3], 0.0, 0.0)
        st4(A, j, a)
        ss = sensors_start(a[0], a[1], s[3], KB[j], np.uint64(0), RV[RV_ST:RV_ST + 22], RV[RV_IP:RV_IP + NIP],
                           RV[RV_VBAT], RV[RV_PB + 7])
        stSS(SSB, j, ss)
        pipe_start(s, ss, ldC(QC, j), RV, ZPB[j])
        st7(ESTB, j, s)
        SAFB[j] = ZPB[j, NPZ - NQ + Q_ST]


def robot_sense_pass(S, A, DPR, SSB, QP, KB, RV, extra, fv, fc, fs, imu, enc, m, nb):
    """This step's sensor samples."""
    B = BLOCK
    for j in range(nb):
        ss = sense(ld7(S, j), ld4(A, j), ldSS(SSB, j), DPR[j], DPR[B + j], ldPR(QP, j), RV, extra, fv, fc, fs,
                    KB[j], imu, enc, m)
        stSS(SSB, j, ss)


def robot_pipe_pass(SSB, QC, RV, ZPB, CMD, ESTB, SAFB, nb):
    """The on-board pipeline of each trajectory: duty cycles to CMD, estimates to ESTB, the
    safety machine's state to SAFB."""
    B = BLOCK
    for j in range(nb):
        dr, dl, est, sf = pipe(ldSS(SSB, j), ldC(QC, j), RV, ZPB[j])
        CMD[j] = dr
        CMD[B + j] = dl
        st7(ESTB, j, est)
        SAFB[j] = sf


def robot_deriv_pass(Y, YA, DUTY, QP, RV, extra, fv, fc, fs, KK, KA, AC, ACA, TQ, wk, first, nb):
    """The robot's RK4 stage: KK, KA = f(Y, YA, DUTY); AC, ACA accumulate; TQ = motor torques."""
    B = BLOCK
    for j in range(nb):
        k = rderiv(ld7(Y, j), ld4(YA, j), DUTY[j], DUTY[B + j], ldPR(QP, j), RV, extra, fv, fc, fs)
        k7 = kx7(k)
        k4 = kx4(k)
        st7(KK, j, k7)
        st4(KA, j, k4)
        TQ[j] = k[11]
        TQ[B + j] = k[12]
        if first:
            st7(AC, j, k7)
            st4(ACA, j, k4)
        else:
            st7(AC, j, ax7(ld7(AC, j), wk, k7))
            st4(ACA, j, ax4(ld4(ACA, j), wk, k4))


def axpy_aux_pass(YA, A, c, KA, nb):
    """YA = A + c · KA."""
    for j in range(nb):
        st4(YA, j, ax4(ld4(A, j), c, ld4(KA, j)))


def update_aux_pass(A, ACA, w, M, nb):
    """A = A + w · ACA for the trajectories still running."""
    B = BLOCK
    for j in range(nb):
        if M[M_GO * B + j] > 0.5:
            st4(A, j, ax4(ld4(A, j), w, ld4(ACA, j)))


def fix_begin(s, ZP, RV, FS, FZ):
    """FS, FZ = the position fix's state and its pose filter's at the start."""
    f = fix_start(s[0], s[1], s[2])
    for i in range(NFS):
        FS[i] = f[i]
    p = pipeline_pose(ZP, RV[RV_PB:RV_PB + NPR], RV[RV_EB:RV_EB + NE])
    z = fix_init(p[0], p[1], p[2], RV[RV_FV:RV_FV + NFV])
    for i in range(NFZ):
        FZ[i] = z[i]


def fix_sample(s, key, step, dt, RV, FS):
    """FS = the position fix's state after this step's sample (every ``RV_FHOLD`` steps) and delivery."""
    hold = int(RV[RV_FHOLD])
    if step % hold == 0:
        m = step // hold
        c = fix_capture(FS, step * dt, s[0], s[1], s[2], key, FIX_BASE + np.uint64(m),
                        FIX_BASE + np.uint64(m // int(RV[RV_FBURST])), RV[RV_FV:RV_FV + NFV])
        for i in range(NFS):
            FS[i] = c[i]
    f = fix_deliver(FS, step * dt, dt)
    for i in range(NFS):
        FS[i] = f[i]


def fix_pipe(ZP, FZ, FS, RV):
    """The pose filter after a sample of the pipeline: ZP's pose corrected, FZ updated."""
    out = fix_update(ZP, FZ, FS[FS_X], FS[FS_Y], FS[FS_TH], FS[FS_TC], FS[FS_N], RV[RV_PB:RV_PB + NPR],
                     RV[RV_EB:RV_EB + NE], RV[RV_FV:RV_FV + NFV])
    ZP[Z_PX] = out[0]
    ZP[Z_PY] = out[1]
    ZP[Z_TH0] = out[2]
    ZP[Z_TH] = out[3]
    z = out[4]
    for i in range(NFZ):
        FZ[i] = z[i]


def robot_fix_start_pass(S, ZPB, FSB, FZB, RV, nb):
    """The position fix's and its pose filter's state of each trajectory at the start."""
    for j in range(nb):
        fix_begin(ld7(S, j), ZPB[j], RV, FSB[j], FZB[j])


def robot_fix_pass(S, FSB, KB, step, dt, RV, nb):
    """This step's position fix sample and delivery."""
    for j in range(nb):
        fix_sample(ld7(S, j), KB[j], step, dt, RV, FSB[j])


def robot_fix_pipe_pass(ZPB, FZB, FSB, RV, nb):
    """The pose filter of each trajectory after its pipeline's sample."""
    for j in range(nb):
        fix_pipe(ZPB[j], FZB[j], FSB[j], RV)
