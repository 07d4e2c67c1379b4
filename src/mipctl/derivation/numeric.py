"""NumPy functions of the symbolic results: the accelerations and the total energy."""

from __future__ import annotations

from typing import Callable

import numpy as np
import sympy as sp

from .algebra import PARAM_NAMES, symbols
from .kane import Derivation, derive
from .paper import PaperModelSymbolic

__all__ = ["lambdify_accelerations", "lambdify_energy"]


def _param_values(params) -> list[float]:
    if params is None:
        from ..params import Params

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
