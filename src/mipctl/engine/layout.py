"""The compiled closed loop's data layout and its small helpers (:mod:`mipctl.engine.block`).

Configuration vectors (filled by :mod:`mipctl.engine.kernel_args` from a
:class:`~mipctl.engine.spec.LoopSpec`):
``CFG`` floats and ``ICFG`` integers, indices ``F_*`` and ``I_*``; ``O`` the outputs per
trajectory (``O_*``); ``M`` a block's running bookkeeping (``M_*``); ``RV`` the robot chain's
(:mod:`mipctl.engine.robot`).  Inside a block every quantity is a row of :data:`BLOCK` numbers
(structure of arrays): ``ld7``/``st7`` and their kin load and store one lane's tuple.

The kernels the loop calls (different in every build) are the names of
:mod:`mipctl.engine.bound`; the configuration vectors are filled by
:class:`mipctl.engine.kernel_args.KernelArgs`.
"""

from __future__ import annotations

from .._kernels.fix import NFV
from .._kernels.imperfect import NIP, NW
from .._kernels.robot import NSS
from .._kernels.safety import NQ, NSF, Q_KD, Q_ST, Q_WHY

BLOCK = 64
#: a short block computes its rows rounded up to a multiple of this many lanes: whole
#: iterations of the SIMD loops, whose lanes all take the same code (the nominal loops run 8
#: lanes an iteration, :data:`mipctl.engine.jit.NOMINAL_VECTORISER`; tests/test_engine.py
#: fails with 1 and passes with 8 there), so that a row's numbers do not depend on the batch it
#: is in; 16 leaves room for wider machines
LANE_GROUP = 16
NZ = 12
#: length of every law's parameter vector in the compiled loop (shorter ones are zero-padded)
NC = 36
#: below this many rows a Stepper (an environment) runs them fused, one after the other
ROWS_MAX = 8
#: a batch goes to the threads from this much work (rows × steps) and more than one block:
#: 8192 row-steps are about 0.25 ms of serial work for the cheapest law (a held torque, the
#: environments), several times what waking the threads costs on an idle machine
PARALLEL_MIN_WORK = 8192

# CFG (float) layout
F_DT, F_LIMIT, F_EXTRA, F_FV, F_FC, F_FS, F_CONV_POS, F_CONV_TOL, F_POSE_POS, F_POSE_ANG, F_STD = range(11)
F_AWAY_D2, F_AWAY_V = F_STD + 7, F_STD + 8   # the run-away bounds (squared distance [m²], speed [m/s])
NCFG = F_STD + 9
# ICFG (int) layout
(I_NSTEPS, I_HOLD, I_NDELAY, I_CAP, I_REC_EVERY, I_RECORD, I_CONV, I_NOISE, I_FRICTION, I_IMU_HOLD,
 I_ENC_HOLD) = range(11)
NICFG = 11
# OUT rows (per trajectory)
O_STATUS, O_TE, O_CONV, O_PEAK_A, O_PEAK_T, O_INT_T2, O_TV_R, O_TV_L, O_REACH_POSE, O_LAST_POSE = range(10)
# the robot chain's: sample number and reason code of the safety machine's last disarm (-1, 0: none)
O_DIS_K, O_DIS_WHY = 10, 11
NOUT = 12
#: columns of the robot chain's recorded samples (TEST): the estimate (7), the duty applied (2),
#: the safety machine's state (1)
NREC_ROBOT = 10
# M rows of the block's running bookkeeping
M_A, M_A0, M_GO, M_PR, M_PL, M_D2 = range(6)
NM = 6

# EV columns: the events' table (N, K, NEV) of a run (:func:`mipctl.engine.events.event_table`),
# one entry per row and step with events, the last of each row EV_NEVER: the step, whether it
# has a push (1/0) and the pushes' sums (impulse, impulse · height, yaw), whether it has a goal
# change (1/0) and its goal (x_d, y_d, θ_d), the law's goal slots (GOAL_SLOTS: the goal's, its
# heading's cos and sin)
EV_STEP, EV_PUSH, EV_F, EV_FH, EV_YAW, EV_GOAL, EV_G, EV_GI, EV_TI = 0, 1, 2, 3, 4, 5, 6, 9, 10
NEV = 11
#: the step of "no more events" (no run has that many steps)
EV_NEVER = 2 ** 62

