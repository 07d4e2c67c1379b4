"""The on-board safety state machine of the pipeline, one sample (:mod:`.onboard` calls it).

States: DISARMED (0, duty 0) → ARMING (1, duty 0: held upright, counting) → ARMED (2, the
law's duty within a limit ramped from 0 to 1 over the soft start).  The rules, per sample
of period T (counts of samples: a time t is ``floor(t / T + 0.5)`` samples)::

    upright          |α̂| < a_arm and everything finite
    DISARMED → ARMING  upright and ready (ready: at the start; after a disarm, once the body
                     has been laid down, |α̂| ≥ a_arm, for t_arm: librobotcontrol's rc_balance)
    ARMING → ARMED   upright for t_arm samples in a row (the t_arm-th upright sample)
    ARMING → DISARMED  not upright (no fault recorded)
    ARMING/ARMED → DISARMED with a reason, duty 0 from this sample:
        non-finite   a reading, the estimate or the law's duty not finite
        tip-over     |α̂| ≥ a_tip
        saturation   |duty| > d_sat on a wheel (the law's duty within the soft start's limit)
                     for more than t_sat samples in a row (ARMED)
        pick-up      a wheel's rotation rate — relative to the chassis from the encoder counts
                     of two samples, plus the estimated pitch rate: on the ground v/R ± bθ̇/R —
                     above w_pick, or its acceleration above a_pick while the body does not
                     respond (|α̂̇| < w_still: on the ground the torque that accelerates the
                     wheels turns the body too), for t_pick samples in a row (ARMED); the
                     acceleration is the rate low-passed (time constant t_filt) and
                     differentiated, low-passed again
        overrun      the overrun input (the firmware missed its period) n_ovr samples in a row

The duty is 0 whenever the state is not ARMED or anything is non-finite; ARMED, it is the
law's duty clipped to ±min(1, samples since arming / soft-start samples).  Safety vector
``SF`` (indices ``SF_*``; :class:`mipctl.safety.Safety` builds it); safety state ``Q``
(indices ``Q_*``, :data:`NQ` numbers, kept at the end of the pipeline state).
"""

import numpy as np

from .sensors import encoder_angles

#: states
DISARMED, ARMING, ARMED = 0.0, 1.0, 2.0
#: reason codes of a disarm
(WHY_NONE, WHY_TIP, WHY_SAT, WHY_PICK, WHY_NONFINITE, WHY_OVERRUN) = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
# ---------------------------------------------------------------- safety vector SF
SF_START = 0        # 1: armed at the start (the run started upright counts as held upright); 0: arm by holding
SF_A_ARM = 1        # |α̂| below which the body counts as upright [rad]
SF_T_ARM = 2        # time held upright to arm (and laid down to be ready again) [s]
SF_T_SOFT = 3       # soft start: the output limit ramps from 0 to 1 over this time [s]
SF_A_TIP = 4        # tip-over cut-off [rad]
SF_D_SAT = 5        # |duty| above which a wheel counts as saturated
SF_T_SAT = 6        # saturation timeout [s]
SF_W_PICK = 7       # wheel rotation rate above which a wheel spins free [rad/s]
SF_T_PICK = 8       # time of free spinning that counts as a pick-up [s]
SF_N_OVR = 9        # loop overruns in a row that disarm
SF_A_PICK = 10      # a wheel's rotation acceleration above which it spins free (body still) [rad/s²]
SF_W_STILL = 11     # |α̂̇| below which the body does not respond [rad/s]
SF_T_FILT = 12      # time constant of the wheel rate's and acceleration's low-pass filters [s]
NSF = 13
# ---------------------------------------------------------------- safety state Q
Q_ST = 0            # state (DISARMED, ARMING, ARMED)
Q_WHY = 1           # reason of the last disarm (WHY_*)
Q_KD = 2            # sample number of the last disarm (-1: none)
Q_UP = 3            # upright samples in a row
Q_DOWN = 4          # laid-down samples in a row
Q_READY = 5         # 1: may arm
Q_ON = 6            # samples since arming (capped at the soft-start samples)
Q_SR = 7            # saturated samples in a row, right
Q_SL = 8            # ... left
Q_PK = 9            # free-spinning samples in a row
Q_OV = 10           # overruns in a row
Q_NOV = 11          # overruns in all
Q_ER = 12           # wheel angle relative to the chassis at the previous sample, right [rad]
Q_EL = 13           # ... left
Q_WR = 14           # a wheel's rotation rate, low-passed, right [rad/s]
Q_WL = 15           # ... left
Q_AR = 16           # its acceleration, low-passed, right [rad/s²]
Q_AL = 17           # ... left
Q_FS = 18           # 1 once the filters have a rate (0 at the start)
NQ = 19


