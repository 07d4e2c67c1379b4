"""The complete model on CasADi symbols: the shared kernel and the RK4 step, for the optimisers
(the minimum-time planner :mod:`mipctl.plan`, the NMPC baseline and the plan tracker's
Jacobians).  Needs ``casadi`` (``pip install "mipctl[nmpc]"``), imported on first use.
"""

from __future__ import annotations

from . import _kernels as K
from .integrators import rk4_step
from .params import Params

__all__ = ["require_casadi", "symbolic_model", "symbolic_rk4"]


def require_casadi():
    """Import CasADi or raise an ImportError that says how to get it."""
    try:
        import casadi
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("CasADi is needed (controllers nmpc and plan, mipctl.plan): pip install casadi "
                          "(or pip install 'mipctl[nmpc]')") from exc
    try:
        casadi.GlobalOptions.setNumpyMode(1)   # the kernel's np.sin/np.cos act on CasADi symbols
    except AttributeError:  # pragma: no cover - older CasADi
        pass
    return casadi


def symbolic_model(params: Params, extra: float = 1.0):
    """CasADi function ``f(x[7], τ[2]) -> ẋ[7]``: eq. (1) with the shared kernel
    :func:`mipctl._kernels.accelerations` evaluated on CasADi symbols (``extra = 1``: the
    complete model), the kinematics ẋ = v cosθ, ẏ = v sinθ as in
    :func:`mipctl.models.state_derivative`.

    >>> import numpy as np, mipctl
    >>> f = symbolic_model(mipctl.Params.paper())
    >>> s, u = [0, 0, 0.3, 0.1, 0.2, 0.5, 0.4], [0.2, -0.1]
    >>> bool(np.allclose(np.asarray(f(s, u)).ravel(), mipctl.FullModel().derivative(s, u)))
    True
    """
    ca = require_casadi()
    P = params.as_array()
    x = ca.SX.sym("x", 7)
    u = ca.SX.sym("tau", 2)
    thdd, vd, aldd = K.accelerations(x[3], x[4], x[5], x[6], u[0], u[1], P, float(extra))
    xdot = ca.vertcat(x[5] * ca.cos(x[2]), x[5] * ca.sin(x[2]), x[6], x[4], aldd, vd, thdd)
    return ca.Function("f", [x, u], [xdot])


def symbolic_rk4(f, substeps: int = 1, inner: bool = False):
    """CasADi function ``F(x, τ, h)``: ``substeps`` RK4 steps of length ``h / substeps`` with
    ``τ`` held — :func:`mipctl.integrators.rk4_step` itself, run on CasADi symbols (so the
    NumPy re-integration of a plan repeats the same arithmetic).  With ``inner`` a second
    output holds the states after the first ``substeps − 1`` steps, (7, substeps − 1)."""
    ca = require_casadi()
    x = ca.SX.sym("x", 7)
    u = ca.SX.sym("tau", 2)
    h = ca.SX.sym("h")
    X = x
    mids = []
    for _ in range(int(substeps)):
        X = rk4_step(lambda s, tau: f(s, tau), X, u, h / substeps)
        mids.append(X)
    if inner:
        return ca.Function("F", [x, u, h], [X, ca.horzcat(*mids[:-1]) if substeps > 1 else ca.SX(7, 0)])
    return ca.Function("F", [x, u, h], [X])
