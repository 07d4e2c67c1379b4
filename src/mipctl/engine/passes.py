"""The passes of the compiled block loop (:func:`mipctl.engine.block.run_block`): each a loop
over all the lanes of a block without calls or branches, which LLVM turns into SIMD code."""

from __future__ import annotations

import numpy as np  # BuildKernels.np of the build (mipctl.engine.bound)

from .bound import (
    LAW, LAW_INIT, derivative, derivative_friction, goal_trig, impulse_jump, observation, reward_end, saturate,
    state_noise, status_step, tolerance_step)
from .layout import (
    BLOCK, EV_F, EV_FH, EV_G, EV_GI, EV_GOAL, EV_PUSH, EV_TI, EV_YAW, F_AWAY_D2, F_AWAY_V, F_CONV_POS, F_CONV_TOL,
    F_DT, F_POSE_ANG, F_POSE_POS, M_A, M_A0, M_D2, M_GO, M_PL, M_PR, O_CONV, O_INT_T2, O_LAST_POSE, O_PEAK_A, O_PEAK_T,
    O_REACH_POSE, O_STATUS, O_TE, O_TV_L, O_TV_R, ax7, ld7, ldC, ldP, ldZ, st7, stZ)


def goal_trig_pass(QC, th_row, trig_row):
    """cos θ_d and sin θ_d of every trajectory's goal into its parameter vector (``QC`` (NC, N);
    the rows of :data:`mipctl._kernels.laws.GOAL_SLOTS`) with the build's own functions: the
    numbers the laws would compute from θ_d at every evaluation, computed once per run."""
    for j in range(QC.shape[1]):
        c, s = goal_trig(QC[th_row, j])
        QC[trig_row, j] = c
        QC[trig_row + 1, j] = s


def event_pass(S, QC, G, QP, M, EV, kb, gi, ti, g0, nb, L):
    """The events of a step (:mod:`mipctl.engine.events`) on the block's running lanes, from
    column ``kb`` of the events' table ``EV`` (the block's column of that step; a padded lane
    reads the row it copies): the pushes' jump of (α̇, v, θ̇), the goal into the law's goal
    slots ``gi``, ``ti`` of ``QC`` and the metrics' ``G``."""
    B = BLOCK
    for j in range(L):
        jj = g0 + min(j, nb - 1)
        run = M[M_A * B + j] > 0.5
        push = run & (EV[jj, kb, EV_PUSH] > 0.5)
        goal = run & (EV[jj, kb, EV_GOAL] > 0.5)
        d = impulse_jump(S[3 * B + j], EV[jj, kb, EV_F], EV[jj, kb, EV_FH], EV[jj, kb, EV_YAW], ldP(QP, j))
        S[4 * B + j] = S[4 * B + j] + d[0] if push else S[4 * B + j]
        S[5 * B + j] = S[5 * B + j] + d[1] if push else S[5 * B + j]
        S[6 * B + j] = S[6 * B + j] + d[2] if push else S[6 * B + j]
        gx = EV[jj, kb, EV_G]
        gy = EV[jj, kb, EV_G + 1]
        gth = EV[jj, kb, EV_G + 2]
        c, sn = goal_trig(gth)
        QC[gi * B + j] = gx if goal else QC[gi * B + j]
        QC[(gi + 1) * B + j] = gy if goal else QC[(gi + 1) * B + j]
        QC[(gi + 2) * B + j] = gth if goal else QC[(gi + 2) * B + j]
        QC[ti * B + j] = c if goal else QC[ti * B + j]
        QC[(ti + 1) * B + j] = sn if goal else QC[(ti + 1) * B + j]
        G[j] = gx if goal else G[j]
        G[B + j] = gy if goal else G[B + j]
        G[2 * B + j] = gth if goal else G[2 * B + j]


def row_event(k, s, g, jj, EV, QCg, P):
    """The entry ``k`` of row ``jj``'s events (due now; one without push or goal does nothing),
    as :func:`event_pass` (a goal written
    into the row's column of ``QCg``): (state, goal of the metrics, whether the law's
    parameters changed)."""
    if EV[jj, k, EV_PUSH] > 0.5:
        d = impulse_jump(s[3], EV[jj, k, EV_F], EV[jj, k, EV_FH], EV[jj, k, EV_YAW], P)
        s = (s[0], s[1], s[2], s[3], s[4] + d[0], s[5] + d[1], s[6] + d[2])
    goal = EV[jj, k, EV_GOAL] > 0.5
    if goal:
        gi = int(EV[jj, k, EV_GI])
        ti = int(EV[jj, k, EV_TI])
        g = (EV[jj, k, EV_G], EV[jj, k, EV_G + 1], EV[jj, k, EV_G + 2])
        QCg[gi, jj] = g[0]
        QCg[gi + 1, jj] = g[1]
        QCg[gi + 2, jj] = g[2]
        c, sn = goal_trig(g[2])
        QCg[ti, jj] = c
        QCg[ti + 1, jj] = sn
    return s, g, goal


