"""The MIP's equations of motion derived with Kane's method (coordinates, speeds, constraints,
bodies and loads: see :mod:`mipctl.derivation`)."""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import sympy as sp
from sympy.physics import mechanics as me

from .algebra import PARAM_NAMES, simp, symbols

__all__ = ["Derivation", "derive"]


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


def _check(ok: bool, what: str) -> None:
    """A consistency check of the derivation (kept under ``python -O``, unlike ``assert``)."""
    if not ok:
        raise RuntimeError(f"MIP derivation: {what}")


def _mechanism(S: dict[str, sp.Symbol]) -> SimpleNamespace:
    """Generalised coordinates and speeds (time functions), frames and points of the MIP: the
    axle midpoint O at height R, the wheel centres, the body's centre of mass, the contact points."""
    R, b, c_z = S["R"], S["b"], S["c_z"]
    m = SimpleNamespace()
    m.x, m.y, m.th, m.al, m.ph_r, m.ph_l = me.dynamicsymbols("x y theta alpha phi_r phi_l")
    m.u_al, m.u_v, m.u_th, m.u_w, m.u_r, m.u_l = me.dynamicsymbols("u_alpha u_v u_theta u_w u_r u_l")
    m.t = me.dynamicsymbols._t

    # frames
    m.N = me.ReferenceFrame("N")
    m.A = m.N.orientnew("A", "Axis", (m.th, m.N.z))
    m.A.set_ang_vel(m.N, m.u_th * m.N.z)
    m.Bf = m.A.orientnew("B", "Axis", (m.al, m.A.y))
    m.Bf.set_ang_vel(m.A, m.u_al * m.A.y)
    m.Wr = m.A.orientnew("W_r", "Axis", (m.ph_r, m.A.y))
    m.Wr.set_ang_vel(m.A, m.u_r * m.A.y)
    m.Wl = m.A.orientnew("W_l", "Axis", (m.ph_l, m.A.y))
    m.Wl.set_ang_vel(m.A, m.u_l * m.A.y)

    # points
    m.N0 = me.Point("N_0")
    m.N0.set_vel(m.N, 0)
    m.O = m.N0.locatenew("O", m.x * m.N.x + m.y * m.N.y + R * m.N.z)
    m.O.set_vel(m.N, m.u_v * m.A.x + m.u_w * m.A.y)
    m.Cr = m.O.locatenew("C_r", -b * m.A.y)
    m.Cl = m.O.locatenew("C_l", b * m.A.y)
    m.G = m.O.locatenew("G", c_z * m.Bf.z)
    for P_ in (m.Cr, m.Cl):
        P_.v2pt_theory(m.O, m.N, m.A)
    m.G.v2pt_theory(m.O, m.N, m.Bf)
    m.Pr = m.Cr.locatenew("P_r", -R * m.A.z)
    m.Pl = m.Cl.locatenew("P_l", -R * m.A.z)
    m.Pr.v2pt_theory(m.Cr, m.N, m.Wr)
    m.Pl.v2pt_theory(m.Cl, m.N, m.Wl)
    return m


def _kinematics(m: SimpleNamespace) -> tuple[list, dict]:
    """The kinematic differential equations (q̇ in terms of u) and their solution for q̇,
    checked against the velocity of O."""
    x, y, th, al, ph_r, ph_l, t = m.x, m.y, m.th, m.al, m.ph_r, m.ph_l, m.t
    kd = [
        x.diff(t) - (m.u_v * sp.cos(th) - m.u_w * sp.sin(th)),
        y.diff(t) - (m.u_v * sp.sin(th) + m.u_w * sp.cos(th)),
        th.diff(t) - m.u_th,
        al.diff(t) - m.u_al,
        ph_r.diff(t) - m.u_r,
        ph_l.diff(t) - m.u_l,
    ]
    # consistency of O's velocity with the position vector (guards the kd equations)
    qd_map = sp.solve(kd, [q.diff(t) for q in (x, y, th, al, ph_r, ph_l)])
    vO_pos = m.O.pos_from(m.N0).dt(m.N).subs(qd_map)
    _check(sp.simplify((vO_pos - m.O.vel(m.N)).to_matrix(m.A)) == sp.zeros(3, 1),
           "velocity of O inconsistent with the kinematic differential equations")
    return kd, qd_map


