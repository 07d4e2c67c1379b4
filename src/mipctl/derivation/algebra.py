"""The symbols shared by every expression of :mod:`mipctl.derivation`, the lumped constants
b1..b5 of eq. (3), and the canonical simplification (a sound zero test) of rational functions of
sines and cosines."""

from __future__ import annotations

import functools

import sympy as sp

__all__ = ["PARAM_NAMES", "symbols", "b_constants", "simp"]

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


def _trig_angles(expr) -> list[sp.Expr]:
    return sorted({a.args[0] for a in expr.atoms(sp.sin, sp.cos)}, key=sp.default_sort_key)


def simp(expr: sp.Expr) -> sp.Expr:
    """Canonical simplification of a rational function of sines and cosines.

    Every ``sin(k a)``, ``cos(k a)`` is expanded into ``s_a = sin a``, ``c_a = cos a``; the
    numerator and denominator (polynomials in the ``s_a``, ``c_a``) are reduced modulo the
    prime ideal ``(s_a² + c_a² − 1)`` (the generators form a Gröbner basis, so the remainder
    is unique: a polynomial that vanishes identically reduces to 0) and the quotient is
    cancelled.  Much faster than :func:`sympy.trigsimp` on these expressions, and a sound
    zero test: ``simp(a - b) == 0`` iff a ≡ b.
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
