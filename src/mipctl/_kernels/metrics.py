"""Kernels of the run metrics: the one definition of the errors, of "inside a tolerance", of
a fall and of a diverged state, used online by the closed loop (both paths) and offline by
:mod:`mipctl.metrics`."""

from __future__ import annotations

import numpy as np

from .laws import wrap_angle

HALF_PI = 0.5 * np.pi
#: the pose tolerance of "reached the goal": 1 cm and 1 degree
TOL_POS = 0.01
TOL_ANG = np.pi / 180.0
#: the limits a successful run must respect: |τ| per wheel [N m] and |α| [rad]
LIMIT_TAU = 1.5
LIMIT_ALPHA = 0.35


def pose_errors(x, y, th, gx, gy, gth):
    """(squared distance to the goal point, heading error wrapped into [−π, π))."""
    dx = x - gx
    dy = y - gy
    return dx * dx + dy * dy, wrap_angle(th - gth)


def inside(d2, dth, tol_pos, tol_ang):
    """Inside the tolerance: distance < tol_pos and |heading error| < tol_ang (tol_ang = inf:
    position only)."""
    return (d2 < tol_pos * tol_pos) & (np.abs(dth) < tol_ang)


def fallen(al):
    """The fall rule: |α| ≥ π/2 (the chassis lies on the ground; both models are singular)."""
    return np.abs(al) >= HALF_PI


def ran_away(d2, v, away_d2, away_v):
    """The run-away rule: the squared distance to the goal ``d2`` beyond ``away_d2`` [m²] or the
    speed |v| beyond ``away_v`` [m/s] (a run that drives off instead of settling)."""
    return (d2 > away_d2) | (np.abs(v) > away_v)


def finite7(x, y, th, al, ald, v, thd):
    """All seven state components finite (otherwise the run diverged)."""
    return (np.isfinite(x) & np.isfinite(y) & np.isfinite(th) & np.isfinite(al) & np.isfinite(ald)
            & np.isfinite(v) & np.isfinite(thd))


def converged(d2, al, ald, v, thd, tol_pos, tol_rate):
    """At the goal point and at rest: distance < tol_pos and |α|, |α̇|, |v|, |θ̇| ≤ tol_rate."""
    return ((d2 < tol_pos * tol_pos) & (np.abs(al) <= tol_rate) & (np.abs(ald) <= tol_rate)
            & (np.abs(v) <= tol_rate) & (np.abs(thd) <= tol_rate))


def success(t_settle_pose, status_code, peak_torque, peak_alpha, by, limit_tau, limit_alpha):
    """The success rule: within the pose tolerance from some time ≤ ``by`` to the end of the
    run, status "ok", peak |τ| ≤ limit_tau (1e-9 slack for a saturated torque), peak |α| ≤
    limit_alpha."""
    return ((t_settle_pose <= by) & (status_code == 0) & (peak_torque <= limit_tau + 1e-9)
            & (peak_alpha <= limit_alpha))


def status_step(s, tau_r, tau_l, g, alive, first, final, cfg, fstep, m):
    """One step of the closed loop's bookkeeping, for the state ``s`` (7) at the step start and
    the torque applied over the step (every path of :mod:`mipctl.engine` calls this).

    ``g`` the goal (3); ``cfg`` = (do_conv, conv_pos, conv_tol, pose_pos, pose_ang, dt, away_d2,
    away_v);
    ``m`` the row's metrics so far = (code, te, conv, peak_a, peak_t, int_t2, tv_r, tv_l,
    prev_r, prev_l, reach_p, last_p).  Stops a running row (``alive``) that diverged
    (non-finite), fell (:func:`fallen`), ran away (:func:`ran_away`), converged (``do_conv`` and
    :func:`converged`) or reached the horizon (``final``); updates its status ``code`` (0 ok,
    1 fell, 2 diverged, 3 ran away; a diverged state is "diverged", a fallen one "fell"),
    stop step ``te``, ``conv`` flag, peak |α|, first/last step inside / outside the pose
    tolerance, and — over the steps actually taken — peak |τ|, ∫(τ_r² + τ_l²) dt and the
    total variation of each torque.

    Returns ``(go, d2, m)``: whether the row takes the step, its squared distance to the
    goal, the updated metrics.
    """
    x, y, th, al, ald, v, thd = s[0], s[1], s[2], s[3], s[4], s[5], s[6]
    do_conv, conv_pos, conv_tol, pose_pos, pose_ang, dt = cfg[0], cfg[1], cfg[2], cfg[3], cfg[4], cfg[5]
    away_d2, away_v = cfg[6], cfg[7]
    code, te, conv, peak_a, peak_t, int_t2 = m[0], m[1], m[2], m[3], m[4], m[5]
    tv_r, tv_l, prev_r, prev_l, reach_p, last_p = m[6], m[7], m[8], m[9], m[10], m[11]
    fin = finite7(x, y, th, al, ald, v, thd)
    fell = fallen(al)
    d2, dth = pose_errors(x, y, th, g[0], g[1], g[2])
    cv = np.logical_and(do_conv, converged(d2, al, ald, v, thd, conv_pos, conv_tol))
    away = np.logical_and(np.logical_not(fell), ran_away(d2, v, away_d2, away_v))
    ok = np.logical_and(fin, np.logical_not(np.logical_or(fell, away)))
    go = np.logical_and(np.logical_and(alive, ok), np.logical_not(np.logical_or(cv, final)))
    stop = np.logical_and(alive, np.logical_not(go))
    code = np.where(stop, np.where(ok, 0.0, np.where(fin, np.where(fell, 1.0, 3.0), 2.0)), code)
    te = np.where(stop, fstep, te)
    conv = np.where(np.logical_and(np.logical_and(stop, ok), cv), 1.0, conv)
    aa = np.abs(al)
    peak_a = np.where(np.logical_and(alive, aa > peak_a), aa, peak_a)
    ins = inside(d2, dth, pose_pos, pose_ang)
    reach_p = np.where(np.logical_and(np.logical_and(alive, ins), reach_p < 0.0), fstep, reach_p)
    last_p = np.where(np.logical_and(alive, np.logical_not(ins)), fstep, last_p)
    ta = np.maximum(np.abs(tau_r), np.abs(tau_l))
    peak_t = np.where(np.logical_and(go, ta > peak_t), ta, peak_t)
    int_t2 = int_t2 + np.where(go, dt * (tau_r * tau_r + tau_l * tau_l), 0.0)
    later = np.logical_and(go, np.logical_not(first))
    tv_r = tv_r + np.where(later, np.abs(tau_r - prev_r), 0.0)
    tv_l = tv_l + np.where(later, np.abs(tau_l - prev_l), 0.0)
    return go, d2, (code, te, conv, peak_a, peak_t, int_t2, tv_r, tv_l, tau_r, tau_l, reach_p, last_p)


def tolerance_step(d2, tol2, alive, fstep, reach, last):
    """First step inside (``reach``) and last step outside (``last``) a position tolerance."""
    inner = d2 < tol2
    reach = np.where(np.logical_and(np.logical_and(alive, inner), reach < 0.0), fstep, reach)
    last = np.where(np.logical_and(alive, np.logical_not(inner)), fstep, last)
    return reach, last