def _constraints(m: SimpleNamespace) -> tuple[list, dict]:
    """The nonholonomic constraints (contact points at rest: forward of both wheels, lateral of
    the right wheel; the left wheel's lateral equation is the same one, checked) and the
    dependent speeds (w, ω_r, ω_l) solved from them."""
    vr, vl = m.Pr.vel(m.N), m.Pl.vel(m.N)
    nh = [vr.dot(m.A.x), vl.dot(m.A.x), vr.dot(m.A.y)]
    dep_sol = sp.solve(nh, [m.u_w, m.u_r, m.u_l], dict=True)[0]
    for leftover in (vl.dot(m.A.y), vr.dot(m.A.z), vl.dot(m.A.z)):
        _check(sp.simplify(leftover.subs(dep_sol)) == 0, f"constraint {leftover} not implied")
    return nh, dep_sol


def _bodies_and_loads(m: SimpleNamespace, S: dict[str, sp.Symbol]) -> tuple[list, list]:
    """The rigid bodies (pendulum body, two wheels) and the loads (gravity, motor torques)."""
    M_b, M_w, g, tau_r, tau_l = S["M_b"], S["M_w"], S["g"], S["tau_r"], S["tau_l"]
    body = me.RigidBody("body", m.G, m.Bf, M_b, (me.inertia(m.Bf, S["I_x"], S["I_y"], S["I_z"]), m.G))
    wheel_r = me.RigidBody("wheel_r", m.Cr, m.Wr, M_w, (me.inertia(m.Wr, S["I_wd"], S["I_wa"], S["I_wd"]), m.Cr))
    wheel_l = me.RigidBody("wheel_l", m.Cl, m.Wl, M_w, (me.inertia(m.Wl, S["I_wd"], S["I_wa"], S["I_wd"]), m.Cl))
    loads = [
        (m.G, -M_b * g * m.N.z),
        (m.Cr, -M_w * g * m.N.z),
        (m.Cl, -M_w * g * m.N.z),
        (m.Wr, tau_r * m.A.y),
        (m.Wl, tau_l * m.A.y),
        (m.Bf, -(tau_r + tau_l) * m.A.y),
    ]
    return [body, wheel_r, wheel_l], loads


def _reduced_equations(m: SimpleNamespace, kd: list, nh: list, dep_sol: dict, bodies: list,
                       loads: list) -> tuple[sp.Matrix, sp.Matrix]:
    """Kane's equations Fr + Fr* = 0 for the independent speeds (α̇, v, θ̇), with the dependent
    speeds and their derivatives eliminated through the constraints, as ``M u̇ = F``."""
    kane = me.KanesMethod(
        m.N,
        q_ind=[m.x, m.y, m.th, m.al, m.ph_r, m.ph_l],
        u_ind=[m.u_al, m.u_v, m.u_th],
        u_dependent=[m.u_w, m.u_r, m.u_l],
        kd_eqs=kd,
        velocity_constraints=nh,
    )
    fr, frstar = kane.kanes_equations(bodies, loads)
    u_ind = [m.u_al, m.u_v, m.u_th]
    dep_dot = {k.diff(m.t): sp.diff(v_, m.t) for k, v_ in dep_sol.items()}
    eqs = (fr + frstar).subs(dep_dot).subs(dep_sol)
    udot = [u_.diff(m.t) for u_ in u_ind]
    return -eqs.jacobian(udot), eqs.subs({ud: 0 for ud in udot})