# RV layout (filled by :func:`mipctl.engine.robot.robot_vector`): what the pipeline believes
# (parameters P 11 with the wheel-diameter ratio, motor 7, sensors 22, estimator tuning 20,
# zero-padded), the true motor (7) and sensors (22), battery voltage, law selector, inductance switch,
# the safety thresholds, the plant's imperfections (IP) and the firmware's compensations (W)
RV_PB, RV_MB, RV_SB, RV_EB, RV_MT, RV_ST, RV_VBAT, RV_LAW, RV_IND, RV_SF = 0, 11, 18, 40, 60, 67, 89, 90, 91, 92
RV_IP = RV_SF + NSF
RV_W = RV_IP + NIP
#: the absolute position fix: 1 with one, its steps per sample and samples per dropout burst, its vector FV
RV_FON = RV_W + NW
RV_FHOLD, RV_FBURST, RV_FV = RV_FON + 1, RV_FON + 2, RV_FON + 3
NRV = RV_FV + NFV
#: the robot chain's parameter vector (:meth:`mipctl.Params.as_array` with ``wheels=True``):
#: the rows of QP in the robot builds and the believed P in RV
NPR = 11
#: the pipeline state ends with the safety state (NQ entries: Q_KD, Q_WHY read at a run's end)
assert NQ > max(Q_KD, Q_ST, Q_WHY)
#: the sensor state ldSS loads
assert NSS == 22
NE = RV_MT - RV_EB

def ld7(A, j):
    B = BLOCK
    return (A[j], A[B + j], A[2 * B + j], A[3 * B + j], A[4 * B + j], A[5 * B + j], A[6 * B + j])


def st7(A, j, v):
    B = BLOCK
    A[j] = v[0]
    A[B + j] = v[1]
    A[2 * B + j] = v[2]
    A[3 * B + j] = v[3]
    A[4 * B + j] = v[4]
    A[5 * B + j] = v[5]
    A[6 * B + j] = v[6]


def ldZ(A, j):
    B = BLOCK
    return (A[j], A[B + j], A[2 * B + j], A[3 * B + j], A[4 * B + j], A[5 * B + j], A[6 * B + j],
            A[7 * B + j], A[8 * B + j], A[9 * B + j], A[10 * B + j], A[11 * B + j])


def stZ(A, j, z):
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


def ld4(A, j):
    B = BLOCK
    return (A[j], A[B + j], A[2 * B + j], A[3 * B + j])


def st4(A, j, v):
    B = BLOCK
    A[j] = v[0]
    A[B + j] = v[1]
    A[2 * B + j] = v[2]
    A[3 * B + j] = v[3]


def ldSS(A, j):
    B = BLOCK
    return (A[j], A[B + j], A[2 * B + j], A[3 * B + j], A[4 * B + j], A[5 * B + j], A[6 * B + j],
            A[7 * B + j], A[8 * B + j], A[9 * B + j], A[10 * B + j], A[11 * B + j], A[12 * B + j],
            A[13 * B + j], A[14 * B + j], A[15 * B + j], A[16 * B + j], A[17 * B + j], A[18 * B + j],
            A[19 * B + j], A[20 * B + j], A[21 * B + j])


def stSS(A, j, v):
    B = BLOCK
    for i in range(NSS):
        A[i * B + j] = v[i]


def ax4(a, c, k):
    return (a[0] + c * k[0], a[1] + c * k[1], a[2] + c * k[2], a[3] + c * k[3])


def kx7(k):
    """The plant part (7) of a robot derivative (13)."""
    return (k[0], k[1], k[2], k[3], k[4], k[5], k[6])


def kx4(k):
    """The auxiliary part (φ_r, φ_l, i_r, i_l) of a robot derivative (13)."""
    return (k[7], k[8], k[9], k[10])