def samples(t, per):
    """A time ``t`` [s] as a whole number of samples of period ``per`` [s]."""
    return np.floor(t / per + 0.5)


def safety_init(al, cnt_r, cnt_l, per, S, SF):
    """The safety state at the start: ARMED with the soft start done if ``SF[SF_START]`` and
    the start is upright within the tip-over angle, else DISARMED and ready to arm."""
    e_r, e_l = encoder_angles(cnt_r, cnt_l, S)
    start = (SF[SF_START] > 0.5) & (np.abs(al) < SF[SF_A_TIP])
    z = 0.0 * al
    Q = [0.0] * NQ
    Q[Q_ST] = np.where(start, ARMED, DISARMED) + z
    Q[Q_KD] = z - 1.0
    Q[Q_READY] = z + 1.0
    Q[Q_ON] = np.where(start, samples(SF[SF_T_SOFT], per), 0.0) + z
    Q[Q_ER] = e_r
    Q[Q_EL] = e_l
    return Q


def wheel_filter(wf, af, w, started, per, t_filt):
    """One sample of a wheel's low-passed rotation rate ``wf`` and acceleration ``af`` from its
    rate ``w`` [rad/s] (first order, time constant ``t_filt``; the first rate, ``started`` 0,
    starts them: no acceleration).  Returns (wf, af)."""
    c = per / (per + t_filt)
    first = started < 0.5
    wf0 = np.where(first, w, wf)
    wf1 = wf0 + c * (w - wf0)
    af1 = np.where(first, 0.0, af + c * ((wf1 - wf0) / per - af))
    return wf1, af1


def safety_fault(ok, a, sr, sl, pk, ov, per, SF):
    """The reason to disarm at this sample (WHY_NONE if none), by priority (``ok`` 1: finite)."""
    n_sat = samples(SF[SF_T_SAT], per)
    return np.where(ok < 0.5, WHY_NONFINITE,
                    np.where(a >= SF[SF_A_TIP], WHY_TIP,
                             np.where((sr > n_sat) | (sl > n_sat), WHY_SAT,
                                      np.where(pk >= samples(SF[SF_T_PICK], per), WHY_PICK,
                                               np.where(ov >= SF[SF_N_OVR], WHY_OVERRUN, WHY_NONE)))))


