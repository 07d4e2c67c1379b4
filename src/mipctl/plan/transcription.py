"""The minimum-time problem as a nonlinear program (multiple shooting, CasADi + IPOPT).

Decision vector ``w = (T, X_0, …, X_N, U_0, …, U_{N−1})``:

* ``T`` the free final time; the horizon is cut into ``N`` equal intervals ``h = T/N`` (the
  time scaling: the grid stretches with T, so the number of variables stays fixed);
* ``X_k`` the state at node ``k`` (7 numbers, the paper's order);
* ``U_k`` the torques (τ_r, τ_l), held over interval ``k`` (zero-order hold).

Constraints: ``X_{k+1} = F(X_k, U_k, h)`` where ``F`` is ``substeps`` RK4 steps of the
complete model (:func:`mipctl.symbolic.symbolic_rk4`: the shared kernel and the
shared RK4 step on CasADi symbols); ``X_0 = x0`` and ``X_N = goal at rest`` (bounds);
``|U| ≤ τ_max``, ``|α| ≤ α_max``, ``|v| ≤ v_max``, ``|θ̇| ≤ ω_max`` (variable bounds, so every
node respects them), and the same state bounds at the ``substeps − 1`` intermediate RK4
points of every interval: a minimum-time plan rides its bounds, and with the tilt bounded at
the nodes only it would swing through α = ±0.41 rad between them.  Cost
``T + ε·h·Σ|U_k|²/τ_max²``: the small energy term (ε = 1e-4 s by default) makes the optimum
unique on singular arcs and moves T by less than ε·2T (the plan p* minimises T + εE with
E ≤ 2T, so T(p*) ≤ T(p₀) + εE(p₀) ≤ (1 + 2ε) T(p₀) for the minimum-time plan p₀).

An optional yaw-rate term ``ε_ω·h·Σθ̇_k²/ω_max²`` (off for T*) lets a tracker ask for plans
that do not spin: the minimum-time plans yaw back and forth at ±ω_max while tilted, because
the complete model's centripetal term ``b5 sinα θ̇²`` adds to the forward force.

The NLP is built once per (parameters, N, substeps) and cached: x0, the goal, the bounds and
ε enter as numbers at solve time.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np

from .._kernels import motors as KM
from ..params import Params
from .bounds import Bounds, PlanError

__all__ = ["Transcription", "transcription", "SolveOutput"]

T_MIN = 0.02     # [s] lower bound of the final time (keeps h > 0)
T_MAX = 60.0     # [s] upper bound of the final time


@dataclass
class SolveOutput:
    T: float
    states: np.ndarray      # (N+1, 7)
    torques: np.ndarray     # (N, 2)
    status: str
    success: bool
    iterations: int
    solve_time: float
    max_defect: float


class Transcription:
    """The cached NLP for one (params, N, substeps, motor); :meth:`solve` runs IPOPT.  With
    ``motor`` the NLP has the rows of the motors' voltage line (:class:`Bounds` ``motor_*``)."""

    def __init__(self, params: Params, N: int, substeps: int, motor: bool = False) -> None:
        from ..symbolic import require_casadi, symbolic_model, symbolic_rk4

        ca = require_casadi()
        self.params, self.N, self.substeps, self.motor = params, N, substeps, motor
        F = symbolic_rk4(symbolic_model(params, extra=1.0), substeps, inner=True)
        w = ca.SX.sym("w", 1 + 7 * (N + 1) + 2 * N)
        p = ca.SX.sym("p", 5)                       # (ε, 1/τ_max², ε_ω, 1/ω_max², motor slope)
        T = w[0]
        X = ca.reshape(w[1:1 + 7 * (N + 1)], 7, N + 1)
        U = ca.reshape(w[1 + 7 * (N + 1):], 2, N)
        h = T / N
        ends, mids = F.map(N)(X[:, :N], U, ca.repmat(h, 1, N))
        defects = ends - X[:, 1:]
        path = mids[[3, 4, 5, 6], :]                # α, α̇, v, θ̇ at the intermediate RK4 points
        cost = T + p[0] * h * p[1] * ca.sumsqr(U) + p[2] * h * p[3] * ca.sumsqr(X[6, :N])
        self.n_path = int(path.numel())
        # the motors' voltage line τ + slope·ω within ±stall (Bounds.motor_*) at every RK4 point of
        # each interval, the interval's torque held: its start, its inner points and its end
        P = params.as_array()
        motor = []
        for k in range(N if self.motor else 0):
            pts = [X[:, k]] + [mids[:, k * (substeps - 1) + i] for i in range(substeps - 1)] + [ends[:, k]]
            for s in pts:
                w_r, w_l = KM.wheel_speeds(s[4], s[5], s[6], P)
                motor += [U[0, k] + p[4] * w_r, U[1, k] + p[4] * w_l]
        self.n_motor = len(motor)
        nlp = {"x": w, "p": p, "f": cost,
               "g": ca.vertcat(ca.reshape(defects, -1, 1), ca.reshape(path, -1, 1), *motor)}
        self._defects = ca.Function("defects", [w], [defects])
        self._nlp = nlp
        self._solvers: dict[tuple, object] = {}
        self._ca = ca

    def solver(self, max_iter: int, max_wall_time: float, tol: float, verbose: bool):
        key = (max_iter, max_wall_time, tol, verbose)
        if key not in self._solvers:
            opts = {"ipopt.max_iter": int(max_iter), "ipopt.tol": tol,
                    "ipopt.constr_viol_tol": 1e-9, "ipopt.acceptable_tol": 1e-6,
                    "ipopt.acceptable_constr_viol_tol": 1e-8, "ipopt.max_wall_time": float(max_wall_time),
                    "ipopt.print_level": 5 if verbose else 0, "print_time": bool(verbose),
                    "ipopt.sb": "yes", "ipopt.mu_strategy": "adaptive",
                    # the bounds hold exactly at the returned point (no relaxed bounds)
                    "ipopt.bound_relax_factor": 0.0, "ipopt.honor_original_bounds": "yes"}
            self._solvers[key] = self._ca.nlpsol("min_time", "ipopt", self._nlp, opts)
        return self._solvers[key]

    def solve(self, x0: np.ndarray, xf: np.ndarray, bounds: Bounds, T0: float, X0: np.ndarray,
              U0: np.ndarray, max_iter: int = 1000, max_wall_time: float = 60.0,
              tol: float = 1e-8, verbose: bool = False, alpha_nodes: np.ndarray | None = None,
              reg: float = 1e-4, reg_omega: float = 0.0) -> SolveOutput:
        """One IPOPT solve from the initial guess (T0, X0 (N+1, 7), U0 (N, 2)); ``alpha_nodes``
        (N+1,) replaces the tilt bound node by node (interval k's inner points use node k's)."""
        N = self.N
        lo, hi = bounds.state_box()
        lbX = np.tile(lo, (N + 1, 1))
        ubX = np.tile(hi, (N + 1, 1))
        if alpha_nodes is not None:
            lbX[:, 3], ubX[:, 3] = -alpha_nodes, alpha_nodes
        per = self.n_path // (4 * N)                 # inner points per interval
        box = np.repeat(ubX[:N, 3:7], per, axis=0).ravel()
        lbX[0] = ubX[0] = x0
        lbX[N] = ubX[N] = xf
        tl = bounds.torque_limit
        lbx = np.concatenate([[T_MIN], lbX.ravel(), np.full(2 * N, -tl)])
        ubx = np.concatenate([[T_MAX], ubX.ravel(), np.full(2 * N, tl)])
        X0 = np.array(X0, dtype=float, copy=True)
        X0[0], X0[N] = x0, xf
        # the guess inside the box (IPOPT would move it there anyway)
        X0 = np.clip(X0, np.where(np.isfinite(lbX), 0.98 * lbX, -np.inf),
                     np.where(np.isfinite(ubX), 0.98 * ubX, np.inf))
        X0[0], X0[N] = x0, xf
        U0 = np.clip(U0, -0.98 * tl, 0.98 * tl)
        w0 = np.concatenate([[np.clip(T0, 2 * T_MIN, T_MAX / 2)], X0.ravel(), U0.ravel()])
        solver = self.solver(max_iter, max_wall_time, tol, verbose)
        t0 = time.perf_counter()
        if self.motor != bool(np.isfinite(bounds.motor_stall)):
            raise PlanError("a plan with a motor line needs transcription(..., motor=True), one without it motor=False")
        stall = np.full(self.n_motor, bounds.motor_stall)
        lbg = np.concatenate([np.zeros(7 * N), -box, -stall])
        ubg = np.concatenate([np.zeros(7 * N), box, stall])
        sol = solver(x0=w0, p=[reg, 1.0 / tl ** 2, reg_omega, 1.0 / bounds.omega_max ** 2, bounds.motor_slope],
                     lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        wall = time.perf_counter() - t0
        stats = solver.stats()
        w = np.asarray(sol["x"]).ravel()
        T = float(w[0])
        X = w[1:1 + 7 * (N + 1)].reshape(N + 1, 7)
        U = w[1 + 7 * (N + 1):].reshape(N, 2)
        defect = float(np.max(np.abs(np.asarray(self._defects(w)))))
        status = str(stats.get("return_status", "unknown"))
        ok = bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level"
        return SolveOutput(T, X, U, status, ok, int(stats.get("iter_count", -1)), wall, defect)


@functools.lru_cache(maxsize=16)
def _cached(params: Params, N: int, substeps: int, motor: bool) -> Transcription:
    return Transcription(params, N, substeps, motor)


def transcription(params: Params, N: int, substeps: int, motor: bool = False) -> Transcription:
    """The NLP for these settings (``motor``: with the motors' voltage line), built on first use
    and then reused."""
    return _cached(params, int(N), int(substeps), bool(motor))
