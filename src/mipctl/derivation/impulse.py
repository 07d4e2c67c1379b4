"""The jump of the speeds under an impulsive push, symbolic (the numeric formula:
:func:`mipctl._kernels.dynamics.push_jump`)."""

from __future__ import annotations

import sympy as sp

from .algebra import symbols
from .kane import Derivation, derive

__all__ = ["impulse_jump"]


def impulse_jump(deriv: Derivation | None = None) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """The jump (Δα̇, Δv, Δθ̇) of an impulsive push, symbolic: Δq̇ = M⁻¹ Jᵀ P̂.

    M is the Hessian of the derived kinetic energy in the speeds (α̇, v, θ̇) (rolling without
    slip); the push is a horizontal impulse ``F`` [N s] along the heading at the point ``h``
    [m] above the axle on the body's axis, whose forward position is s + h sin α (so
    J = ∂(forward velocity)/∂q̇ = (h cos α, 1, 0)), plus a yaw impulse ``Y`` [N m s].  Free
    symbols: ``F``, ``h``, ``Y``, α and the :data:`~mipctl.derivation.PARAM_NAMES`.

    Parameters
    ----------
    deriv : Derivation or None
        The derivation (None: :func:`derive`).

    Returns
    -------
    (sympy.Expr, sympy.Expr, sympy.Expr)
        Δα̇ [rad/s], Δv [m/s], Δθ̇ [rad/s].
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
