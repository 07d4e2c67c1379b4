"""Equations of motion of the MIP derived from first principles (Kane's method).

This module is the single source of truth for the physics of :mod:`mipctl`: the numeric
kernel :func:`mipctl._kernels.accelerations` (``extra=1``, the "complete" model) is tested
against :func:`derive`, and the paper's model, eq. (1)-(3) as printed in the paper (its
section 2), is available symbolically from :func:`paper_symbolic`.

Model (see ``docs/model.md`` for the full write-up)
--------------------------------------------------
Frames
    ``N`` inertial (X, Y, Z up); ``A`` vehicle frame, ``N`` rotated by the heading θ about
    Z (A.x forward, A.y along the axle to the left, A.z up); ``B`` pendulum body, ``A``
    rotated by the pitch α about A.y (so B.z = sinα A.x + cosα A.z: α > 0 puts the body's
    centre of mass ahead of the axle); ``W_r``, ``W_l`` wheels, ``A`` rotated by φ_r, φ_l
    about A.y.
Generalised coordinates
    q = (x, y, θ, α, φ_r, φ_l).  The wheel angles are *absolute*, i.e. measured in the
    vehicle frame A (from the vertical), not relative to the body; the motor shaft angle is
    φ − α.
Generalised speeds
    u = (α̇, v, θ̇ | w, ω_r, ω_l): α̇ = u_α, the axle-midpoint velocity in A,
    v = ẋ cosθ + ẏ sinθ (forward) and w = −ẋ sinθ + ẏ cosθ (lateral), θ̇ = u_θ,
    φ̇_r = ω_r, φ̇_l = ω_l.  Independent: (α̇, v, θ̇); dependent: (w, ω_r, ω_l).
Constraints (nonholonomic)
    The contact point of each wheel (a point of the wheel, R below its centre) has zero
    velocity in N: the forward components give ω_r = (v + bθ̇)/R, ω_l = (v − bθ̇)/R (no
    slip), the lateral components give w = 0 (no side-slip, the same equation for both
    wheels), the vertical components vanish identically.
Bodies
    pendulum body (mass M_b at c_z B.z from the axle midpoint, central inertia
    diag(I_x, I_y, I_z) in B); two wheels (mass M_w at ±b A.y, inertia I_wa about the axle,
    I_wd about any diameter).
Loads
    gravity −m g Z on every body; motor torques τ_r A.y on the right wheel and −τ_r A.y on
    the body, τ_l A.y on the left wheel and −τ_l A.y on the body.  The right wheel sits at
    −b A.y, so τ_r − τ_l > 0 turns the robot counter-clockwise.

The result, in the ``(α̈, v̇, θ̈)`` form ``M(α) u̇ = F``, is (c = cosα, s = sinα,
τ = τ_r + τ_l, b1..b5 of eq. (3))::

    b2 α̈ + b5 c v̇           = b5 g s + b1 s c θ̇²               − τ
    b5 c α̈ + b3 v̇           = b5 s α̇² + b5 s θ̇²               + τ / R
    (b4 + b1 s²) θ̈         = −2 b1 s c α̇ θ̇ − b5 s v θ̇        + b (τ_r − τ_l) / R

The paper's model (1)-(3) lacks the two terms containing ``b5 s θ̇²`` (forward equation)
and ``b5 s v θ̇`` (yaw equation); :func:`difference_terms` gives the resulting difference
of the explicit accelerations.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import sympy as sp
from sympy.physics import mechanics as me

__all__ = [
    "Derivation",
    "PaperModelSymbolic",
    "PARAM_NAMES",
    "derive",
    "paper_symbolic",
    "b_constants",
    "impulse_jump",
    "lambdify_accelerations",
    "lambdify_energy",
    "difference_terms",
    "symbols",
]

#: Field names of :class:`mipctl.params.Params`, in order; the sympy parameter symbols carry
#: the same names.
PARAM_NAMES = ("M_b", "M_w", "R", "c_z", "b", "g", "I_x", "I_y", "I_z", "I_wd", "I_wa")


@functools.lru_cache(maxsize=1)
def symbols() -> dict[str, sp.Symbol]:
    """The plain (time-free) sympy symbols shared by every expression of this module.

    Keys: the :data:`PARAM_NAMES` (positive real symbols), the state components ``x, y,
    theta, alpha, alpha_dot, v, theta_dot`` (real) and the torques ``tau_r, tau_l`` (real).

    Examples
    --------
    >>> s = symbols()
    >>> s["M_b"], s["alpha_dot"], s["tau_r"]
    (M_b, alpha_dot, tau_r)
    """
    out: dict[str, sp.Symbol] = {n: sp.Symbol(n, positive=True) for n in PARAM_NAMES}
    for n in ("x", "y", "theta", "alpha", "alpha_dot", "v", "theta_dot", "tau_r", "tau_l"):
        out[n] = sp.Symbol(n, real=True)
    return out


def b_constants() -> dict[str, sp.Expr]:
    """The lumped constants b1..b5 of eq. (3) in terms of the physical parameter symbols.

    Examples
    --------
    >>> b_constants()["b5"]
    M_b*c_z
    """
    s = symbols()
    M_b, M_w, R, c_z, b = s["M_b"], s["M_w"], s["R"], s["c_z"], s["b"]
    I_x, I_y, I_z, I_wd, I_wa = s["I_x"], s["I_y"], s["I_z"], s["I_wd"], s["I_wa"]
    return {
        "b1": M_b * c_z**2 + I_x - I_z,
        "b2": M_b * c_z**2 + I_y,
        "b3": (M_b * R**2 + 2 * (I_wa + M_w * R**2)) / R**2,
        "b4": (R**2 * (I_z + 2 * I_wd + 2 * b**2 * M_w) + 2 * b**2 * I_wa) / R**2,
        "b5": M_b * c_z,
    }


# ---------------------------------------------------------------------------- result types
@dataclass(frozen=True, eq=False)
class Derivation:
    """The equations of motion derived by :func:`derive`.

    Attributes
    ----------
    params : dict[str, sympy.Symbol]
        Parameter symbols, keyed (and named) like the fields of :class:`mipctl.Params`.
    x, y, theta, alpha, alpha_dot, v, theta_dot : sympy.Symbol
        State symbols, in the paper's state order (x, y, θ, α, α̇, v, θ̇) of eq. (1).
    tau_r, tau_l : sympy.Symbol
        Motor torques (right, left).
    mass_matrix : sympy.Matrix, shape (3, 3)
        ``M`` of ``M (α̈, v̇, θ̈)ᵀ = forcing`` (rows: Kane's equations for the independent
        speeds α̇, v, θ̇).  Symmetric positive definite.
    forcing : sympy.Matrix, shape (3, 1)
    alpha_ddot, v_dot, theta_ddot : sympy.Expr
        The explicit accelerations (the entries f5 + g5-terms, f6 + g6-terms, f7 + b-terms
        of eq. (1)-(2) for the complete model).
    kinetic, potential, energy : sympy.Expr
        Kinetic energy, potential energy (zero with the body's centre of mass at axle
        height) and their sum, on the constraint manifold.
    input_power : sympy.Expr
        Power of the motor torques, τ_r (φ̇_r − α̇) + τ_l (φ̇_l − α̇): dE/dt = input_power.
    constraints : dict[str, sympy.Expr]
        The dependent speeds solved from the constraints: ``w`` (lateral speed),
        ``phi_r_dot``, ``phi_l_dot`` (absolute wheel rates).
    seconds : float
        Wall time the derivation took.
    """

    params: dict[str, sp.Symbol]
    x: sp.Symbol
    y: sp.Symbol
    theta: sp.Symbol
    alpha: sp.Symbol
    alpha_dot: sp.Symbol
    v: sp.Symbol
    theta_dot: sp.Symbol
    tau_r: sp.Symbol
    tau_l: sp.Symbol
    mass_matrix: sp.Matrix
    forcing: sp.Matrix
    alpha_ddot: sp.Expr
    v_dot: sp.Expr
    theta_ddot: sp.Expr
    kinetic: sp.Expr
    potential: sp.Expr
    energy: sp.Expr
    input_power: sp.Expr
    constraints: dict[str, sp.Expr] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def states(self) -> tuple[sp.Symbol, ...]:
        """(x, y, θ, α, α̇, v, θ̇)."""
        return (self.x, self.y, self.theta, self.alpha, self.alpha_dot, self.v, self.theta_dot)

    @property
    def torques(self) -> tuple[sp.Symbol, sp.Symbol]:
        """(τ_r, τ_l)."""
        return (self.tau_r, self.tau_l)

    @property
    def accelerations(self) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
        """(θ̈, v̇, α̈), the order returned by :func:`mipctl._kernels.accelerations`."""
        return (self.theta_ddot, self.v_dot, self.alpha_ddot)


@dataclass(frozen=True, eq=False)
class PaperModelSymbolic:
    """The paper's model, eq. (1)-(3), as printed (f5, f6, f7, g5, g6, T1, T2).

    The g-vectors of (2) are garbled in the paper's text (wrong lengths, T2 for T1); they are
    read from the z-form equations of section 3 (ż4, ż5, ż7 and the input transformation
    (5))::

        g1 = (0, 0, 0, 0, −g5/(R T1), g6/(R T1),  b/(R T2))ᵀ
        g2 = (0, 0, 0, 0, −g5/(R T1), g6/(R T1), −b/(R T2))ᵀ

    and f = (v cosθ, v sinθ, θ̇, α̇, f5, f6, f7)ᵀ (the paper's f prints six entries).

    Attributes
    ----------
    b : dict[str, sympy.Expr]
        b1..b5 of eq. (3) in the physical parameters.
    T1, T2, g5, g6, f5, f6, f7 : sympy.Expr
    alpha_ddot, v_dot, theta_ddot : sympy.Expr
        f5 − g5 τ/(R T1), f6 + g6 τ/(R T1), f7 + b (τ_r − τ_l)/(R T2) with τ = τ_r + τ_l.
    """

    b: dict[str, sp.Expr]
    T1: sp.Expr
    T2: sp.Expr
    g5: sp.Expr
    g6: sp.Expr
    f5: sp.Expr
    f6: sp.Expr
    f7: sp.Expr
    alpha_ddot: sp.Expr
    v_dot: sp.Expr
    theta_ddot: sp.Expr

    @property
    def accelerations(self) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
        """(θ̈, v̇, α̈)."""
        return (self.theta_ddot, self.v_dot, self.alpha_ddot)


# ---------------------------------------------------------------------------- derivation
def _check(ok: bool, what: str) -> None:
    """A consistency check of the derivation (kept under ``python -O``, unlike ``assert``)."""
    if not ok:
        raise RuntimeError(f"MIP derivation: {what}")


def _trig_angles(expr) -> list[sp.Expr]:
    return sorted({a.args[0] for a in expr.atoms(sp.sin, sp.cos)}, key=sp.default_sort_key)


def _simp(expr: sp.Expr) -> sp.Expr:
    """Canonical simplification of a rational function of sines and cosines.

    Every ``sin(k a)``, ``cos(k a)`` is expanded into ``s_a = sin a``, ``c_a = cos a``; the
    numerator and denominator (polynomials in the ``s_a``, ``c_a``) are reduced modulo the
    prime ideal ``(s_a² + c_a² − 1)`` (the generators form a Gröbner basis, so the remainder
    is unique: a polynomial that vanishes identically reduces to 0) and the quotient is
    cancelled.  Much faster than :func:`sympy.trigsimp` on these expressions, and a sound
    zero test: ``_simp(a - b) == 0`` iff a ≡ b.
    """
    expr = sp.expand_trig(sp.sympify(expr))
    angles = _trig_angles(expr)
    if not angles:
        return sp.factor_terms(sp.cancel(expr))
    sub, back, ideal, gens = {}, {}, [], []
    for i, a in enumerate(angles):
        S_, C_ = sp.Dummy(f"s{i}"), sp.Dummy(f"c{i}")
        sub[sp.sin(a)], sub[sp.cos(a)] = S_, C_
        back[S_], back[C_] = sp.sin(a), sp.cos(a)
        ideal.append(C_**2 + S_**2 - 1)
        gens += [C_, S_]
    num, den = sp.fraction(sp.cancel(sp.together(expr.xreplace(sub))))

    def red(p):
        if p == 0:
            return sp.S.Zero
        rest = sorted(p.free_symbols - set(gens), key=sp.default_sort_key)
        _, r = sp.reduced(sp.expand(p), ideal, *gens, *rest, order="lex")
        return r

    num = red(num)
    if num == 0:
        return sp.S.Zero
    den = red(den)
    out = sp.cancel(num / den)
    return sp.factor_terms(out.xreplace(back))


@functools.lru_cache(maxsize=4)
def derive(simplify: bool = True) -> Derivation:
    """Derive the MIP's equations of motion with Kane's method (cached).

    Parameters
    ----------
    simplify : bool, default True
        Bring the solved accelerations to a canonical cancelled form.  With ``False`` they
        are the raw LU solution (equal, but bulkier).  The mass matrix and the forcing are
        always reduced (the wheel angles have to cancel from them, which is checked).

    Returns
    -------
    Derivation

    Notes
    -----
    Coordinates, speeds, constraints, bodies and loads are listed in the module docstring.
    Nothing of the paper's model (1)-(3) is used: the b-constants of eq. (3) appear in the
    result only because the derived mass matrix turns out to be
    ``[[b2, b5 c, 0], [b5 c, b3, 0], [0, 0, b4 + b1 s²]]``.

    Examples
    --------
    >>> d = derive()
    >>> d.mass_matrix[2, 0], d.mass_matrix[0, 2]
    (0, 0)
    """
    t0 = time.perf_counter()
    S = symbols()
    M_b, M_w, R, c_z, b, g = (S[n] for n in ("M_b", "M_w", "R", "c_z", "b", "g"))
    I_x, I_y, I_z, I_wd, I_wa = (S[n] for n in ("I_x", "I_y", "I_z", "I_wd", "I_wa"))
    tau_r, tau_l = S["tau_r"], S["tau_l"]

    # generalised coordinates and speeds (time functions)
    x, y, th, al, ph_r, ph_l = me.dynamicsymbols("x y theta alpha phi_r phi_l")
    u_al, u_v, u_th, u_w, u_r, u_l = me.dynamicsymbols("u_alpha u_v u_theta u_w u_r u_l")
    t = me.dynamicsymbols._t

    # frames
    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", (th, N.z))
    A.set_ang_vel(N, u_th * N.z)
    Bf = A.orientnew("B", "Axis", (al, A.y))
    Bf.set_ang_vel(A, u_al * A.y)
    Wr = A.orientnew("W_r", "Axis", (ph_r, A.y))
    Wr.set_ang_vel(A, u_r * A.y)
    Wl = A.orientnew("W_l", "Axis", (ph_l, A.y))
    Wl.set_ang_vel(A, u_l * A.y)

    # points: axle midpoint O at height R, wheel centres, body COM, contact points
    N0 = me.Point("N_0")
    N0.set_vel(N, 0)
    O = N0.locatenew("O", x * N.x + y * N.y + R * N.z)
    O.set_vel(N, u_v * A.x + u_w * A.y)
    Cr = O.locatenew("C_r", -b * A.y)
    Cl = O.locatenew("C_l", b * A.y)
    G = O.locatenew("G", c_z * Bf.z)
    for P_ in (Cr, Cl):
        P_.v2pt_theory(O, N, A)
    G.v2pt_theory(O, N, Bf)
    Pr = Cr.locatenew("P_r", -R * A.z)
    Pl = Cl.locatenew("P_l", -R * A.z)
    Pr.v2pt_theory(Cr, N, Wr)
    Pl.v2pt_theory(Cl, N, Wl)

    # kinematic differential equations: q̇ in terms of u
    kd = [
        x.diff(t) - (u_v * sp.cos(th) - u_w * sp.sin(th)),
        y.diff(t) - (u_v * sp.sin(th) + u_w * sp.cos(th)),
        th.diff(t) - u_th,
        al.diff(t) - u_al,
        ph_r.diff(t) - u_r,
        ph_l.diff(t) - u_l,
    ]
    # consistency of O's velocity with the position vector (guards the kd equations)
    qd_map = sp.solve(kd, [q.diff(t) for q in (x, y, th, al, ph_r, ph_l)])
    vO_pos = O.pos_from(N0).dt(N).subs(qd_map)
    _check(sp.simplify((vO_pos - O.vel(N)).to_matrix(A)) == sp.zeros(3, 1),
           "velocity of O inconsistent with the kinematic differential equations")

    # nonholonomic constraints: contact points at rest (forward of both wheels, lateral of
    # the right wheel; the left wheel's lateral equation is the same one, checked below)
    vr, vl = Pr.vel(N), Pl.vel(N)
    nh = [vr.dot(A.x), vl.dot(A.x), vr.dot(A.y)]
    dep_sol = sp.solve(nh, [u_w, u_r, u_l], dict=True)[0]
    for leftover in (vl.dot(A.y), vr.dot(A.z), vl.dot(A.z)):
        _check(sp.simplify(leftover.subs(dep_sol)) == 0, f"constraint {leftover} not implied")

    # bodies and loads
    body = me.RigidBody("body", G, Bf, M_b, (me.inertia(Bf, I_x, I_y, I_z), G))
    wheel_r = me.RigidBody("wheel_r", Cr, Wr, M_w, (me.inertia(Wr, I_wd, I_wa, I_wd), Cr))
    wheel_l = me.RigidBody("wheel_l", Cl, Wl, M_w, (me.inertia(Wl, I_wd, I_wa, I_wd), Cl))
    bodies = [body, wheel_r, wheel_l]
    loads = [
        (G, -M_b * g * N.z),
        (Cr, -M_w * g * N.z),
        (Cl, -M_w * g * N.z),
        (Wr, tau_r * A.y),
        (Wl, tau_l * A.y),
        (Bf, -(tau_r + tau_l) * A.y),
    ]

    kane = me.KanesMethod(
        N,
        q_ind=[x, y, th, al, ph_r, ph_l],
        u_ind=[u_al, u_v, u_th],
        u_dependent=[u_w, u_r, u_l],
        kd_eqs=kd,
        velocity_constraints=nh,
    )
    fr, frstar = kane.kanes_equations(bodies, loads)

    # reduced equations Fr + Fr* = 0 for the independent speeds, with the dependent speeds
    # and their derivatives eliminated through the constraints
    u_ind = [u_al, u_v, u_th]
    dep_dot = {k.diff(t): sp.diff(v_, t) for k, v_ in dep_sol.items()}
    eqs = (fr + frstar).subs(dep_dot).subs(dep_sol)
    udot = [u_.diff(t) for u_ in u_ind]
    Mmat = -eqs.jacobian(udot)
    Fvec = eqs.subs({ud: 0 for ud in udot})

    # dynamic symbols -> plain symbols
    # (the wheel angles enter only through the wheels' inertia dyadics expressed in W_r,
    # W_l; they must cancel, the wheels being axisymmetric: checked)
    phr, phl = sp.symbols("phi_r phi_l", real=True)
    plain = {x: S["x"], y: S["y"], th: S["theta"], al: S["alpha"], ph_r: phr, ph_l: phl,
             u_al: S["alpha_dot"], u_v: S["v"], u_th: S["theta_dot"]}

    def to_plain(e, check=True):
        e = me.msubs(e, plain)
        left = [f for f in e.atoms(sp.Function) if f.has(t)]
        _check(not left, f"time functions left after substitution: {left}")
        if check:
            _check(not e.has(phr, phl), "wheel angles did not cancel")
        return e

    Mmat = to_plain(Mmat, check=False).applyfunc(_simp)
    Fvec = to_plain(Fvec, check=False).applyfunc(_simp)
    _check(not (Mmat.has(phr, phl) or Fvec.has(phr, phl)), "wheel angles did not cancel")
    acc = Mmat.LUsolve(Fvec)
    if simplify:
        acc = acc.applyfunc(_simp)

    # energy on the constraint manifold
    kin = sum(bd.kinetic_energy(N) for bd in bodies)
    kin = to_plain(me.msubs(kin.subs(dep_sol), qd_map).subs(dep_sol), check=False)
    pot = (M_b * g * (G.pos_from(N0).dot(N.z) - R)
           + M_w * g * (Cr.pos_from(N0).dot(N.z) - R)
           + M_w * g * (Cl.pos_from(N0).dot(N.z) - R))
    pot = to_plain(pot)
    kin = sp.expand(sp.trigsimp(sp.expand(kin)))
    _check(not kin.has(phr, phl), "wheel angles did not cancel")
    pot = sp.simplify(pot)
    power = to_plain(((tau_r * (u_r - u_al) + tau_l * (u_l - u_al))).subs(dep_sol))
    cons = {"w": to_plain(dep_sol[u_w]), "phi_r_dot": to_plain(dep_sol[u_r]),
            "phi_l_dot": to_plain(dep_sol[u_l])}

    return Derivation(
        params={n: S[n] for n in PARAM_NAMES},
        x=S["x"], y=S["y"], theta=S["theta"], alpha=S["alpha"], alpha_dot=S["alpha_dot"],
        v=S["v"], theta_dot=S["theta_dot"], tau_r=tau_r, tau_l=tau_l,
        mass_matrix=sp.ImmutableMatrix(Mmat), forcing=sp.ImmutableMatrix(Fvec),
        alpha_ddot=acc[0], v_dot=acc[1], theta_ddot=acc[2],
        kinetic=kin, potential=pot, energy=kin + pot, input_power=sp.expand(power),
        constraints=cons, seconds=time.perf_counter() - t0,
    )


# ---------------------------------------------------------------------------- the paper
@functools.lru_cache(maxsize=1)
def paper_symbolic() -> PaperModelSymbolic:
    """The paper's model, eq. (1)-(3), transcribed as printed.

    Returns
    -------
    PaperModelSymbolic
        f5 (α̈ drift), f6 (v̇ drift), f7 (θ̈ drift), g5, g6, T1, T2 of (2)-(3), and the
        accelerations they define, in the symbols of :func:`symbols`.

    Examples
    --------
    >>> p = paper_symbolic()
    >>> p.g6
    I_y + M_b*R*c_z*cos(alpha) + M_b*c_z**2
    """
    S = symbols()
    B = b_constants()
    b1, b2, b3, b4, b5 = (B[f"b{i}"] for i in range(1, 6))
    R, b, g = S["R"], S["b"], S["g"]
    al, ald, thd = S["alpha"], S["alpha_dot"], S["theta_dot"]
    tau = S["tau_r"] + S["tau_l"]
    s, c, s2 = sp.sin(al), sp.cos(al), sp.sin(2 * al)

    T1 = b2 * b3 - b5**2 * c**2
    T2 = b4 + b1 * s**2
    g5 = b3 * R + b5 * c
    g6 = b2 + R * b5 * c
    f5 = (s2 * (b3 * b1 * thd**2 - b5**2 * ald**2) + 2 * b5 * b3 * g * s) / (2 * T1)
    f6 = (s2 * (-b1 * b5 * thd**2 * c - b5**2 * g) + 2 * b2 * b5 * ald**2 * s) / (2 * T1)
    f7 = -b1 * ald * thd * s2 / T2
    return PaperModelSymbolic(
        b=B, T1=T1, T2=T2, g5=g5, g6=g6, f5=f5, f6=f6, f7=f7,
        alpha_ddot=f5 - g5 / (R * T1) * tau,
        v_dot=f6 + g6 / (R * T1) * tau,
        theta_ddot=f7 + b / (R * T2) * (S["tau_r"] - S["tau_l"]),
    )


@functools.lru_cache(maxsize=1)
def difference_terms() -> dict[str, sp.Expr]:
    """The complete model minus the paper's model, acceleration by acceleration.

    Returns
    -------
    dict
        ``{"theta_ddot": Δθ̈, "v_dot": Δv̇, "alpha_ddot": Δα̈}``, each simplified and
        written with T1 = b2 b3 − b5² cos²α, T2 = b4 + b1 sin²α expanded in the physical
        parameters.  They are (see ``docs/model.md``)::

            Δθ̈ = −b5 sinα v θ̇ / T2
            Δv̇ =  b2 b5 sinα θ̇² / T1
            Δα̈ = −b5² sinα cosα θ̇² / T1

    Examples
    --------
    >>> d = difference_terms()
    >>> sorted(d)
    ['alpha_ddot', 'theta_ddot', 'v_dot']
    """
    full = derive()
    pap = paper_symbolic()
    out = {}
    for name in ("theta_ddot", "v_dot", "alpha_ddot"):
        out[name] = sp.factor(_simp(getattr(full, name) - getattr(pap, name)))
    return out


# ---------------------------------------------------------------------------- numerics
def _param_values(params) -> list[float]:
    if params is None:
        from .params import Params

        params = Params.paper()
    return [float(getattr(params, n)) for n in PARAM_NAMES]


def lambdify_accelerations(deriv: "Derivation | PaperModelSymbolic | None" = None
                           ) -> Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """A NumPy function computing (θ̈, v̇, α̈) from the symbolic result.

    Parameters
    ----------
    deriv : Derivation or PaperModelSymbolic, optional
        Defaults to :func:`derive` ``()``; pass :func:`paper_symbolic` ``()`` for the paper's
        model.

    Returns
    -------
    callable
        ``f(state, torque, params=None) -> (θ̈, v̇, α̈)`` with ``state`` of shape (..., 7) in
        the order (x, y, θ, α, α̇, v, θ̇), ``torque`` of shape (..., 2) = (τ_r, τ_l) and
        ``params`` a :class:`mipctl.Params` (Table 2 if omitted).  Broadcasts over leading
        dimensions.

    Examples
    --------
    >>> f = lambdify_accelerations()
    >>> [float(a) for a in f([0, 0, 0, 0, 0, 0, 0], [0, 0])]
    [0.0, 0.0, 0.0]
    """
    deriv = derive() if deriv is None else deriv
    S = symbols()
    args = [S["alpha"], S["alpha_dot"], S["v"], S["theta_dot"], S["tau_r"], S["tau_l"],
            *(S[n] for n in PARAM_NAMES)]
    fn = sp.lambdify(args, list(deriv.accelerations), modules="numpy", cse=True)

    def accelerations(state, torque, params=None):
        s = np.asarray(state, dtype=float)
        u = np.asarray(torque, dtype=float)
        out = fn(s[..., 3], s[..., 4], s[..., 5], s[..., 6], u[..., 0], u[..., 1],
                 *_param_values(params))
        shape = np.broadcast_shapes(s.shape[:-1], u.shape[:-1])
        return tuple(np.broadcast_to(np.asarray(o, dtype=float), shape) for o in out)

    return accelerations


def lambdify_energy(deriv: Derivation | None = None) -> Callable[..., np.ndarray]:
    """A NumPy function ``E(state, params=None)`` of the derived total energy [J]."""
    deriv = derive() if deriv is None else deriv
    S = symbols()
    args = [S["alpha"], S["alpha_dot"], S["v"], S["theta_dot"], *(S[n] for n in PARAM_NAMES)]
    fn = sp.lambdify(args, deriv.energy, modules="numpy")

    def energy(state, params=None):
        s = np.asarray(state, dtype=float)
        out = fn(s[..., 3], s[..., 4], s[..., 5], s[..., 6], *_param_values(params))
        return np.broadcast_to(np.asarray(out, dtype=float), s.shape[:-1])

    return energy


def impulse_jump(deriv: Derivation | None = None) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """The jump (Δα̇, Δv, Δθ̇) of an impulsive push, symbolic: Δq̇ = M⁻¹ Jᵀ P̂.

    M is the Hessian of the derived kinetic energy in the speeds (α̇, v, θ̇) (rolling without
    slip); the push is a horizontal impulse ``F`` [N s] along the heading at the point ``h``
    [m] above the axle on the body's axis, whose forward position is s + h sin α (so
    J = ∂(forward velocity)/∂q̇ = (h cos α, 1, 0)), plus a yaw impulse ``Y`` [N m s].  Free
    symbols: ``F``, ``h``, ``Y``, α and the :data:`PARAM_NAMES` (the numeric formula:
    :func:`mipctl._kernels.dynamics.push_jump`).
    """
    deriv = derive() if deriv is None else deriv
    S = symbols()
    speeds = (S["alpha_dot"], S["v"], S["theta_dot"])
    M = sp.hessian(deriv.kinetic, speeds)
    F, h, Y = sp.symbols("F h Y", real=True)
    forward = S["v"] + sp.diff(h * sp.sin(S["alpha"]), S["alpha"]) * S["alpha_dot"]   # d/dt (s + h sin α)
    P_gen = sp.Matrix([F * sp.diff(forward, u) for u in speeds]) + sp.Matrix([0, 0, Y])
    jump = M.LUsolve(P_gen)
    return tuple(jump)
