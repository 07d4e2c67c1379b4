"""The numeric formulas, written once.

Every function here is plain arithmetic on scalars or NumPy arrays (``np.sin``, ``np.sign``,
``np.floor``...), with the state passed component by component.  The same source therefore
serves two paths:

* the NumPy path (:mod:`mipctl.models`, :mod:`mipctl.transforms`, :mod:`mipctl.controllers`)
  calls these functions on arrays of any leading shape (vectorised batches);
* the compiled path (:mod:`mipctl.engine.compiled`) wraps the very same functions with
  ``numba.njit`` and calls them on scalars inside its RK4 loop.

A test holds the two paths equal; another holds :func:`accelerations` equal to the symbolic
derivation in :mod:`mipctl.derivation`.

Parameter vector ``P`` (built by :meth:`mipctl.Params.as_array`):
``P = (b1, b2, b3, b4, b5, R, b, g, M_b, c_z)``.
"""

from __future__ import annotations

import numpy as np

HALF_PI = 0.5 * np.pi


def accelerations(al, ald, v, thd, tau_r, tau_l, P, extra):
    """(θ̈, v̇, α̈) of the MIP.

    ``extra = 0.0`` gives the paper's model, eq. (1)-(2) (Pathak, Franch & Agrawal 2005);
    ``extra = 1.0`` adds the two terms that model omits (see ``docs/model.md``):

    * ``b5 sinα θ̇²`` in the forward equation: the centripetal force of the body's centre of
      mass, which sits ``c_z sinα`` ahead of the axle when the robot turns;
    * ``b5 sinα v θ̇`` in the yaw equation: its power-conserving partner (the yaw moment of
      the lateral momentum ``M_b c_z sinα θ̇`` carried along at speed ``v``).

    Equations solved (c = cos α, s = sin α, τ = τ_r + τ_l)::

        b3 v̇ + b5 c α̈ = b5 s (α̇² + extra·θ̇²) + τ / R
        b5 c v̇ + b2 α̈ = b1 s c θ̇² + b5 g s − τ
        (b4 + b1 s²) θ̈ = b (τ_r − τ_l) / R − b1 sin2α α̇ θ̇ − extra·b5 s v θ̇
    """
    b1 = P[0]
    b2 = P[1]
    b3 = P[2]
    b4 = P[3]
    b5 = P[4]
    R = P[5]
    b = P[6]
    g = P[7]
    s = np.sin(al)
    c = np.cos(al)
    tau = tau_r + tau_l
    rhs_v = b5 * s * (ald * ald + extra * thd * thd) + tau / R
    rhs_a = b1 * s * c * thd * thd + b5 * g * s - tau
    T1 = b2 * b3 - b5 * b5 * c * c
    vd = (b2 * rhs_v - b5 * c * rhs_a) / T1
    aldd = (b3 * rhs_a - b5 * c * rhs_v) / T1
    T2 = b4 + b1 * s * s
    thdd = (b * (tau_r - tau_l) / R - 2.0 * b1 * s * c * ald * thd - extra * b5 * s * v * thd) / T2
    return thdd, vd, aldd


def energy(al, ald, v, thd, P):
    """Total mechanical energy (kinetic + potential, zero at the axle height)."""
    b1 = P[0]
    b2 = P[1]
    b3 = P[2]
    b4 = P[3]
    b5 = P[4]
    g = P[7]
    s = np.sin(al)
    c = np.cos(al)
    kin = 0.5 * b3 * v * v + b5 * c * v * ald + 0.5 * b2 * ald * ald + 0.5 * (b4 + b1 * s * s) * thd * thd
    return kin + b5 * g * c


def push_jump(al, impulse, height, yaw, P):
    """(Δα̇, Δv, Δθ̇) of an impulsive push [rad/s, m/s, rad/s]: the horizontal impulse
    ``impulse`` [N s] along the heading at ``height`` [m] above the axle on the body's axis,
    and the yaw impulse ``yaw`` [N m s].

    The jump of the velocities q̇ = (α̇, v, θ̇) at fixed q is Δq̇ = M(q)⁻¹ Jᵀ P̂, with M the mass
    matrix of the kinetic energy of :func:`energy` (rolling without slip)::

        M = [[b2, b5 c, 0], [b5 c, b3, 0], [0, 0, b4 + b1 s²]]

    and the generalized impulse Jᵀ P̂ = (impulse · height · c, impulse, yaw): the point pushed
    moves forward at v + height · c · α̇ (``docs/model.md``, "Impulses").
    """
    return impulse_jump(al, impulse, impulse * height, yaw, P)


