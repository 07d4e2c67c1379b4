"""The built-in control laws as kernels: one source for the NumPy path, numba and generated C.

Every law has the same signature::

    law(t, x, y, th, al, ald, v, thd, C, Z) -> (tau_r, tau_l, z0, ..., z11)
    init(t, x, y, th, al, ald, v, thd, C) -> (z0, ..., z11)

``(x, ..., thd)`` is the state the controller sees (the measured state), ``C`` the law's parameter vector (its
layout: the ``*_C`` index constants below, filled by the controller classes of :mod:`mipctl.controllers`), ``Z`` its
internal state: :data:`NZ` numbers, zero for the stateless laws.  ``init`` gives ``Z`` before the first call of a run;
``law`` returns the torques and the next ``Z``.  Both work element-wise on scalars or on arrays of rows (``C[i]`` may
then be a scalar or one value per row).

The laws act in the goal frame (:func:`~mipctl._kernels.dynamics.goal_frame`): the goal ``(x_d, y_d, θ_d)`` is part
of ``C``, and so are cos θ_d and sin θ_d (:func:`goal_trig`, at the index of :data:`GOAL_SLOTS`), computed once per
run by whoever fills ``C`` instead of at every evaluation: the controller classes on the NumPy path, the compiled loop
with its own functions (:func:`mipctl.engine.passes.goal_trig_pass`).  Angles are wrapped by :func:`wrap_angle` (one
definition for the whole package).  No Python ``if`` on a value, selects with ``np.where``, no division that can see
0/0 (the NumPy path raises on floating-point warnings in tests).
"""

from __future__ import annotations

import numpy as np

from .dynamics import goal_frame, paper_law_z, pfl_torques, theta_ref

#: size of every law's internal state Z
NZ = 12
TWO_PI = 2.0 * np.pi


def wrap_angle(a):
    """Angle wrapped into [−π, π): ``a − 2π ⌊(a + π)/2π⌋`` (the one definition of mipctl)."""
    return a - TWO_PI * np.floor((a + np.pi) / TWO_PI)


def polar_goal_coordinates(x, y, th):
    """(e, γ, δ) of a pose seen from the goal frame (goal at the origin, heading 0).

    ``e`` distance to the goal; ``ψ = atan2(−y, −x)`` direction from the robot to the goal (written ``0 − y``,
    ``0 − x`` so that no negative zero reaches atan2); ``γ = ψ − θ`` its bearing from the robot's heading; ``δ = ψ``
    its angle from the goal heading.  Kinematics: ė = −v cosγ, γ̇ = −ω + v sinγ / e, δ̇ = v sinγ / e.
    """
    e = np.sqrt(x * x + y * y)
    psi = np.arctan2(0.0 - y, 0.0 - x)
    return e, wrap_angle(psi - th), wrap_angle(psi)


def distance_to_go(x, y, th):
    """d = −(x cosθ + y sinθ) = e cosγ: distance to the goal along the heading (goal frame)."""
    return 0.0 - (x * np.cos(th) + y * np.sin(th))


def bearing_trig(x, y, th, e, d):
    """(cos γ, sin γ) of the bearing γ of :func:`polar_goal_coordinates` (``e`` its distance, ``d`` the
    :func:`distance_to_go`), from the heading's cosine and sine instead of trigonometric functions of γ:
    cos γ = d / e, sin γ = (x sinθ − y cosθ) / e; at the goal itself (e = 0, ψ = 0) γ = −θ."""
    c = np.cos(th)
    s = np.sin(th)
    pos = e > 0.0
    ie = 1.0 / np.where(pos, e, 1.0)
    return np.where(pos, d * ie, c), np.where(pos, (x * s - y * c) * ie, 0.0 - s)


def goal_trig(th_d):
    """(cos θ_d, sin θ_d) of the goal heading: the entries of ``C`` at ``GOAL_SLOTS[law][1]``."""
    return np.cos(th_d), np.sin(th_d)


def _zeros12(t):
    z = 0.0 * t
    return z, z, z, z, z, z, z, z, z, z, z, z


