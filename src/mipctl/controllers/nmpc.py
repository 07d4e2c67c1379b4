"""Baseline: nonlinear MPC of the posture task (CasADi + IPOPT).

Needs ``casadi`` (``pip install "mipctl[nmpc]"``); it is imported when the controller is
built, and a clear error says so if it is missing.  Design and measurements:
``docs/planning.md`` (section "NMPC baseline").

Formulation (solved in the goal frame, goal at the origin, heading error wrapped into
[−π, π) at every solve and continuous along the prediction):

* prediction model: the complete model (the shared kernel :func:`mipctl._kernels.accelerations`
  evaluated on CasADi symbols, :func:`mipctl.symbolic.symbolic_model`) *pre-stabilised* by a fixed balancing
  LQR, ``τ = w_k − K_s [α, α̇, v, θ̇]``; the decision variables are the offsets ``w_k``, held
  over blocks (move blocking) so that a long horizon costs few variables; the unstable pitch
  (≈ 13 rad/s) is held by ``K_s`` at every call between the MPC updates;
* horizon: ``N`` blocks (move blocking: ``n_short`` blocks of ``Ts`` then blocks of
  ``T_long``; default 10 × 0.1 s + 8 × 0.25 s = 3 s, long enough to contain a sideways park
  or a turn in place), RK4 steps of at most ``dt_rk4`` within each block, multiple shooting
  (sparse derivatives: a solve costs a fraction of the single-shooting one);
* cost Σ Ts [q_p (x² + y²) + q_θ θ² + q_α α² + q_v v² + q_ω θ̇² + r |w|²] plus a terminal
  weight q_N on the same state terms.  θ² of the wrapped heading (not 1 − cos θ, whose
  gradient vanishes at θ = π, where the 180° turn then never started);
* constraints |τ| ≤ τ_max (hard), |α| ≤ α_max, |v| ≤ v_max and |θ̇| ≤ ω_max (soft: one slack
  per block, penalised by ρ(s + 10 s²), so that a measured state a little beyond a bound —
  noise, model error — never makes the problem infeasible) at every RK4 point of the horizon;
* warm start: the first solve of a run starts from a minimum-time plan
  (:func:`mipctl.plan.min_time`, with margins) resampled on the blocks — from rest, the
  regulation problem has a stationary point at "do nothing" when the goal is sideways (y can
  only change at second order, through v·θ), and IPOPT started from zero stays there; later
  solves start from the shifted previous solution;
* offset-free: a torque-disturbance observer (:class:`~mipctl.controllers.track.TorqueObserver`)
  estimates friction and model error as a torque offset, which is cancelled (τ − d̂);
* solved every ``Ts`` (the offsets are held in between, the LQR part acts at every call).

:attr:`NMPCController.solve_times` records the wall time of every solve (real-time factor =
mean solve time / Ts).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any, Callable

import numpy as np

from ..integrators import rk4_step
from ..params import Params
from ..symbolic import require_casadi, symbolic_model, symbolic_rk4
from . import register_controller
from .base import Controller, GoalFrame
from .common import make_gains, wrap_angle
from .lqr import upright_lqr
from .track import TorqueObserver
from ..errors import ControllerError, PlanError, PlanFailed
from ..fields import check_fields

__all__ = ["NMPCController", "NMPCOptions"]


@dataclass(frozen=True)
class NMPCOptions:
    """Options of :class:`NMPCController` (weights per second of the horizon)."""

    N: int = 18
    Ts: float = 0.1
    n_short: int = 10
    T_long: float = 0.25
    dt_rk4: float = 0.05
    q_p: float = 50.0
    q_theta: float = 10.0
    q_alpha: float = 1.0
    q_v: float = 1.0
    q_omega: float = 0.5
    r: float = 0.2
    q_N: float = 20.0
    tau_max: float = 1.5
    alpha_max: float = 0.28
    v_max: float = 1.5
    omega_max: float = 3.0
    rho: float = 1000.0
    max_iter: int = 60
    l_dob: float = 20.0
    d_max: float = 0.5
    warm_start: str = "plan"

    def __post_init__(self) -> None:
        if self.warm_start not in ("plan", "none"):
            raise ControllerError(f"nmpc.warm_start = {self.warm_start!r}: must be 'plan' or 'none'")
        check_fields(self, "nmpc", ControllerError, zero_ok=("l_dob",), integers=("N", "n_short", "max_iter"),
                     skip=("warm_start",))
        if self.n_short > self.N:
            raise ControllerError(f"nmpc.n_short = {self.n_short}: must be at most N = {self.N}")

    def blocks(self) -> np.ndarray:
        """Durations of the N blocks: n_short of Ts, then T_long (move blocking)."""
        return np.array([self.Ts] * self.n_short + [self.T_long] * (self.N - self.n_short))


class NMPCController(Controller):
    """Nonlinear MPC with a pre-stabilising LQR (see the module docstring).

    Works on one state (7,) or a batch (n, 7) (one warm start and one solve per row; rows are
    solved one after the other).

    Parameters
    ----------
    params : parameters of the prediction model
    goal : goal pose (x_d, y_d, θ_d)
    options : :class:`NMPCOptions` or dict; single options may be keywords
    planner : callable like :func:`mipctl.plan.min_time` for the first warm start (default:
        that function, imported on the first solve)
    """

    name = "nmpc"

    def __init__(self, params: Params | None = None, goal=(0.0, 0.0, 0.0),
                 options: "NMPCOptions | dict | None" = None, gains=None, planner: Callable | None = None,
                 **kw) -> None:
        ca = require_casadi()
        self.params = params if params is not None else Params.paper()
        if gains is not None and not isinstance(gains, dict):
            raise ControllerError(f"gains {gains!r}: must be a dict of nmpc options")
        self.options = make_gains(NMPCOptions, "nmpc", options, "option", **{**(gains or {}), **kw})
        self.frame = GoalFrame(goal)
        self.planner = planner
        self.K_s = upright_lqr(self.params, np.diag([1.0, 0.1, 1.0, 1.0]), 5.0 * np.eye(2))
        self._build(ca)
        self.solve_times: list[float] = []
        self.statuses: dict[str, int] = {}
        self.reset()

    @property
    def goal(self) -> np.ndarray:
        return self.frame.goal

    def reset(self) -> None:
        self._t_next = None
        self._w = None
        self._guess = None
        self._dob = TorqueObserver(self.params, self.options.l_dob, self.options.d_max)

    # ------------------------------------------------------------------ NLP
    def _build(self, ca) -> None:
        """Multiple shooting over the blocks: variables (X_0..X_N, W_0..W_{N−1}), X_0 = the
        measured state; defects, torque, tilt, speed and yaw-rate bounds at every RK4 point."""
        o = self.options
        Ks = ca.DM(self.K_s)
        f = symbolic_model(self.params, extra=1.0)
        xs, ws = ca.SX.sym("x", 7), ca.SX.sym("w", 2)
        tau_s = ws - ca.mtimes(Ks, xs[3:7])
        f_cl = ca.Function("f_cl", [xs, ws], [f(xs, tau_s)])
        tau_of = ca.Function("tau", [xs, ws], [tau_s])
        dur = o.blocks()
        self._t_blocks = np.concatenate([[0.0], np.cumsum(dur)])
        N = o.N
        X = ca.SX.sym("X", 7, N + 1)
        W = ca.SX.sym("W", 2, N)
        x0 = ca.SX.sym("x0", 7)
        Sl = ca.SX.sym("S", N + 1)                    # slack of the state bounds, per block
        Qd = ca.DM([o.q_p, o.q_p, o.q_theta, o.q_alpha, 0.0, o.q_v, o.q_omega])
        cost = 0
        g, lbg, ubg = [X[:, 0] - x0], [0.0] * 7, [0.0] * 7
        steppers = {}
        for k in range(N):
            m = max(1, int(np.ceil(dur[k] / o.dt_rk4 - 1e-9)))
            if m not in steppers:
                steppers[m] = symbolic_rk4(f_cl, m, inner=True)
            xe, mids = steppers[m](X[:, k], W[:, k], float(dur[k]))
            g.append(xe - X[:, k + 1])
            lbg += [0.0] * 7
            ubg += [0.0] * 7
            for j, pt in enumerate([X[:, k]] + [mids[:, i] for i in range(mids.shape[1])]):
                g.append(tau_of(pt, W[:, k]))         # hard: always feasible (W is free)
                lbg += [-o.tau_max, -o.tau_max]
                ubg += [o.tau_max, o.tau_max]
                if k == 0 and j == 0:
                    continue                           # the measured state is what it is
                self._soft(ca, g, lbg, ubg, pt, Sl[k])
            cost += float(dur[k]) * (ca.dot(Qd, X[:, k + 1] ** 2) + o.r * ca.sumsqr(W[:, k]))
        cost += o.q_N * ca.dot(Qd, X[:, N] ** 2)
        self._soft(ca, g, lbg, ubg, X[:, N], Sl[N])
        cost += o.rho * (ca.sum1(Sl) + 10.0 * ca.sumsqr(Sl))
        z = ca.vertcat(ca.reshape(X, -1, 1), ca.reshape(W, -1, 1), Sl)
        nlp = {"x": z, "p": x0, "f": cost, "g": ca.vertcat(*g)}
        opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.max_iter": o.max_iter,
                "ipopt.tol": 1e-4, "ipopt.acceptable_tol": 1e-3, "ipopt.sb": "yes"}
        self._solver = ca.nlpsol("nmpc", "ipopt", nlp, opts)
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        nz = 7 * (N + 1) + 2 * N + (N + 1)
        self._lbx = np.full(nz, -np.inf)
        self._lbx[nz - (N + 1):] = 0.0                 # slacks ≥ 0
        self._ubx = np.full(nz, np.inf)
        self._tau_of = tau_of
        self._f_cl = f_cl

    def _soft(self, ca, g, lbg, ubg, pt, slack) -> None:
        """|α|/α_max, |v|/v_max, |θ̇|/ω_max ≤ 1 + slack (soft: a measured state a little beyond
        a bound, from noise or model error, must not make the problem infeasible)."""
        o = self.options
        for i, lim in ((3, o.alpha_max), (5, o.v_max), (6, o.omega_max)):
            g += [pt[i] / lim - slack, pt[i] / lim + slack]
            lbg += [-np.inf, -1.0]
            ubg += [1.0, np.inf]

    def _rollout(self, x0: np.ndarray, W: np.ndarray) -> np.ndarray:
        """States at the block boundaries (N+1, 7) under offsets W (N, 2) (a guess of X)."""
        o = self.options
        dur = o.blocks()
        X = np.empty((o.N + 1, 7))
        X[0] = x0
        f = lambda s, w: np.asarray(self._f_cl(s, w)).ravel()  # noqa: E731
        for k in range(o.N):
            m = max(1, int(np.ceil(dur[k] / o.dt_rk4 - 1e-9)))
            s = X[k]
            for _ in range(m):
                s = rk4_step(f, s, W[k], dur[k] / m)
            X[k + 1] = s if np.all(np.isfinite(s)) else X[k]
        return X

    def solve(self, state_goal_frame: np.ndarray, guess: np.ndarray | None) -> np.ndarray:
        """Optimal (X (N+1, 7), W (N, 2)) packed as in the NLP, from a state in the goal frame;
        ``guess`` is a previous solution (shifted by the caller) or offsets (2N,) only."""
        o = self.options
        x0 = np.asarray(state_goal_frame, dtype=float).copy()
        x0[2] = wrap_angle(x0[2])
        nX = 7 * (o.N + 1)
        if guess is None:
            guess = np.zeros(2 * o.N)
        if guess.size == 2 * o.N:        # offsets only: states from a rollout
            W0 = guess.reshape(o.N, 2)
            guess = np.concatenate([self._rollout(x0, W0).ravel(), W0.ravel()])
        if guess.size == nX + 2 * o.N:   # no slacks yet
            guess = np.concatenate([guess, np.zeros(o.N + 1)])
        z0 = guess.copy()
        z0[:7] = x0
        t0 = time.perf_counter()
        sol = self._solver(x0=z0, p=x0, lbg=self._lbg, ubg=self._ubg, lbx=self._lbx, ubx=self._ubx)
        self.solve_times.append(time.perf_counter() - t0)
        stats = self._solver.stats()
        st = str(stats.get("return_status", "unknown"))
        self.statuses[st] = self.statuses.get(st, 0) + 1
        z = np.asarray(sol["x"]).reshape(-1)
        self.last_ok = bool(stats.get("success", False)) or st == "Solved_To_Acceptable_Level"
        if not self.last_ok and np.all(np.isfinite(z)):
            # keep IPOPT's last iterate only if it is no worse a guess than the one it started from
            self.last_ok = False
        return z

    def _shift(self, z: np.ndarray) -> np.ndarray:
        """The solution moved one period Ts ahead in time (the next warm start)."""
        o = self.options
        nX = 7 * (o.N + 1)
        X = z[:nX].reshape(o.N + 1, 7)
        W = z[nX:nX + 2 * o.N].reshape(o.N, 2)
        tb = self._t_blocks
        tn = tb + o.Ts
        Xs = np.column_stack([np.interp(tn, tb, X[:, i]) for i in range(7)])
        k = np.clip(np.searchsorted(tb, tn[:-1], side="right") - 1, 0, o.N - 1)
        return np.concatenate([Xs.ravel(), W[k].ravel(), np.zeros(o.N + 1)])

    def plan_guess(self, state_goal_frame: np.ndarray) -> np.ndarray | None:
        """A first guess (X, W packed) from a minimum-time plan to the origin sampled at the
        block boundaries (offsets from its torques), or None if there is no plan."""
        o = self.options
        planner = self.planner
        if planner is None:
            # the planner warm-starts from a closed-loop run, so it lives above the controllers
            from ..plan import min_time as planner
        x0 = np.asarray(state_goal_frame, dtype=float).copy()
        x0[2] = wrap_angle(x0[2])
        try:
            plan = planner(x0, (0.0, 0.0, 0.0), torque_limit=0.85 * o.tau_max,
                           alpha_limit=0.65 * 0.35, v_max=1.425, omega_max=2.55, N=60, substeps=4,
                           alpha_ramp=6, reg=1e-2, reg_omega=0.05)
        except (PlanError, PlanFailed):
            return None
        tk = self._t_blocks
        X = np.column_stack([np.interp(tk, plan.t, plan.states[:, i]) for i in range(7)])
        X[tk > plan.T] = plan.states[-1]
        tau = plan.torque_at(tk[:-1] + 1e-9)
        w = tau + X[:-1, 3:7] @ self.K_s.T
        return np.concatenate([X.ravel(), w.ravel()])

    # ------------------------------------------------------------------ control
    def torque(self, t: float, state: np.ndarray) -> np.ndarray:
        o = self.options
        s = np.asarray(state, dtype=float)
        batch = s.reshape(-1, 7)
        n = batch.shape[0]
        if self._w is None or self._w.shape[0] != n or (self._t_next is not None and t < self._t_next - o.Ts - 1e-12):
            self._w, self._guess, self._t_next = np.zeros((n, 2)), [None] * n, None
        d = self._dob.update(t, batch)
        if self._t_next is None or t >= self._t_next - 1e-12:
            rel = self.frame.relative(batch)
            first = self._t_next is None
            for i in range(n):
                guess = self._guess[i]
                if first and o.warm_start == "plan":
                    guess = self.plan_guess(rel[i])
                z = self.solve(rel[i], guess)
                nX = 7 * (o.N + 1)
                if not self.last_ok and self._guess[i] is not None:
                    z = self._guess[i]         # a failed solve: follow the previous solution
                self._w[i] = z[nX:nX + 2]
                self._guess[i] = self._shift(z)
            self._t_next = (t if self._t_next is None else self._t_next) + o.Ts
        tau = self._w - batch[:, 3:7] @ self.K_s.T - d
        tau = np.clip(tau, -o.tau_max, o.tau_max)
        self._dob.applied(tau)
        return tau.reshape(s.shape[:-1] + (2,))

    def real_time_factor(self) -> float | None:
        """Mean solve time divided by the MPC period (< 1: faster than real time)."""
        if not self.solve_times:
            return None
        return float(np.mean(self.solve_times) / self.options.Ts)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "goal": self.goal.tolist(), "options": asdict(self.options),
                "K_s": self.K_s.tolist(), "switching": False, "solver": "IPOPT via CasADi",
                "n_solves": len(self.solve_times), "real_time_factor": self.real_time_factor(),
                "statuses": dict(self.statuses)}


def _factory(params: Params | None = None, goal=(0.0, 0.0, 0.0), gains=None, **kw) -> NMPCController:
    return NMPCController(params=params, goal=goal, gains=gains, **kw)


register_controller("nmpc", _factory)