def impulse_jump(al, impulse, moment, yaw, P):
    """:func:`push_jump` of the generalized impulse (moment · cos α, impulse, yaw): ``moment``
    [N m s] = Σ impulse · height of the pushes at one instant (the sum of several pushes is one)."""
    b1 = P[0]
    b2 = P[1]
    b3 = P[2]
    b4 = P[3]
    b5 = P[4]
    s = np.sin(al)
    c = np.cos(al)
    T1 = b2 * b3 - b5 * b5 * c * c
    d_ald = c * (b3 * moment - b5 * impulse) / T1
    d_v = (b2 * impulse - b5 * moment * c * c) / T1
    return d_ald, d_v, yaw / (b4 + b1 * s * s)


def pfl_torques(al, ald, v, thd, u1, u2, P, extra):
    """Torques (τ_r, τ_l) that give θ̈ = u1 and α̈ = u2 exactly.

    With ``extra = 0`` this is the exact inverse of the paper's input transformation (5);
    with ``extra = 1`` it linearises the complete model instead.  Derived from (5), not
    transcribed from (29): see ``docs/transcription.md``.
    """
    b1 = P[0]
    b2 = P[1]
    b3 = P[2]
    b4 = P[3]
    b5 = P[4]
    R = P[5]
    b = P[6]
    g = P[7]
    s = np.sin(al)
    c = np.cos(al)
    T1 = b2 * b3 - b5 * b5 * c * c
    T2 = b4 + b1 * s * s
    diff = R / b * (T2 * u1 + 2.0 * b1 * s * c * ald * thd + extra * b5 * s * v * thd)
    total = R * (b3 * b1 * s * c * thd * thd + b3 * b5 * g * s
                 - b5 * b5 * s * c * (ald * ald + extra * thd * thd) - T1 * u2) / (b3 * R + b5 * c)
    return 0.5 * (total + diff), 0.5 * (total - diff)


def paper_inputs(al, ald, v, thd, tau_r, tau_l, P):
    """The paper's input transformation (5): (u1, u2) = (θ̈, α̈) of the paper's model."""
    thdd, vd, aldd = accelerations(al, ald, v, thd, tau_r, tau_l, P, 0.0)
    return thdd, aldd


def to_z(x, y, th, al, ald, v, thd):
    """State transformation (4): z = (θ, x cosθ + y sinθ, x sinθ − y cosθ, θ̇, v, α, α̇)."""
    c = np.cos(th)
    s = np.sin(th)
    return th, x * c + y * s, x * s - y * c, thd, v, al, ald


def from_z(z1, z2, z3, z4, z5, z6, z7):
    """Inverse of (4): (x, y) = R(z1)·(z2, −z3) with the rotation by θ = z1."""
    c = np.cos(z1)
    s = np.sin(z1)
    return z2 * c + z3 * s, z2 * s - z3 * c, z1, z6, z7, z5, z4


def theta_ref(x, y):
    """Homing reference (16): θ_ref = tan⁻¹(y / x) in [−π/2, π/2), and 0 at the origin.

    ``arctan2`` folded by π reproduces the single-argument arctangent of (15)-(16) (the robot
    is aligned with the line through the target, facing either way) without dividing by x.
    """
    t = np.arctan2(y, x)
    return t - np.pi * np.floor((t + HALF_PI) / np.pi)


def paper_law(x, y, th, al, ald, v, thd, K, stage):
    """The paper's control laws in z-coordinates, returning (u1, u2).

    ``K = (k1, ..., k6)``; ``stage`` 0 = homing (17), 1 = moving toward the target (24),
    2 = integrated controller (28) (= (17a) with the stopping law (27)).
    """
    z1, z2, z3, z4, z5, z6, z7 = to_z(x, y, th, al, ald, v, thd)
    return paper_law_z(z1, z2, z4, z5, z6, z7, theta_ref(x, y), K, stage)


def paper_law_z(z1, z2, z4, z5, z6, z7, th_ref, K, stage):
    """:func:`paper_law` on the z-coordinates (4) it uses and θ_ref (16): (17), (24), (28)."""
    u1 = -K[0] * (z1 - th_ref) - K[1] * z4
    u2 = -K[2] * z6 - K[3] * z7
    u2 = np.where(stage >= 1, u2 - K[4] * np.sign(z2), u2)
    u2 = np.where(stage >= 2, u2 - K[5] * np.sign(z5), u2)
    return u1, u2


def to_goal_frame(x, y, th, xd, yd, thd_goal):
    """Pose relative to the goal (x_d, y_d, θ_d): the change of frame that lets the paper's
    origin-stabilising laws drive to any goal pose."""
    return goal_frame(x, y, th, xd, yd, thd_goal, np.cos(thd_goal), np.sin(thd_goal))


def goal_frame(x, y, th, xd, yd, thd_goal, c, s):
    """:func:`to_goal_frame` with ``c``, ``s`` = cos θ_d, sin θ_d given (the control laws carry
    them in their parameter vector: computed once per run, not at every evaluation)."""
    dx = x - xd
    dy = y - yd
    return c * dx + s * dy, -s * dx + c * dy, th - thd_goal