def init_pass(t, IN, QC, ZZ, nb):
    """Z of each trajectory before its first control sample."""
    for j in range(nb):
        s = ld7(IN, j)
        z = LAW_INIT(t, s[0], s[1], s[2], s[3], s[4], s[5], s[6], ldC(QC, j))
        stZ(ZZ, j, (0.0, 0.0) + z)


def law_pass(t, IN, QC, ZZ, CMD, limit, nb):
    """The control law on the states IN; saturated torques to CMD, Z updated."""
    B = BLOCK
    for j in range(nb):
        s = ld7(IN, j)
        out = LAW(t, s[0], s[1], s[2], s[3], s[4], s[5], s[6], ldC(QC, j), ldZ(ZZ, j))
        CMD[j] = saturate(out[0], limit)
        CMD[B + j] = saturate(out[1], limit)
        stZ(ZZ, j, out)


def noise_pass(IN, S, KEYS, sample, std, nb):
    """IN = S + std · (seven standard normal draws of sample number ``sample``)."""
    m = np.uint64(sample)
    for j in range(nb):
        s = ld7(S, j)
        n = state_noise(KEYS[j], m)
        st7(IN, j, (s[0] + std[0] * n[0], s[1] + std[1] * n[1], s[2] + std[2] * n[2], s[3] + std[3] * n[3],
                     s[4] + std[4] * n[4], s[5] + std[5] * n[5], s[6] + std[6] * n[6]))


def deriv_pass(Y, TAU, QP, extra, KK, AC, wk, first, nb):
    """KK = f(Y, TAU); AC = KK (first stage) or AC + wk · KK."""
    B = BLOCK
    for j in range(nb):
        y = ld7(Y, j)
        k = derivative(y[0], y[1], y[2], y[3], y[4], y[5], y[6], TAU[j], TAU[B + j], ldP(QP, j), extra)
        st7(KK, j, k)
        a = ld7(AC, j)
        st7(AC, j, k if first else (a[0] + wk * k[0], a[1] + wk * k[1], a[2] + wk * k[2], a[3] + wk * k[3],
                                     a[4] + wk * k[4], a[5] + wk * k[5], a[6] + wk * k[6]))


def deriv_friction_pass(Y, TAU, QP, extra, fv, fc, fs, KK, AC, wk, first, nb):
    """:func:`deriv_pass` with wheel friction."""
    B = BLOCK
    for j in range(nb):
        y = ld7(Y, j)
        k = derivative_friction(y[0], y[1], y[2], y[3], y[4], y[5], y[6], TAU[j], TAU[B + j], ldP(QP, j),
                                extra, fv, fc, fs)
        st7(KK, j, k)
        a = ld7(AC, j)
        st7(AC, j, k if first else (a[0] + wk * k[0], a[1] + wk * k[1], a[2] + wk * k[2], a[3] + wk * k[3],
                                     a[4] + wk * k[4], a[5] + wk * k[5], a[6] + wk * k[6]))


def stage_pass(t, S, c, QC, ZZ, QP, extra, limit, KK, AC, wk, nb):
    """A later RK4 stage of the continuous-time loop in one pass (no friction): the stage state
    S + c · KK, the law there (Z updated, torques saturated), KK = f(stage state, torques),
    AC = AC + wk · KK."""
    for j in range(nb):
        y = ax7(ld7(S, j), c, ld7(KK, j))
        out = LAW(t, y[0], y[1], y[2], y[3], y[4], y[5], y[6], ldC(QC, j), ldZ(ZZ, j))
        stZ(ZZ, j, out)
        k = derivative(y[0], y[1], y[2], y[3], y[4], y[5], y[6], saturate(out[0], limit), saturate(out[1], limit),
                       ldP(QP, j), extra)
        st7(KK, j, k)
        st7(AC, j, ax7(ld7(AC, j), wk, k))


def axpy_pass(Y, S, c, KK, nb):
    """Y = S + c · KK (an RK4 stage state)."""
    for j in range(nb):
        s = ld7(S, j)
        k = ld7(KK, j)
        st7(Y, j, (s[0] + c * k[0], s[1] + c * k[1], s[2] + c * k[2], s[3] + c * k[3], s[4] + c * k[4],
                    s[5] + c * k[5], s[6] + c * k[6]))