# ============================================================================ paper (28)
#: layout of the paper controller's C: P (10), gains k1..k6, stage, goal (3), extra, goal trig (2)
PA_P, PA_K, PA_STAGE, PA_GOAL, PA_EXTRA, PA_TRIG, PA_N = 0, 10, 16, 17, 20, 21, 23


def paper_init(t, x, y, th, al, ald, v, thd, C):
    """The paper's controller has no internal state."""
    return _zeros12(t)


def paper_controller(t, x, y, th, al, ald, v, thd, C, Z):
    """The paper's laws (17)/(24)/(28) in the goal frame, applied through the exact inverse
    of (5) (``extra`` = 0, as published in (29)) or of the complete model (``extra`` = 1)."""
    xr, yr, thr = goal_frame(x, y, th, C[PA_GOAL], C[PA_GOAL + 1], C[PA_GOAL + 2], C[PA_TRIG], C[PA_TRIG + 1])
    K = (C[PA_K], C[PA_K + 1], C[PA_K + 2], C[PA_K + 3], C[PA_K + 4], C[PA_K + 5])
    # z2 of (4) in the goal frame = −(distance to go), from the world heading (rotation invariance)
    z2 = 0.0 - distance_to_go(x - C[PA_GOAL], y - C[PA_GOAL + 1], th)
    u1, u2 = paper_law_z(thr, z2, thd, v, al, ald, theta_ref(xr, yr), K, C[PA_STAGE])
    P = (C[0], C[1], C[2], C[3], C[4], C[5], C[6], C[7], C[8], C[9])
    tr, tl = pfl_torques(al, ald, v, thd, u1, u2, P, C[PA_EXTRA])
    return (tr, tl, Z[0], Z[1], Z[2], Z[3], Z[4], Z[5], Z[6], Z[7], Z[8], Z[9], Z[10], Z[11])


# ============================================================================ posture
#: layout of the posture controller's C (see :class:`mipctl.controllers.PostureGains`)
(PO_GOAL, PO_VMAX, PO_AMAX, PO_VSAT, PO_KGAM, PO_H, PO_OMAX, PO_KAPPA, PO_EPS, PO_KTH, PO_KOM, PO_LDOB, PO_WMAX,
 PO_LPOSE, PO_KRHO, PO_KLQR, PO_TRIG, PO_RFIN, PO_FHYS, PO_RATE, PO_N) = (10, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22,
                                                                         23, 24, 25, 26, 27, 31, 33, 34, 35, 36)


def speed_profile(d, k_rho, a_max, v_max):
    """φ(d): speed toward the goal for a signed distance to go ``d``: ``sign(d) (sqrt(2 a |d| + c²) − c)`` with
    ``c = a/k_ρ`` — slope k_ρ at d = 0 and constant braking demand ``φ φ' ≤ a`` far from it — softly capped at v_max.
    """
    c = a_max / k_rho
    phi = np.sign(d) * (np.sqrt(2.0 * a_max * np.abs(d) + c * c) - c)
    return v_max * np.tanh(phi / v_max)


def _aicardi(k_gamma, h, gam, dlt, cs, gamma1, cg):
    """Ω = k_γ γ + γ1 cosγ sinγ (γ + hδ)/γ, with its limit at γ = 0 (``cs`` = γ1 cosγ sinγ)."""
    nz = gam != 0.0
    ratio = np.where(nz, cs / np.where(nz, gam, 1.0), gamma1 * cg)
    return k_gamma * gam + ratio * (gam + h * dlt)