def safety_step(Q, k, al, ald, ok, dr, dl, e_r, e_l, ovr, per, SF):
    """One sample of the machine: ``Q`` the safety state, ``k`` the sample number, ``al``,
    ``ald`` the estimated tilt [rad] and its rate [rad/s], ``ok`` 1 where everything is finite
    (else 0), (``dr``, ``dl``) the law's duty cycles, (``e_r``, ``e_l``) the wheel angles
    relative to the chassis from the encoders [rad], ``ovr`` the overrun input (non-zero: this
    period was missed), ``per`` the period [s].

    Returns (the next safety state, the duty cycles to apply, 1 where the machine armed at
    this sample (the law starts afresh) else 0)."""
    st = Q[Q_ST]
    good = ok > 0.5
    armed = st == ARMED
    a = np.abs(al)
    upright = good & (a < SF[SF_A_ARM])
    n_arm = samples(SF[SF_T_ARM], per)
    up = np.where(upright, Q[Q_UP] + 1.0, 0.0)
    down = np.where(good & (a >= SF[SF_A_ARM]), Q[Q_DOWN] + 1.0, 0.0)
    n_soft = samples(SF[SF_T_SOFT], per)
    on = np.minimum(np.where(armed, Q[Q_ON] + 1.0, 1.0), n_soft)   # samples since arming, if ARMED now
    lim = np.where(n_soft > 0.5, on / np.maximum(n_soft, 1.0), 1.0)
    # saturated: the duty within the soft start's limit (rc_balance counts its output after the ramp)
    sr = np.where(armed & (np.minimum(np.abs(dr), lim) > SF[SF_D_SAT]), Q[Q_SR] + 1.0, 0.0)
    sl = np.where(armed & (np.minimum(np.abs(dl), lim) > SF[SF_D_SAT]), Q[Q_SL] + 1.0, 0.0)
    fresh = good & np.isfinite(Q[Q_ER]) & np.isfinite(Q[Q_EL])
    # a wheel's rotation rate: relative to the chassis (encoders) plus the chassis' pitch rate
    w_r = (e_r - Q[Q_ER]) / per + ald
    w_l = (e_l - Q[Q_EL]) / per + ald
    wf_r, af_r = wheel_filter(Q[Q_WR], Q[Q_AR], w_r, Q[Q_FS], per, SF[SF_T_FILT])
    wf_l, af_l = wheel_filter(Q[Q_WL], Q[Q_AL], w_l, Q[Q_FS], per, SF[SF_T_FILT])
    w = np.maximum(np.abs(w_r), np.abs(w_l))
    jolt = (np.maximum(np.abs(af_r), np.abs(af_l)) > SF[SF_A_PICK]) & (np.abs(ald) < SF[SF_W_STILL])
    spins = (w > SF[SF_W_PICK]) | jolt
    pk = np.where(armed & fresh & spins, Q[Q_PK] + 1.0, 0.0)
    late = ovr != 0.0
    ov = np.where(late, Q[Q_OV] + 1.0, 0.0)
    why = safety_fault(ok, a, sr, sl, pk, ov, per, SF)
    fault = why > 0.5
    trip = (st > 0.5) & fault
    ready = np.where(trip, 0.0, np.where(down >= n_arm, 1.0, Q[Q_READY]))
    begin = (st == DISARMED) & (Q[Q_READY] > 0.5) & upright & ~fault
    arming = (st == ARMING) & upright
    st1 = np.where(trip, DISARMED,
                   np.where(armed, ARMED,
                            np.where((begin | arming) & (up >= n_arm), ARMED,
                                     np.where(begin | arming, ARMING, DISARMED))))
    go = (st1 == ARMED) & good
    duty_r = np.where(go, np.minimum(np.maximum(dr, -lim), lim), 0.0)
    duty_l = np.where(go, np.minimum(np.maximum(dl, -lim), lim), 0.0)
    Qn = [0.0] * NQ
    Qn[Q_ST] = st1
    Qn[Q_WHY] = np.where(trip, why, Q[Q_WHY])
    Qn[Q_KD] = np.where(trip, k, Q[Q_KD])
    Qn[Q_UP] = up
    Qn[Q_DOWN] = np.where(trip, 0.0, down)
    Qn[Q_READY] = ready
    Qn[Q_ON] = np.where(st1 == ARMED, on, 0.0)
    Qn[Q_SR] = np.where(trip, 0.0, sr)
    Qn[Q_SL] = np.where(trip, 0.0, sl)
    Qn[Q_PK] = np.where(trip, 0.0, pk)
    Qn[Q_OV] = np.where(trip, 0.0, ov)
    Qn[Q_NOV] = np.where(late, Q[Q_NOV] + 1.0, Q[Q_NOV])
    Qn[Q_ER] = np.where(good, e_r, Q[Q_ER])
    Qn[Q_EL] = np.where(good, e_l, Q[Q_EL])
    Qn[Q_WR] = np.where(fresh, wf_r, Q[Q_WR])
    Qn[Q_WL] = np.where(fresh, wf_l, Q[Q_WL])
    Qn[Q_AR] = np.where(fresh, af_r, Q[Q_AR])
    Qn[Q_AL] = np.where(fresh, af_l, Q[Q_AL])
    Qn[Q_FS] = np.where(fresh, 1.0, Q[Q_FS])
    began = np.where((st1 == ARMED) & ~armed, 1.0, 0.0)
    return Qn, duty_r, duty_l, began
