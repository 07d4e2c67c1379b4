"""One trajectory alone, every quantity in registers (:func:`run_row`): the latency-bound
single run, the same step as :func:`mipctl.engine.block.run_block` and
:func:`mipctl.engine.numpy_loop.run_rows`, with the four RK4 stages written out."""

from __future__ import annotations

import numpy as np  # BuildKernels.np of the build (mipctl.engine.bound)

from .bound import (
    EVENTS, LAW, LAW_INIT, NPZ, ROBOT, derivative, derivative_friction, saturate, sensors_start, state_noise,
    status_step, tolerance_step)
from .layout import (
    EV_NEVER, EV_STEP, F_AWAY_D2, F_AWAY_V, F_CONV_POS, F_CONV_TOL, F_POSE_ANG, F_POSE_POS, I_ENC_HOLD, I_IMU_HOLD,
    NIP, NQ, O_DIS_K, O_DIS_WHY, O_LAST_POSE, O_REACH_POSE, Q_KD, Q_ST, Q_WHY, RV_IP, RV_PB, RV_ST, RV_VBAT, ax4, ax7,
    col10,
    col11, colC, col7, kx4, kx7, unpack_cfg, unpack_icfg)
from .passes import row_event
from .._kernels.fix import NFS, NFZ
from .layout import RV_FON
from .robot_passes import fix_begin, fix_pipe, fix_sample, pipe, pipe_start, rderiv, sense, sensor_clocks


def deriv(y, tr, tl, P, extra, fric, fv, fc, fs):
    """The plant's derivative at ``y`` under (tr, tl), with or without wheel friction."""
    if fric:
        return derivative_friction(y[0], y[1], y[2], y[3], y[4], y[5], y[6], tr, tl, P, extra, fv, fc, fs)
    return derivative(y[0], y[1], y[2], y[3], y[4], y[5], y[6], tr, tl, P, extra)


def row_stage(t, s, c, kk, a, ka, C, Z, law, tr, tl, P, RV, extra, fric, fv, fc, fs, limit):
    """A later RK4 stage of one row: the stage state s + c·kk, the law evaluated there when
    ``law`` (the continuous-time loop; else the held torque), its derivative; returns (k, k of
    the robot's auxiliary states, Z)."""
    y = ax7(s, c, kk)
    if ROBOT:
        kr = rderiv(y, ax4(a, c, ka), tr, tl, P, RV, extra, fv, fc, fs)
        return kx7(kr), kx4(kr), Z
    cr = tr
    cl = tl
    if law:
        out = LAW(t, y[0], y[1], y[2], y[3], y[4], y[5], y[6], C, Z)
        Z = out[2:]
        cr = saturate(out[0], limit)
        cl = saturate(out[1], limit)
    return deriv(y, cr, cl, P, extra, fric, fv, fc, fs), ka, Z


def row_later_stages(t, s, h, dt, k1, a, ka1, C, Z, law, tr, tl, P, RV, extra, fric, fv, fc, fs, limit):
    """RK4 stages 2-4 of one row after stage 1's derivative ``k1``: the weighted sums
    k1 + 2 k2 + 2 k3 + k4 of the plant and of the robot's auxiliary states, and Z."""
    k2, ka2, Z = row_stage(t + h, s, h, k1, a, ka1, C, Z, law, tr, tl, P, RV, extra, fric, fv, fc, fs, limit)
    k3, ka3, Z = row_stage(t + h, s, h, k2, a, ka2, C, Z, law, tr, tl, P, RV, extra, fric, fv, fc, fs, limit)
    k4, ka4, Z = row_stage(t + dt, s, dt, k3, a, ka3, C, Z, law, tr, tl, P, RV, extra, fric, fv, fc, fs, limit)
    return ax7(ax7(ax7(k1, 2.0, k2), 2.0, k3), 1.0, k4), ax4(ax4(ax4(ka1, 2.0, ka2), 2.0, ka3), 1.0, ka4), Z