def posture_references(x, y, th, m, C):
    """(v_d, ω_d) of the kinematic posture law (Aicardi et al. 1995, ``docs/posture.md``) for a pose in the
    world frame; ``m`` ∈ [0, 1] the weight of the final mode (``posture_controller``):
    it fades the bearing terms out, leaving the heading regulation and the speed profile along the heading."""
    xr, yr, thr = goal_frame(x, y, th, C[PO_GOAL], C[PO_GOAL + 1], C[PO_GOAL + 2], C[PO_TRIG], C[PO_TRIG + 1])
    k_rho = C[PO_KRHO]
    k_gamma = C[PO_KGAM]
    h = C[PO_H]
    kappa = C[PO_KAPPA]
    eps = C[PO_EPS]
    e, gam, dlt = polar_goal_coordinates(xr, yr, thr)
    d = distance_to_go(xr, yr, thr)
    cg, sg = bearing_trig(xr, yr, thr, e, d)
    v0 = speed_profile(d, k_rho, C[PO_AMAX], C[PO_VMAX])
    big = np.abs(d) > 1e-9
    gamma1 = np.where(big, v0 / np.where(big, d, 1.0), k_rho)
    cs = gamma1 * cg * sg
    om = _aicardi(k_gamma, h, gam, dlt, cs, gamma1, cg)
    e2 = e * e
    w = np.where(eps > 0.0, e2 / np.where(eps > 0.0, e2 + eps * eps, 1.0), 1.0)
    # the same law for the robot driven backwards (heading θ + π, goal heading θ_d + π), blended by the forward
    # weight wf; its bias 0.5 w² prefers driving forward when the goal is sideways, fading within the hand-over radius
    om_rev = _aicardi(k_gamma, h, wrap_angle(gam - np.pi), wrap_angle(dlt - np.pi), cs, gamma1, cg)
    kap = np.where(kappa > 0.0, kappa, 1.0)
    wf = 0.5 * (1.0 + np.tanh(cg / kap + 0.5 * w * w))
    om = np.where(kappa > 0.0, wf * om + (1.0 - wf) * om_rev, om)
    om_b = w * om - (1.0 - w) * C[PO_KTH] * wrap_angle(thr)
    om = om_b - m * w * (om + C[PO_KTH] * wrap_angle(thr))    # = the same with w(1 − m) for w
    q = om / C[PO_OMAX]
    q2 = q * q
    sigma = 1.0 / np.sqrt(np.sqrt(1.0 + q2 * q2))
    return sigma * v0, sigma * om


def disturbance_observer(rate, z_rate, z_w, u, h, lam, wmax):
    """One explicit-Euler step over ``h`` of the observer of ``d(rate)/dt = u + w`` (w a slowly varying
    disturbance, ``rate`` measured): double pole at −lam, ŵ clamped at ±wmax → (rate estimate, ŵ)."""
    e = rate - z_rate
    return z_rate + h * (u + z_w + 2.0 * lam * e), clamp(z_w + h * lam * lam * e, wmax)


def posture_init(t, x, y, th, al, ald, v, thd, C):
    """Observers at the first sample: Z = (t, x̂, ŷ, θ̂, θ̇̂, ŵ_θ, α̇̂, ŵ_α, u1, u2, m, latch); the final mode off."""
    z = 0.0 * t
    return t, x, y, th, thd, z, ald, z, z, z, z, z