def ldC(Q, j):
    B = BLOCK
    return (Q[j], Q[1 * B + j], Q[2 * B + j], Q[3 * B + j], Q[4 * B + j], Q[5 * B + j], Q[6 * B + j], Q[7 * B + j],
            Q[8 * B + j], Q[9 * B + j], Q[10 * B + j], Q[11 * B + j], Q[12 * B + j], Q[13 * B + j], Q[14 * B + j],
            Q[15 * B + j], Q[16 * B + j], Q[17 * B + j], Q[18 * B + j], Q[19 * B + j], Q[20 * B + j], Q[21 * B + j],
            Q[22 * B + j], Q[23 * B + j], Q[24 * B + j], Q[25 * B + j], Q[26 * B + j], Q[27 * B + j], Q[28 * B + j],
            Q[29 * B + j], Q[30 * B + j], Q[31 * B + j], Q[32 * B + j], Q[33 * B + j], Q[34 * B + j], Q[35 * B + j])


def ldP(Q, j):
    B = BLOCK
    return (Q[j], Q[B + j], Q[2 * B + j], Q[3 * B + j], Q[4 * B + j], Q[5 * B + j], Q[6 * B + j],
            Q[7 * B + j], Q[8 * B + j], Q[9 * B + j])


def ldPR(Q, j):
    """The robot chain's parameter vector of lane ``j`` (:data:`NPR` entries)."""
    B = BLOCK
    return (Q[j], Q[B + j], Q[2 * B + j], Q[3 * B + j], Q[4 * B + j], Q[5 * B + j], Q[6 * B + j],
            Q[7 * B + j], Q[8 * B + j], Q[9 * B + j], Q[10 * B + j])


def col11(A, j):
    return (A[0, j], A[1, j], A[2, j], A[3, j], A[4, j], A[5, j], A[6, j], A[7, j], A[8, j], A[9, j], A[10, j])


def col7(A, j):
    return (A[0, j], A[1, j], A[2, j], A[3, j], A[4, j], A[5, j], A[6, j])


def col10(A, j):
    return (A[0, j], A[1, j], A[2, j], A[3, j], A[4, j], A[5, j], A[6, j], A[7, j], A[8, j], A[9, j])


def colC(A, j):
    return (A[0, j], A[1, j], A[2, j], A[3, j], A[4, j], A[5, j], A[6, j], A[7, j], A[8, j], A[9, j], A[10, j],
            A[11, j], A[12, j], A[13, j], A[14, j], A[15, j], A[16, j], A[17, j], A[18, j], A[19, j], A[20, j],
            A[21, j], A[22, j], A[23, j], A[24, j], A[25, j], A[26, j], A[27, j], A[28, j], A[29, j], A[30, j],
            A[31, j], A[32, j], A[33, j], A[34, j], A[35, j])


def ax7(s, c, k):
    return (s[0] + c * k[0], s[1] + c * k[1], s[2] + c * k[2], s[3] + c * k[3], s[4] + c * k[4], s[5] + c * k[5],
            s[6] + c * k[6])


def unpack_icfg(ICFG):
    """(n_steps, hold, n_delay, ring size, record_every, record, stop at convergence, noise, friction)."""
    return (ICFG[I_NSTEPS], ICFG[I_HOLD], ICFG[I_NDELAY], ICFG[I_CAP], ICFG[I_REC_EVERY], ICFG[I_RECORD] != 0,
            ICFG[I_CONV] != 0, ICFG[I_NOISE] != 0, ICFG[I_FRICTION] != 0)


def unpack_cfg(CFG):
    """(dt, torque limit, extra, friction viscous, coulomb, smoothing, noise std (7))."""
    std = (CFG[F_STD], CFG[F_STD + 1], CFG[F_STD + 2], CFG[F_STD + 3], CFG[F_STD + 4], CFG[F_STD + 5],
           CFG[F_STD + 6])
    return CFG[F_DT], CFG[F_LIMIT], CFG[F_EXTRA], CFG[F_FV], CFG[F_FC], CFG[F_FS], std