def run_row(jj, X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, EV, F, O, REACH, LAST, TRAJ, TTRQ, TEST):
    """Trajectory ``jj`` alone, every quantity in registers: the latency-bound single run.
    The same operations as :func:`run_block` (and :func:`mipctl.engine.numpy_loop.run_rows`)."""
    ntol = TOL2.shape[0]
    n_steps, hold, nd, cap, rec_every, record, do_conv, noise, fric = unpack_icfg(ICFG)
    dt, limit, extra, fv, fc, fs, std = unpack_cfg(CFG)
    cfg = (do_conv, CFG[F_CONV_POS], CFG[F_CONV_TOL], CFG[F_POSE_POS], CFG[F_POSE_ANG], dt, CFG[F_AWAY_D2],
           CFG[F_AWAY_V])
    cont = hold == 0
    s = col7(X, jj)
    C = colC(QCg, jj)
    if ROBOT:
        P = col11(QPg, jj)    # (with the wheel-diameter ratio)
    else:
        P = col10(QPg, jj)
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
    rec_row = 0
    alive = True
    if EVENTS:   # the row's events: its next entry, and that entry's step (EV_NEVER: none left)
        ke = 0
        nxt = int(EV[jj, 0, EV_STEP]) if EV.shape[1] > 0 else EV_NEVER
    a = (0.0, 0.0, 0.0, 0.0)   # the robot's auxiliary states (unused in the other builds)
    ka = a
    if ROBOT:
        # the robot: auxiliary states (wheel angles from α(0): zero counts), sensor state,
        # pipeline state from the initial state and counts, duty of the previous step
        imu_hold = ICFG[I_IMU_HOLD]
        enc_hold = ICFG[I_ENC_HOLD]
        a = (s[3], s[3], 0.0, 0.0)
        ss = sensors_start(a[0], a[1], s[3], key, np.uint64(0), RV[RV_ST:RV_ST + 22], RV[RV_IP:RV_IP + NIP],
                           RV[RV_VBAT], RV[RV_PB + 7])
        ZP = np.zeros(NPZ)
        pipe_start(s, ss, C, RV, ZP)
        est = s
        saf = ZP[NPZ - NQ + Q_ST]
        fon = RV[RV_FON] > 0.5   # the position fix: its state and its pose filter's
        FSr = np.zeros(NFS)
        FZr = np.zeros(NFZ)
        if fon:
            fix_begin(s, ZP, RV, FSr, FZr)
        dpr = 0.0
        dpl = 0.0
        m_imu = 0
        to_imu = 0
        to_enc = 0
        kr = rderiv(s, a, 0.0, 0.0, P, RV, extra, fv, fc, fs)
    for step in range(n_steps + 1):
        t = step * dt
        if EVENTS:   # ---- the events of this step, before anything else (pruned from loops without)
            if step == nxt:
                s, g, changed = row_event(ke, s, (gx, gy, gth), jj, EV, QCg, P)
                gx = g[0]
                gy = g[1]
                gth = g[2]
                if changed:
                    C = colC(QCg, jj)
                ke += 1
                nxt = int(EV[jj, ke, EV_STEP])
        due = cont or to_hold == 0
        if due:
            to_hold = hold
        to_hold -= 1
        if ROBOT:   # the sensors' samples of this step (before the control sample)
            ss = sense(s, a, ss, dpr, dpl, P, RV, extra, fv, fc, fs, key, to_imu == 0, to_enc == 0, m_imu)
            to_imu, to_enc, m_imu = sensor_clocks(to_imu, to_enc, m_imu, imu_hold, enc_hold)
            if fon:
                fix_sample(s, key, step, dt, RV, FSr)
        # ---- stage 0 of RK4 is the control sample (when due)
        cr = tr
        cl = tl
        if ROBOT:
            if due:   # the on-board pipeline (zero duty until its first step)
                cr = 0.0
                cl = 0.0
                if step > 0:
                    cr, cl, est, saf = pipe(ss, C, RV, ZP)
                    if fon:
                        fix_pipe(ZP, FZr, FSr, RV)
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
            kr = rderiv(s, a, tr, tl, P, RV, extra, fv, fc, fs)
            qr = kr[11]
            ql = kr[12]
        # ---- record, status, metrics of the state at the step start
        if record and to_rec == 0:
            r = rec_row          # = step // rec_every, without an integer division a step
            rec_row += 1
            for i in range(7):
                TRAJ[jj, r, i] = s[i]
            TTRQ[jj, r, 0] = qr
            TTRQ[jj, r, 1] = ql
            if ROBOT:
                for i in range(7):
                    TEST[jj, r, i] = est[i]
                TEST[jj, r, 7] = tr
                TEST[jj, r, 8] = tl
                TEST[jj, r, 9] = saf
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
            k1 = kx7(kr)
            ka1 = kx4(kr)
        else:
            k1 = deriv(s, tr, tl, P, extra, fric, fv, fc, fs)
            ka1 = ka
        # stages 2-4 once with the law and once without (the branch on ``cont`` outside them), so
        # that within a stage the law's code dominates the model's and LLVM computes what they
        # share (sin α, cos α, ...) once
        if cont:
            acc, acca, Z = row_later_stages(t, s, h, dt, k1, a, ka1, C, Z, True, tr, tl, P, RV, extra, fric, fv, fc,
                                            fs, limit)
        else:
            acc, acca, Z = row_later_stages(t, s, h, dt, k1, a, ka1, C, Z, False, tr, tl, P, RV, extra, fric, fv, fc,
                                            fs, limit)
        s = ax7(s, w, acc)
        if ROBOT:
            a = ax4(a, w, acca)
            dpr = tr
            dpl = tl
    for i in range(7):
        F[i, jj] = s[i]
    for i in range(8):
        O[i, jj] = m[i]
    O[O_REACH_POSE, jj] = m[10]
    O[O_LAST_POSE, jj] = m[11]
    O[O_DIS_K, jj] = -1.0
    O[O_DIS_WHY, jj] = 0.0
    if ROBOT:   # the safety machine's last disarm (the end of the pipeline state)
        O[O_DIS_K, jj] = ZP[NPZ - NQ + Q_KD]
        O[O_DIS_WHY, jj] = ZP[NPZ - NQ + Q_WHY]
    for k in range(ntol):
        REACH[k, jj] = re[k]
        LAST[k, jj] = la[k]