def posture_controller(t, x, y, th, al, ald, v, thd, C, Z):
    """The posture controller (``docs/posture.md``): observers advanced to ``t``, the kinematic law, the speed/yaw-rate
    loops, partial feedback linearisation of the complete model.  Observers: disturbance observers on θ̈ = u1 + w_θ
    and α̈ = u2 + w_α (double pole at −l_dob, ŵ clamped at ±w_max) and a kinematic pose observer of (x, y, θ) driven
    by the measured v and θ̇ (gain l_pose; unused when 0), by explicit Euler over h = t − t_last (0 when called again
    at the same time); so is the final mode: its weight m ramps at 1/t_final toward the latch held since the last
    call, then the latch follows the distance at t with hysteresis (on within r_final, off beyond final_hysteresis ×
    r_final; never with r_final = 0), by clamps, not a select (a branch in the compiled builds would change how the
    rest of the law compiles: with r_final = 0 its numbers are those of the law without the mode, bit for bit).
    """
    h = np.maximum(t - Z[0], 0.0)
    lp = C[PO_LPOSE]
    # disturbance observers (with l_dob = 0, ŵ stays 0 and nothing is cancelled)
    o0, o1 = disturbance_observer(thd, Z[4], Z[5], Z[8], h, C[PO_LDOB], C[PO_WMAX])
    o2, o3 = disturbance_observer(ald, Z[6], Z[7], Z[9], h, C[PO_LDOB], C[PO_WMAX])
    # pose observer: ẋ = v cosθ, ẏ = v sinθ, θ̇ measured, corrected toward the measured pose
    th_mid = Z[3] + 0.5 * h * thd
    p0 = Z[1] + h * (v * np.cos(th_mid) + lp * (x - Z[1]))
    p1 = Z[2] + h * (v * np.sin(th_mid) + lp * (y - Z[2]))
    p2 = Z[3] + h * (thd + lp * wrap_angle(th - Z[3]))
    use = lp > 0.0
    m = np.minimum(np.maximum(Z[10] + h * (2.0 * Z[11] - 1.0) * C[PO_RATE], 0.0), 1.0)
    px = np.where(use, p0, x)
    py = np.where(use, p1, y)
    v_d, w_d = posture_references(px, py, np.where(use, p2, th), m, C)
    dx = px - C[PO_GOAL]
    dy = py - C[PO_GOAL + 1]
    r2 = C[PO_RFIN] * C[PO_RFIN] * (1.0 + Z[11] * (C[PO_FHYS] * C[PO_FHYS] - 1.0))     # the latch's radius²
    on = np.minimum(np.maximum((r2 - (dx * dx + dy * dy)) * 1e30, 0.0), 1.0)    # 1 inside, 0 outside: no select
    u1 = C[PO_KOM] * (w_d - thd) - o1
    vs = C[PO_VSAT]
    # = −(K_p p + K_v v + K_α α + K_α̇ α̇) with p = −v_d/k_ρ, the velocity error saturated
    u2 = 0.0 - (C[PO_KLQR + 1] * vs * np.tanh((v - v_d) / vs) + C[PO_KLQR + 2] * al + C[PO_KLQR + 3] * ald) - o3
    P = (C[0], C[1], C[2], C[3], C[4], C[5], C[6], C[7], C[8], C[9])
    tr, tl = pfl_torques(al, ald, v, thd, u1, u2, P, 1.0)
    return (tr, tl, np.maximum(t, Z[0]), p0, p1, p2, o0, o1, o2, o3, u1, u2, m, on)


# ============================================================================ LQR baseline, basic
#: layout of the basic LQR controller's C: goal (3), K (2×4, row-major), outer-loop gains, goal trig (2)
(LQ_GOAL, LQ_K, LQ_KV, LQ_VMAX, LQ_KW, LQ_WMAX, LQ_RIN, LQ_ROUT, LQ_VSTOP, LQ_TRIG,
 LQ_N) = (0, 3, 11, 12, 13, 14, 15, 16, 17, 18, 20)


def lqr_basic_init(t, x, y, th, al, ald, v, thd, C):
    """Z[0] = 1 in the final-rotation mode (starts in go-to-goal)."""
    return _zeros12(t)


def lqr_basic_controller(t, x, y, th, al, ald, v, thd, C, Z):
    """LQR about upright on (α, α̇, v − v_ref, θ̇ − ω_ref) with a switching go-to-goal outer
    loop (``mipctl.controllers.lqr_basic``): the mode (Z[0]) latches with hysteresis."""
    xr, yr, thr = goal_frame(x, y, th, C[LQ_GOAL], C[LQ_GOAL + 1], C[LQ_GOAL + 2], C[LQ_TRIG], C[LQ_TRIG + 1])
    e, gam, dlt = polar_goal_coordinates(xr, yr, thr)
    final = np.where(Z[0] > 0.5, e < C[LQ_ROUT], (e < C[LQ_RIN]) & (np.abs(v) < C[LQ_VSTOP]))
    d = distance_to_go(xr, yr, thr)
    vmax = C[LQ_VMAX]
    wmax = C[LQ_WMAX]
    v_ref = vmax * np.tanh(C[LQ_KV] * d / vmax)
    gam_f = 0.5 * wrap_angle(2.0 * gam)      # drive forward or backward, whichever is closer
    w_go = wmax * np.tanh(C[LQ_KW] * gam_f / wmax)
    w_fin = 0.0 - wmax * np.tanh(C[LQ_KW] * wrap_angle(thr) / wmax)
    w_ref = np.where(final, w_fin, w_go)
    ev = v - v_ref
    ew = thd - w_ref
    k = LQ_K
    tr = 0.0 - (C[k] * al + C[k + 1] * ald + C[k + 2] * ev + C[k + 3] * ew)
    tl = 0.0 - (C[k + 4] * al + C[k + 5] * ald + C[k + 6] * ev + C[k + 7] * ew)
    zf = np.where(final, 1.0, 0.0)
    return (tr, tl, zf, Z[1], Z[2], Z[3], Z[4], Z[5], Z[6], Z[7], Z[8], Z[9], Z[10], Z[11])


