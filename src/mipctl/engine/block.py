"""The closed loop, compiled: source of the numba build (:mod:`mipctl.engine.compiled`).

These are plain Python functions that only *call* kernels, by the names of
:mod:`mipctl.engine.bound`; :func:`mipctl.engine.compiled.bind_loop` compiles copies of them
with those names bound to one build (:class:`~mipctl.engine.bound.BuildKernels`: ``np`` NumPy
with scalar selects or the polynomial functions of :mod:`mipctl.engine.fastmath`, the compiled
kernels, ``LAW``/``LAW_INIT`` of one control law).  The step is that of
:func:`mipctl.engine.numpy_loop.run_rows` (the reference), operation for operation.

The loop's modules, read top to bottom: :mod:`~mipctl.engine.layout` (the configuration
vectors, the outputs, the block's structure of arrays and its load/store helpers),
:mod:`~mipctl.engine.passes` (the nominal block passes), :mod:`~mipctl.engine.robot_passes`
(the robot chain's), :mod:`~mipctl.engine.row` (one trajectory, fused) and this module (one
block, and the three drivers compiled for every law).

Trajectories are processed in blocks of :data:`~mipctl.engine.layout.BLOCK`.  Inside a block
every quantity is a row of ``BLOCK`` numbers (structure of arrays), and every pass is a loop
over all the block's lanes (a short block is padded with copies of its last trajectory)
without calls or branches, which LLVM turns into SIMD code; since every lane takes the same
vector path, a trajectory's numbers do not depend on the block it shares (chunked sweeps are
bitwise reproducible).  Blocks run in parallel in :func:`run_parallel`.  A single run takes
:func:`mipctl.engine.row.run_row` instead: the same step, fused, in registers.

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

import numpy as np  # BuildKernels.np of the build (mipctl.engine.bound)
from numba import prange

from .._kernels.fix import NFS, NFZ
from .._kernels.robot import NSS
from .bound import EVENTS, NPZ, ROBOT
from .layout import (
    BLOCK, EV_GI, EV_NEVER, EV_STEP, EV_TI, I_ENC_HOLD, I_IMU_HOLD, LANE_GROUP, M_A, M_GO, NC, NM, NOUT, NQ, NZ,
    O_DIS_K, O_DIS_WHY, O_LAST_POSE, O_REACH_POSE, Q_KD, Q_WHY, RV_FON, unpack_cfg, unpack_icfg)
from .passes import (
    axpy_pass, deriv_friction_pass, deriv_pass, init_pass, law_pass, noise_pass, stage_pass, status_pass,
    tolerance_pass, update_pass, event_pass)
from .robot_passes import (
    axpy_aux_pass, robot_deriv_pass, robot_fix_pass, robot_fix_pipe_pass, robot_fix_start_pass, robot_pipe_pass,
    robot_sense_pass, robot_start_pass, sensor_clocks,
    update_aux_pass)
from .row import run_row


def run_block(g0, nb, X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, EV, F, O, REACH, LAST, TRAJ, TTRQ, TEST):
    """Trajectories g0 .. g0+nb-1: the closed loop of :mod:`mipctl.engine.numpy_loop`."""
    B = BLOCK
    # the lanes computed: the block's rows rounded up to a multiple of LANE_GROUP (a whole
    # number of the SIMD loops' iterations, so that every lane takes the same vector code
    # whatever the block's size and a row's numbers do not depend on its neighbours)
    L = min(B, (nb + LANE_GROUP - 1) // LANE_GROUP * LANE_GROUP)
    ntol = TOL2.shape[0]
    n_steps, hold, nd, cap, rec_every, record, do_conv, noise, fric = unpack_icfg(ICFG)
    dt, limit, extra, fv, fc, fs, std = unpack_cfg(CFG)
    cont = hold == 0
    S = np.zeros(7 * B)
    Y = np.zeros(7 * B)
    KK = np.zeros(7 * B)
    AC = np.zeros(7 * B)
    TAU = np.zeros(2 * B)
    CMD = np.zeros(2 * B)
    ZZ = np.zeros(NZ * B)
    QC = np.zeros(NC * B)
    QP = np.zeros(QPg.shape[0] * B)   # 10 parameters, 11 in the robot builds (with E_d)
    G = np.zeros(3 * B)
    KB = np.zeros(B, dtype=np.uint64)
    M = np.zeros(NM * B)
    OB = np.zeros(NOUT * B)
    RE = np.full(ntol * B, -1.0)
    LA = np.full(ntol * B, -1.0)
    RING = np.zeros(max(cap, 1) * 2 * B)
    # the events: the block's next column of the table (the same steps for all its rows) and its step
    if EVENTS:
        kb = 0
        nxt = int(EV[g0, 0, EV_STEP]) if EV.shape[1] > 0 else EV_NEVER
        gi = int(EV[g0, 0, EV_GI]) if EV.shape[1] > 0 else 0
        ti = int(EV[g0, 0, EV_TI]) if EV.shape[1] > 0 else 0
    for j in range(B):
        jj = g0 + min(j, nb - 1)   # a short block is padded with copies of its last trajectory
        for i in range(7):
            S[i * B + j] = X[i, jj]
        for i in range(NC):
            QC[i * B + j] = QCg[i, jj]
        for i in range(QPg.shape[0]):
            QP[i * B + j] = QPg[i, jj]
        for i in range(3):
            G[i * B + j] = Gg[i, jj]
        KB[j] = KEYS[jj]
        M[M_A * B + j] = 1.0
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
        SAFB = np.zeros(B)
        DPR = np.zeros(2 * B)
        TQ = np.zeros(2 * B)
        robot_start_pass(S, A, SSB, ZPB, ESTB, SAFB, QC, KB, RV, L)
        fon = RV[RV_FON] > 0.5   # the position fix: its state and its pose filter's
        FSB = np.zeros((B, NFS))
        FZB = np.zeros((B, NFZ))
        if fon:
            robot_fix_start_pass(S, ZPB, FSB, FZB, RV, L)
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
        if EVENTS:   # ---- the events of this step, before anything else (pruned from loops without)
            if step == nxt:
                event_pass(S, QC, G, QP, M, EV, kb, gi, ti, g0, nb, L)
                kb += 1
                nxt = int(EV[g0, kb, EV_STEP])
        if ROBOT:   # ---- the sensors' samples of this step
            if to_imu == 0 or to_enc == 0:
                robot_sense_pass(S, A, DPR, SSB, QP, KB, RV, extra, fv, fc, fs, to_imu == 0, to_enc == 0, m_imu, L)
            to_imu, to_enc, m_imu = sensor_clocks(to_imu, to_enc, m_imu, imu_hold, enc_hold)
            if fon:
                robot_fix_pass(S, FSB, KB, step, dt, RV, L)
        # ---- the control sample: the law on the state seen (with noise), saturated
        # (no array variable is reassigned in this loop: each reassignment costs atomic
        # reference-count updates)
        due = cont or to_hold == 0
        if due:
            if ROBOT:   # the on-board pipeline (zero duty until its first step)
                if step > 0:
                    robot_pipe_pass(SSB, QC, RV, ZPB, CMD, ESTB, SAFB, L)
                    if fon:
                        robot_fix_pipe_pass(ZPB, FZB, FSB, RV, L)
                else:
                    for j in range(2 * B):
                        CMD[j] = 0.0
            elif noise:
                noise_pass(Y, S, KB, sample, std, L)
                if step == 0:
                    init_pass(t, Y, QC, ZZ, L)
                law_pass(t, Y, QC, ZZ, CMD, limit, L)
            else:
                if step == 0:
                    init_pass(t, S, QC, ZZ, L)
                law_pass(t, S, QC, ZZ, CMD, limit, L)
            if nd > 0:
                slot = (sample % cap) * 2 * B
                for j in range(L):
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
            robot_deriv_pass(S, A, TAU, QP, RV, extra, fv, fc, fs, KK, KA, AC, ACA, TQ, 1.0, True, L)
        # ---- record, status, metrics of the state at the step start
        if record and to_rec == 0:
            r = step // rec_every
            for j in range(nb):
                if M[M_A * B + j] > 0.5:
                    for i in range(7):
                        TRAJ[g0 + j, r, i] = S[i * B + j]
                    if ROBOT:
                        TTRQ[g0 + j, r, 0] = TQ[j]
                        TTRQ[g0 + j, r, 1] = TQ[B + j]
                        for i in range(7):
                            TEST[g0 + j, r, i] = ESTB[i * B + j]
                        TEST[g0 + j, r, 7] = TAU[j]
                        TEST[g0 + j, r, 8] = TAU[B + j]
                        TEST[g0 + j, r, 9] = SAFB[j]
                    else:
                        TTRQ[g0 + j, r, 0] = TAU[j]
                        TTRQ[g0 + j, r, 1] = TAU[B + j]
            to_rec = rec_every
        to_rec -= 1
        if ROBOT:
            status_pass(S, TQ, G, CFG, do_conv, step, step == n_steps, M, OB, L)
        else:
            status_pass(S, TAU, G, CFG, do_conv, step, step == n_steps, M, OB, L)
        tolerance_pass(TOL2, step, M, RE, LA, L)
        running = False
        for j in range(nb):   # (``|``, not ``or``: an or-reduction, which LLVM vectorises)
            running = running | (M[M_GO * B + j] > 0.5)
        if not running:
            break
        if ROBOT:   # ---- RK4 of the plant and the auxiliary states under the held duty
            for stg in range(1, 4):
                c = dt if stg == 3 else h
                wk = 1.0 if stg == 3 else 2.0
                axpy_pass(Y, S, c, KK, L)
                axpy_aux_pass(YA, A, c, KA, L)
                robot_deriv_pass(Y, YA, TAU, QP, RV, extra, fv, fc, fs, KK, KA, AC, ACA, TQ, wk, False, L)
            update_pass(S, AC, w, M, L)
            update_aux_pass(A, ACA, w, M, L)
            for j in range(2 * B):
                DPR[j] = TAU[j]
            continue
        # ---- RK4; in the continuous-time loop the law is evaluated at every stage
        if fric:
            deriv_friction_pass(S, TAU, QP, extra, fv, fc, fs, KK, AC, 1.0, True, L)
        else:
            deriv_pass(S, TAU, QP, extra, KK, AC, 1.0, True, L)
        for stg in range(1, 4):
            c = dt if stg == 3 else h
            wk = 1.0 if stg == 3 else 2.0
            if cont and not fric:   # one pass: what the law and the model share is computed once
                stage_pass(t + c, S, c, QC, ZZ, QP, extra, limit, KK, AC, wk, L)
            elif cont:              # the law at the stage state, then the model with friction
                axpy_pass(Y, S, c, KK, L)
                law_pass(t + c, Y, QC, ZZ, CMD, limit, L)
                deriv_friction_pass(Y, CMD, QP, extra, fv, fc, fs, KK, AC, wk, False, L)
            else:                   # the held torque
                axpy_pass(Y, S, c, KK, L)
                if fric:
                    deriv_friction_pass(Y, TAU, QP, extra, fv, fc, fs, KK, AC, wk, False, L)
                else:
                    deriv_pass(Y, TAU, QP, extra, KK, AC, wk, False, L)
        update_pass(S, AC, w, M, L)
    for j in range(nb):
        gj = g0 + j
        for i in range(7):
            F[i, gj] = S[i * B + j]
        if ROBOT:   # the safety machine's last disarm (the end of the pipeline state)
            OB[O_DIS_K * B + j] = ZPB[j, NPZ - NQ + Q_KD]
            OB[O_DIS_WHY * B + j] = ZPB[j, NPZ - NQ + Q_WHY]
        for i in range(NOUT):
            O[i, gj] = OB[i * B + j]
        for k in range(ntol):
            REACH[k, gj] = RE[k * B + j]
            LAST[k, gj] = LA[k * B + j]


def run_rows(X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, EV, F, O, REACH, LAST, TRAJ, TTRQ, TEST):
    """All trajectories one by one, fused (single runs and very small batches)."""
    for jj in range(X.shape[1]):
        run_row(jj, X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, EV, F, O, REACH, LAST, TRAJ, TTRQ, TEST)


def run_serial(X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, EV, F, O, REACH, LAST, TRAJ, TTRQ, TEST):
    """All trajectories, block after block (SIMD within a block)."""
    N = X.shape[1]
    for b in range((N + BLOCK - 1) // BLOCK):
        g0 = b * BLOCK
        run_block(g0, min(BLOCK, N - g0), X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, EV, F, O, REACH, LAST, TRAJ,
                  TTRQ, TEST)


def run_parallel(X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, EV, F, O, REACH, LAST, TRAJ, TTRQ, TEST):
    """All trajectories, blocks in parallel (numba threads)."""
    N = X.shape[1]
    for b in prange((N + BLOCK - 1) // BLOCK):
        g0 = b * BLOCK
        run_block(g0, min(BLOCK, N - g0), X, QCg, QPg, Gg, KEYS, TOL2, CFG, ICFG, RV, EV, F, O, REACH, LAST, TRAJ,
                  TTRQ, TEST)