def update_pass(S, AC, w, M, nb):
    """S = S + w · AC for the trajectories still running."""
    B = BLOCK
    for j in range(nb):
        s = ld7(S, j)
        a = ld7(AC, j)
        go = M[M_GO * B + j] > 0.5
        st7(S, j, (s[0] + w * a[0] if go else s[0], s[1] + w * a[1] if go else s[1],
                    s[2] + w * a[2] if go else s[2], s[3] + w * a[3] if go else s[3],
                    s[4] + w * a[4] if go else s[4], s[5] + w * a[5] if go else s[5],
                    s[6] + w * a[6] if go else s[6]))


def status_pass(S, TAU, G, CFG, do_conv, step, final, M, O, nb):
    """Status and metrics of the state at the step start (:func:`mipctl._kernels.metrics.status_step`)."""
    B = BLOCK
    fstep = float(step)
    first = step == 0
    cfg = (do_conv, CFG[F_CONV_POS], CFG[F_CONV_TOL], CFG[F_POSE_POS], CFG[F_POSE_ANG], CFG[F_DT], CFG[F_AWAY_D2],
           CFG[F_AWAY_V])
    for j in range(nb):
        alive = M[M_A * B + j] > 0.5
        m = (O[O_STATUS * B + j], O[O_TE * B + j], O[O_CONV * B + j], O[O_PEAK_A * B + j], O[O_PEAK_T * B + j],
             O[O_INT_T2 * B + j], O[O_TV_R * B + j], O[O_TV_L * B + j], M[M_PR * B + j], M[M_PL * B + j],
             O[O_REACH_POSE * B + j], O[O_LAST_POSE * B + j])
        r = status_step(ld7(S, j), TAU[j], TAU[B + j], (G[j], G[B + j], G[2 * B + j]), alive, first, final, cfg,
                        fstep, m)
        go = r[0]
        M[M_D2 * B + j] = r[1]
        m = r[2]
        O[O_STATUS * B + j] = m[0]
        O[O_TE * B + j] = m[1]
        O[O_CONV * B + j] = m[2]
        O[O_PEAK_A * B + j] = m[3]
        O[O_PEAK_T * B + j] = m[4]
        O[O_INT_T2 * B + j] = m[5]
        O[O_TV_R * B + j] = m[6]
        O[O_TV_L * B + j] = m[7]
        M[M_PR * B + j] = m[8]
        M[M_PL * B + j] = m[9]
        O[O_REACH_POSE * B + j] = m[10]
        O[O_LAST_POSE * B + j] = m[11]
        M[M_A0 * B + j] = 1.0 if alive else 0.0
        M[M_A * B + j] = 1.0 if go else 0.0
        M[M_GO * B + j] = 1.0 if go else 0.0


def tolerance_pass(TOL2, step, M, REACH, LAST, nb):
    """First step inside / last step outside each position tolerance."""
    B = BLOCK
    fstep = float(step)
    for k in range(TOL2.shape[0]):
        tk = TOL2[k]
        for j in range(nb):
            r = tolerance_step(M[M_D2 * B + j], tk, M[M_A0 * B + j] > 0.5, fstep, REACH[k * B + j], LAST[k * B + j])
            REACH[k * B + j] = r[0]
            LAST[k * B + j] = r[1]


def observation_pass(S, G, arena, OUT):
    """The task's observation (:func:`mipctl._kernels.task.observation`) of every row of the
    states ``S`` (N, 7) toward the goals ``G`` (N, 3), into ``OUT`` (N, 8) (float32: rounded as
    NumPy's ``astype`` rounds)."""
    for j in range(S.shape[0]):
        o = observation(S[j, 0], S[j, 1], S[j, 2], S[j, 3], S[j, 4], S[j, 5], S[j, 6], G[j, 0], G[j, 1], G[j, 2],
                        arena)
        for i in range(8):
            OUT[j, i] = o[i]


def reward_pass(S, G, TAU, W, R, TERM, DIST, ETH):
    """The task's reward and end (:func:`mipctl._kernels.task.reward_end`) of every row after
    the torques ``TAU`` (N, 2): into ``R``, ``TERM`` (bool), ``DIST``, ``ETH`` (N,)."""
    for j in range(S.shape[0]):
        r = reward_end(S[j, 0], S[j, 1], S[j, 2], S[j, 3], S[j, 4], S[j, 5], S[j, 6], G[j, 0], G[j, 1], G[j, 2],
                       TAU[j, 0], TAU[j, 1], W)
        R[j] = r[0]
        TERM[j] = r[1]
        DIST[j] = r[2]
        ETH[j] = r[3]