# ============================================================================ Pathak et al. (2005), basic
#: layout of the basic Pathak controller's C: P (10), goal (3), gains, goal trig (2)
(PK_GOAL, PK_K1, PK_K2, PK_K3, PK_K4, PK_KV, PK_AMAX, PK_KP, PK_VMAX, PK_RIN, PK_ROUT, PK_VSTOP, PK_TRIG,
 PK_N) = (10, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 26)


def pathak_basic_init(t, x, y, th, al, ald, v, thd, C):
    """Z[0] = 1 in the rotate-in-place mode (starts driving)."""
    return _zeros12(t)


def pathak_basic_controller(t, x, y, th, al, ald, v, thd, C, Z):
    """The two-level PFL controller reconstructed from Pathak, Franch & Agrawal (2005)
    (``mipctl.controllers.pathak_basic``): heading and pitch ("pedalling") loops on the paper's
    model (5), a drive / rotate-in-place position level latched with hysteresis (Z[0])."""
    xr, yr, thr = goal_frame(x, y, th, C[PK_GOAL], C[PK_GOAL + 1], C[PK_GOAL + 2], C[PK_TRIG], C[PK_TRIG + 1])
    e = np.sqrt(xr * xr + yr * yr)
    rot = np.where(Z[0] > 0.5, e < C[PK_ROUT], (e < C[PK_RIN]) & (np.abs(v) < C[PK_VSTOP]))
    d = distance_to_go(xr, yr, thr)
    bearing = np.arctan2(0.0 - yr, 0.0 - xr)
    # face the goal forward or backward, whichever needs the smaller turn
    th_line = thr + 0.5 * wrap_angle(2.0 * (bearing - thr))
    th_ref = np.where(rot, 0.0, th_line)
    kp = C[PK_KP]
    vmax = C[PK_VMAX]
    v_ref = np.where(rot, kp * d, vmax * np.tanh(kp * d / vmax))
    u1 = 0.0 - C[PK_K1] * wrap_angle(thr - th_ref) - C[PK_K2] * thd
    amax = C[PK_AMAX]
    a_ref = amax * np.tanh(C[PK_KV] * (v_ref - v) / amax)
    u2 = 0.0 - C[PK_K3] * (al - a_ref) - C[PK_K4] * ald
    P = (C[0], C[1], C[2], C[3], C[4], C[5], C[6], C[7], C[8], C[9])
    tr, tl = pfl_torques(al, ald, v, thd, u1, u2, P, 0.0)
    zr = np.where(rot, 1.0, 0.0)
    return (tr, tl, zr, Z[1], Z[2], Z[3], Z[4], Z[5], Z[6], Z[7], Z[8], Z[9], Z[10], Z[11])