class _Plain:
    """Dynamic symbols -> the plain symbols of :func:`~mipctl.derivation.algebra.symbols`
    (the wheel angles become plain symbols φ_r, φ_l, whose cancellation is checked: they enter
    only through the wheels' inertia dyadics expressed in W_r, W_l, the wheels being axisymmetric)."""

    def __init__(self, m: SimpleNamespace, S: dict[str, sp.Symbol]) -> None:
        self.t = m.t
        self.phr, self.phl = sp.symbols("phi_r phi_l", real=True)
        self.plain = {m.x: S["x"], m.y: S["y"], m.th: S["theta"], m.al: S["alpha"], m.ph_r: self.phr,
                      m.ph_l: self.phl, m.u_al: S["alpha_dot"], m.u_v: S["v"], m.u_th: S["theta_dot"]}

    def __call__(self, e, check=True):
        e = me.msubs(e, self.plain)
        left = [f for f in e.atoms(sp.Function) if f.has(self.t)]
        _check(not left, f"time functions left after substitution: {left}")
        if check:
            _check(not e.has(self.phr, self.phl), "wheel angles did not cancel")
        return e


def _energy(m: SimpleNamespace, S: dict[str, sp.Symbol], bodies: list, dep_sol: dict, qd_map: dict,
            to_plain: _Plain) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """Kinetic energy, potential energy and the motors' input power, on the constraint manifold."""
    M_b, M_w, R, g = S["M_b"], S["M_w"], S["R"], S["g"]
    kin = sum(bd.kinetic_energy(m.N) for bd in bodies)
    kin = to_plain(me.msubs(kin.subs(dep_sol), qd_map).subs(dep_sol), check=False)
    pot = (M_b * g * (m.G.pos_from(m.N0).dot(m.N.z) - R)
           + M_w * g * (m.Cr.pos_from(m.N0).dot(m.N.z) - R)
           + M_w * g * (m.Cl.pos_from(m.N0).dot(m.N.z) - R))
    pot = to_plain(pot)
    kin = sp.expand(sp.trigsimp(sp.expand(kin)))
    _check(not kin.has(to_plain.phr, to_plain.phl), "wheel angles did not cancel")
    pot = sp.simplify(pot)
    power = to_plain(((S["tau_r"] * (m.u_r - m.u_al) + S["tau_l"] * (m.u_l - m.u_al))).subs(dep_sol))
    return kin, pot, power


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
    Coordinates, speeds, constraints, bodies and loads are listed in the docstring of
    :mod:`mipctl.derivation`.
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
    m = _mechanism(S)
    kd, qd_map = _kinematics(m)
    nh, dep_sol = _constraints(m)
    bodies, loads = _bodies_and_loads(m, S)
    Mmat, Fvec = _reduced_equations(m, kd, nh, dep_sol, bodies, loads)
    to_plain = _Plain(m, S)
    Mmat = to_plain(Mmat, check=False).applyfunc(simp)
    Fvec = to_plain(Fvec, check=False).applyfunc(simp)
    _check(not (Mmat.has(to_plain.phr, to_plain.phl) or Fvec.has(to_plain.phr, to_plain.phl)),
           "wheel angles did not cancel")
    acc = Mmat.LUsolve(Fvec)
    if simplify:
        acc = acc.applyfunc(simp)
    kin, pot, power = _energy(m, S, bodies, dep_sol, qd_map, to_plain)
    cons = {"w": to_plain(dep_sol[m.u_w]), "phi_r_dot": to_plain(dep_sol[m.u_r]),
            "phi_l_dot": to_plain(dep_sol[m.u_l])}
    return Derivation(
        params={n: S[n] for n in PARAM_NAMES},
        x=S["x"], y=S["y"], theta=S["theta"], alpha=S["alpha"], alpha_dot=S["alpha_dot"],
        v=S["v"], theta_dot=S["theta_dot"], tau_r=S["tau_r"], tau_l=S["tau_l"],
        mass_matrix=sp.ImmutableMatrix(Mmat), forcing=sp.ImmutableMatrix(Fvec),
        alpha_ddot=acc[0], v_dot=acc[1], theta_ddot=acc[2],
        kinetic=kin, potential=pot, energy=kin + pot, input_power=sp.expand(power),
        constraints=cons, seconds=time.perf_counter() - t0,
    )
