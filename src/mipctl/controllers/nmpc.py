"""Optional baseline: nonlinear MPC of the posture task (CasADi + IPOPT).

Needs ``casadi`` (``pip install "mipctl[nmpc]"``); it is imported when the controller is
built, and a clear error says so if it is missing.

Formulation (solved in the goal frame, goal at the origin):

* prediction model: the complete model (the shared kernel
  :func:`mipctl._kernels.accelerations`, evaluated on CasADi symbols) *pre-stabilised* by a
  fixed balancing LQR, ``τ = w_k − K_s [α, α̇, v, θ̇]``; the decision variables are the
  piecewise-constant offsets ``w_k`` (2 per interval), so the unstable pitch (≈ 13 rad/s) is
  held by ``K_s`` between the slow MPC updates;
* horizon ``N`` intervals of ``Ts`` (coarse: 20 × 0.1 s), 2 RK4 steps per interval, single
  shooting;
* cost Σ q_p(x² + y²) + q_θ (1 − cos θ) + q_α α² + q_v v² + q_ω θ̇² + r |w|², with a
  terminal weight ``q_N`` times the pose terms;
* constraints |τ| ≤ τ_max and |α| ≤ α_max (0.3 rad, a margin below the 0.35 rad limit since
  it is imposed at the nodes only) at the nodes;
* solved every ``Ts`` (the offsets are held in between, the LQR part acts at every call),
  warm-started from the shifted previous solution.

Short horizons and a quadratic cost are known to struggle with the nonholonomic posture task
(sideways parking): see ``docs/comparison.md``.  :attr:`NMPCController.solve_times` records the
wall time of every solve (real-time factor = mean solve time / Ts).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from .. import _kernels as K
from ..integrators import rk4_step
from ..params import Params
from . import register_controller
from .base import Controller, GoalFrame
from .lqr import upright_lqr

__all__ = ["NMPCController", "NMPCOptions", "require_casadi", "symbolic_model", "symbolic_rk4"]


def require_casadi():
    """Import CasADi or raise an ImportError that says how to get it."""
    try:
        import casadi
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("controller 'nmpc' needs CasADi: pip install casadi "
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


@dataclass(frozen=True)
class NMPCOptions:
    N: int = 20
    Ts: float = 0.1
    substeps: int = 2
    q_p: float = 50.0
    q_theta: float = 5.0
    q_alpha: float = 1.0
    q_v: float = 0.5
    q_omega: float = 0.1
    r: float = 1.0
    q_N: float = 10.0
    tau_max: float = 1.5
    alpha_max: float = 0.3
    max_iter: int = 50

    def __post_init__(self) -> None:
        for f in fields(self):
            val = getattr(self, f.name)
            if not (np.isfinite(val) and val > 0):
                raise ValueError(f"nmpc option {f.name} = {val!r}: must be > 0")
        object.__setattr__(self, "N", int(self.N))
        object.__setattr__(self, "substeps", int(self.substeps))
        object.__setattr__(self, "max_iter", int(self.max_iter))


class NMPCController(Controller):
    """Nonlinear MPC with a pre-stabilising LQR (see the module docstring).

    Works on one state (7,) or a batch (n, 7) (one warm start per row; rows are solved one
    after the other).
    """

    name = "nmpc"

    def __init__(self, params: Params | None = None, goal=(0.0, 0.0, 0.0),
                 options: "NMPCOptions | dict | None" = None, gains=None, **kw) -> None:
        ca = require_casadi()
        self.params = params if params is not None else Params.paper()
        base = asdict(options) if isinstance(options, NMPCOptions) else {**asdict(NMPCOptions()), **(options or {})}
        if isinstance(gains, dict):
            base.update(gains)
        self.options = NMPCOptions(**{**base, **kw})
        self.frame = GoalFrame(goal)
        self.K_s = upright_lqr(self.params, np.diag([1.0, 0.1, 1.0, 1.0]), 5.0 * np.eye(2))
        self._build(ca)
        self.solve_times: list[float] = []
        self.reset()

    @property
    def goal(self) -> np.ndarray:
        return self.frame.goal

    def reset(self) -> None:
        self._t_next = None
        self._w = None
        self._guess = None

    # ------------------------------------------------------------------ NLP
    def _build(self, ca) -> None:
        o = self.options
        P = self.params.as_array()
        Ks = self.K_s
        xs = ca.SX.sym("x", 7)
        ws = ca.SX.sym("w", 2)
        tau = ws - ca.mtimes(ca.DM(Ks), ca.vertcat(xs[3], xs[4], xs[5], xs[6]))
        thdd, vd, aldd = K.accelerations(xs[3], xs[4], xs[5], xs[6], tau[0], tau[1], P, 1.0)
        xdot = ca.vertcat(xs[5] * ca.cos(xs[2]), xs[5] * ca.sin(xs[2]), xs[6], xs[4], aldd, vd, thdd)
        f = ca.Function("f", [xs, ws], [xdot, tau])
        h = o.Ts / o.substeps
        X = xs
        for _ in range(o.substeps):
            k1 = f(X, ws)[0]
            k2 = f(X + 0.5 * h * k1, ws)[0]
            k3 = f(X + 0.5 * h * k2, ws)[0]
            k4 = f(X + h * k3, ws)[0]
            X = X + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        step = ca.Function("step", [xs, ws], [X])
        x0 = ca.SX.sym("x0", 7)
        W = ca.SX.sym("W", 2, o.N)
        cost = 0
        g = []
        x = x0
        for k in range(o.N):
            tau_k = f(x, W[:, k])[1]
            g += [tau_k[0], tau_k[1]]
            x = step(x, W[:, k])
            g += [x[3]]
            pose = o.q_p * (x[0] ** 2 + x[1] ** 2) + o.q_theta * (1 - ca.cos(x[2]))
            cost += pose + o.q_alpha * x[3] ** 2 + o.q_v * x[5] ** 2 + o.q_omega * x[6] ** 2
            cost += o.r * ca.sumsqr(W[:, k])
        cost += o.q_N * (o.q_p * (x[0] ** 2 + x[1] ** 2) + o.q_theta * (1 - ca.cos(x[2])))
        nlp = {"x": ca.reshape(W, -1, 1), "p": x0, "f": cost, "g": ca.vertcat(*g)}
        opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.max_iter": o.max_iter,
                "ipopt.tol": 1e-4, "ipopt.acceptable_tol": 1e-3, "ipopt.warm_start_init_point": "yes",
                "ipopt.sb": "yes"}
        self._solver = ca.nlpsol("nmpc", "ipopt", nlp, opts)
        lb, ub = [], []
        for _ in range(o.N):
            lb += [-o.tau_max, -o.tau_max, -o.alpha_max]
            ub += [o.tau_max, o.tau_max, o.alpha_max]
        self._lbg, self._ubg = np.array(lb), np.array(ub)

    def solve(self, state_goal_frame: np.ndarray, guess: np.ndarray | None) -> np.ndarray:
        """Optimal offsets (2, N) from a state in the goal frame (warm start ``guess``)."""
        o = self.options
        x0 = np.asarray(state_goal_frame, dtype=float)
        w0 = np.zeros(2 * o.N) if guess is None else guess
        t0 = time.perf_counter()
        sol = self._solver(x0=w0, p=x0, lbg=self._lbg, ubg=self._ubg)
        self.solve_times.append(time.perf_counter() - t0)
        return np.asarray(sol["x"]).reshape(-1)

    # ------------------------------------------------------------------ control
    def torque(self, t: float, state: np.ndarray) -> np.ndarray:
        o = self.options
        s = np.asarray(state, dtype=float)
        batch = s.reshape(-1, 7)
        n = batch.shape[0]
        if self._w is None or self._w.shape[0] != n or (self._t_next is not None and t < self._t_next - o.Ts - 1e-12):
            self._w, self._guess, self._t_next = np.zeros((n, 2)), [None] * n, None
        if self._t_next is None or t >= self._t_next - 1e-12:
            rel = self.frame.relative(batch)
            for i in range(n):
                wopt = self.solve(rel[i], self._guess[i])
                self._w[i] = wopt[0:2]
                self._guess[i] = np.concatenate([wopt[2:], wopt[-2:]])   # shifted warm start
            self._t_next = (t if self._t_next is None else self._t_next) + o.Ts
        tau = self._w - batch[:, 3:7] @ self.K_s.T
        return tau.reshape(s.shape[:-1] + (2,))

    def real_time_factor(self) -> float | None:
        """Mean solve time divided by the MPC period (< 1: faster than real time)."""
        if not self.solve_times:
            return None
        return float(np.mean(self.solve_times) / self.options.Ts)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "goal": self.goal.tolist(), "options": asdict(self.options),
                "K_s": self.K_s.tolist(), "switching": False, "solver": "IPOPT via CasADi",
                "n_solves": len(self.solve_times), "real_time_factor": self.real_time_factor()}


def _factory(params: Params | None = None, goal=(0.0, 0.0, 0.0), gains=None, **kw) -> NMPCController:
    return NMPCController(params=params, goal=goal, gains=gains, **kw)


register_controller("nmpc", _factory)