# ============================================================================ the baselines' approach
def approach_errors(xr, yr, thr, h, eps):
    """(d, e, e_θ) of a pose in the goal frame: the distance to go along the heading (:func:`distance_to_go`), the
    distance, and the heading error of the approach::

        e_θ = −w cos γ_f (γ_f + h δ_f) + (1 − w) wrap(θ̃),   w = e²/(e² + ε²)

    with γ_f the bearing γ of the goal (:func:`polar_goal_coordinates`) folded into [−π/2, π/2) (the axis turns to
    the goal forward or backward, whichever is closer) and δ_f = wrap(θ̃ + γ_f) the direction of the goal from the
    robot, against the goal heading, folded alike.  Far away (w → 1) ``ω = −k e_θ`` is the polar go-to-pose law of
    Astolfi (ω = k_α γ + k_β β with β = −δ, k_β = −h k_α), which brings the robot onto the goal along the goal
    heading, weighted by cos γ_f so that it fades where the goal is abeam (where the fold turns forward into
    backward); within about ε (w → 0) the error is the heading error θ̃: no mode, the robot turns to the goal
    heading wherever it stops, the nearer the more.
    """
    e, gam, dlt = polar_goal_coordinates(xr, yr, thr)
    d = distance_to_go(xr, yr, thr)
    gf = 0.5 * wrap_angle(2.0 * gam)
    df = wrap_angle(thr + gf)
    e2 = e * e
    den = e2 + eps * eps
    pos = den > 0.0
    w = np.where(pos, e2 / np.where(pos, den, 1.0), 1.0)
    return d, e, (1.0 - w) * wrap_angle(thr) - w * np.cos(gf) * (gf + h * df)


def clamp(a, bound):
    """``a`` limited to [−bound, bound]."""
    return np.minimum(np.maximum(a, 0.0 - bound), bound)


def dead_zone(a, band):
    """``a − clamp(a, band)``: zero within ±band, ``a ∓ band`` beyond."""
    return a - clamp(a, band)


def near_goal(e, dt, r):
    """The integrators' step: ``dt r²/(r² + e²)`` — they integrate within about r of the goal."""
    r2 = r * r
    return dt * r2 / (r2 + e * e)


# ============================================================================ LQR with integral action
#: layout of the LQR controller's C: goal (3), goal trig (2), the per-wheel gains on (ξ_p, v, α, α̇ | ξ_ψ, θ̇) at α = 0
#: (6) and at α = α_s (6), α_s, k_ρ = k_p/k_v and k_ψ/k_ω of the gain at α = 0, the outer loop, the integrators, τ_max
(LI_GOAL, LI_TRIG, LI_K0, LI_K1, LI_ASCH, LI_KRHO, LI_KPSI, LI_AMAX, LI_VMAX, LI_VSAT, LI_WMAX, LI_H, LI_EPS,
 LI_RINT, LI_XIP, LI_XIS, LI_TMAX, LI_DBP, LI_DBS, LI_N) = (0, 3, 5, 11, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27,
                                                           28, 29, 30, 31, 32)


def lqr_init(t, x, y, th, al, ald, v, thd, C):
    """Z = (t of the last call, ξ_p, ξ_ψ, 0, ...): the integrators start empty."""
    z = 0.0 * t
    return t + z, z, z, z, z, z, z, z, z, z, z, z


def scheduled_gain(k0, k1, s):
    """A gain of the lqr law interpolated by s = min((α/α_s)², 1) from ``k0`` at α = 0 to ``k1`` at α = α_s."""
    return k0 + s * (k1 - k0)


