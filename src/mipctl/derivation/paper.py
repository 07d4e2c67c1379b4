"""The paper's model, eq. (1)-(3), transcribed as printed, and its difference from the
derived complete model."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy as sp

from .algebra import b_constants, simp, symbols
from .kane import derive

__all__ = ["PaperModelSymbolic", "paper_symbolic", "difference_terms"]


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
        out[name] = sp.factor(simp(getattr(full, name) - getattr(pap, name)))
    return out