def lqr_controller(t, x, y, th, al, ald, v, thd, C, Z):
    """LQR with integral action (LQI) on the position along the heading p and the heading ψ,
    gains scheduled over α, references saturated far from the goal (``mipctl.controllers.lqr``)::

        v_ref = φ(d), slope k_ρ = k_p/k_v;  ω_ref = −ω_max tanh((k_ψ/k_ω) e_θ/ω_max)  (:func:`approach_errors`)
        p = −v_ref/k_ρ, ψ = −ω_ref k_ω/k_ψ (= −d and e_θ near the goal);  ξ̇_p = g p, ξ̇_ψ = g ψ
        τ_r,l = −(k_ξp ξ_p + k_v v_sat tanh((v − v_ref)/v_sat) + k_α α + k_α̇ α̇) ∓ (k_ξψ ξ_ψ + k_ω (θ̇ − ω_ref))

    limited to ±τ_max.  Anti-windup: the integrators advance over t − t_last weighted by :func:`near_goal`
    (g), are clamped at ±ξ_max and hold while a wheel's command exceeds τ_max; :func:`scheduled_gain`.
    """
    xr, yr, thr = goal_frame(x, y, th, C[LI_GOAL], C[LI_GOAL + 1], C[LI_GOAL + 2], C[LI_TRIG], C[LI_TRIG + 1])
    d, e, eth = approach_errors(xr, yr, thr, C[LI_H], C[LI_EPS])
    k_rho = C[LI_KRHO]
    k_psi = C[LI_KPSI]
    v_ref = speed_profile(d, k_rho, C[LI_AMAX], C[LI_VMAX])
    w_ref = 0.0 - C[LI_WMAX] * np.tanh(k_psi * eth / C[LI_WMAX])
    g = near_goal(e, np.maximum(t - Z[0], 0.0), C[LI_RINT])
    xp = clamp(Z[1] + g * dead_zone(0.0 - v_ref / k_rho, C[LI_DBP]), C[LI_XIP])
    xs = clamp(Z[2] + g * dead_zone(0.0 - w_ref / k_psi, C[LI_DBS]), C[LI_XIS])
    q = al / C[LI_ASCH]
    s = np.minimum(q * q, 1.0)
    K = (scheduled_gain(C[LI_K0], C[LI_K1], s), scheduled_gain(C[LI_K0 + 1], C[LI_K1 + 1], s),
         scheduled_gain(C[LI_K0 + 2], C[LI_K1 + 2], s), scheduled_gain(C[LI_K0 + 3], C[LI_K1 + 3], s),
         scheduled_gain(C[LI_K0 + 4], C[LI_K1 + 4], s), scheduled_gain(C[LI_K0 + 5], C[LI_K1 + 5], s))
    vs = C[LI_VSAT]
    lon = K[0] * xp + K[1] * vs * np.tanh((v - v_ref) / vs) + K[2] * al + K[3] * ald
    yaw = K[4] * xs + K[5] * (thd - w_ref)
    tr = 0.0 - (lon + yaw)
    tl = 0.0 - (lon - yaw)
    tmax = C[LI_TMAX]
    free = (np.abs(tr) < tmax) & (np.abs(tl) < tmax)
    return (clamp(tr, tmax), clamp(tl, tmax), np.maximum(t, Z[0]), np.where(free, xp, Z[1]), np.where(free, xs, Z[2]),
            Z[3], Z[4], Z[5], Z[6], Z[7], Z[8], Z[9], Z[10], Z[11])


# ============================================================================ Pathak et al. (2005), completed
#: layout of the Pathak controller's C: P (10), goal (3), goal trig (2), heading PID, pitch PD, speed PI, the
#: approach, the integrators, the torque limit, the disturbance observers
(PN_GOAL, PN_TRIG, PN_K1, PN_K2, PN_KI, PN_K3, PN_K4, PN_KV, PN_KIV, PN_AMAX, PN_KP, PN_ACC, PN_VMAX, PN_H, PN_EPS,
 PN_RINT, PN_XIT, PN_XIV, PN_TMAX, PN_LDOB, PN_WMAX, PN_N) = (10, 13, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26,
                                                             27, 28, 29, 30, 31, 32, 33, 34)


def pathak_init(t, x, y, th, al, ald, v, thd, C):
    """Z = (t of the last call, ξ_θ, ξ_v, θ̇̂, ŵ_θ, α̇̂, ŵ_α, u1, u2, 0, ...): the rates measured, the rest 0."""
    z = 0.0 * t
    return t + z, z, z, thd + z, z, ald + z, z, z, z, z, z, z


def pathak_controller(t, x, y, th, al, ald, v, thd, C, Z):
    """Pathak et al.'s two-level PFL controller with disturbance observers and integral action
    (``mipctl.controllers.pathak``): PFL of the paper's model (5) (θ̈ = u1 + w_θ, α̈ = u2 + w_α)::

        v_ref = φ(d),  ξ̇_θ = g e_θ,  ξ̇_v = g (v_ref − v)     (d, e_θ of :func:`approach_errors`)
        u1 = −k1 e_θ − k2 θ̇ − k_i ξ_θ − ŵ_θ
        α_ref = α_max tanh((k_v (v_ref − v) + k_iv ξ_v)/α_max),  u2 = −k3 (α − α_ref) − k4 α̇ − ŵ_α

    ŵ of :func:`disturbance_observer`, the torques limited to ±τ_max, anti-windup as
    :func:`lqr_controller`'s (g of :func:`near_goal`, clamping, holding while a wheel saturates).
    """
    xr, yr, thr = goal_frame(x, y, th, C[PN_GOAL], C[PN_GOAL + 1], C[PN_GOAL + 2], C[PN_TRIG], C[PN_TRIG + 1])
    d, e, eth = approach_errors(xr, yr, thr, C[PN_H], C[PN_EPS])
    v_ref = speed_profile(d, C[PN_KP], C[PN_ACC], C[PN_VMAX])
    dt = np.maximum(t - Z[0], 0.0)
    rt, wt = disturbance_observer(thd, Z[3], Z[4], Z[7], dt, C[PN_LDOB], C[PN_WMAX])
    ra, wa = disturbance_observer(ald, Z[5], Z[6], Z[8], dt, C[PN_LDOB], C[PN_WMAX])
    g = near_goal(e, dt, C[PN_RINT])
    ev = v_ref - v
    xt = clamp(Z[1] + g * eth, C[PN_XIT])
    xv = clamp(Z[2] + g * ev, C[PN_XIV])
    u1 = 0.0 - C[PN_K1] * eth - C[PN_K2] * thd - C[PN_KI] * xt - wt
    amax = C[PN_AMAX]
    a_ref = amax * np.tanh((C[PN_KV] * ev + C[PN_KIV] * xv) / amax)
    u2 = 0.0 - C[PN_K3] * (al - a_ref) - C[PN_K4] * ald - wa
    P = (C[0], C[1], C[2], C[3], C[4], C[5], C[6], C[7], C[8], C[9])
    tr, tl = pfl_torques(al, ald, v, thd, u1, u2, P, 0.0)
    tmax = C[PN_TMAX]
    free = (np.abs(tr) < tmax) & (np.abs(tl) < tmax)
    return (clamp(tr, tmax), clamp(tl, tmax), np.maximum(t, Z[0]), np.where(free, xt, Z[1]), np.where(free, xv, Z[2]),
            rt, wt, ra, wa, u1, u2, Z[9], Z[10], Z[11])


# ============================================================================ held torque
#: layout of the "held" law's C: (τ_r, τ_l) — an open-loop input (the Gymnasium environment)
HE_N = 2


def held_init(t, x, y, th, al, ald, v, thd, C):
    return _zeros12(t)


def held_torque(t, x, y, th, al, ald, v, thd, C, Z):
    """The torques in C, whatever the state (an agent's action held over the steps)."""
    z = 0.0 * x
    return (C[0] + z, C[1] + z, Z[0], Z[1], Z[2], Z[3], Z[4], Z[5], Z[6], Z[7], Z[8], Z[9], Z[10], Z[11])


#: law name -> (index of the goal (x_d, y_d, θ_d), index of (cos θ_d, sin θ_d)) in its C
GOAL_SLOTS = {"paper": (PA_GOAL, PA_TRIG), "posture": (PO_GOAL, PO_TRIG), "lqr": (LI_GOAL, LI_TRIG), "rl": (0, 3),
              "pathak": (PN_GOAL, PN_TRIG), "lqr-basic": (LQ_GOAL, LQ_TRIG), "pathak-basic": (PK_GOAL, PK_TRIG)}

#: law name -> (law, init, length of C)
LAWS = {
    "paper": ("paper_controller", "paper_init", PA_N),
    "posture": ("posture_controller", "posture_init", PO_N),
    "lqr": ("lqr_controller", "lqr_init", LI_N),
    "pathak": ("pathak_controller", "pathak_init", PN_N),
    "lqr-basic": ("lqr_basic_controller", "lqr_basic_init", LQ_N),
    "pathak-basic": ("pathak_basic_controller", "pathak_basic_init", PK_N),
    "held": ("held_torque", "held_init", HE_N),
    "rl": ("rl_policy", "rl_init", 7),   # the learned policy: mipctl._kernels.mlp, its weights W bound by the engine
}
